//! Records to columns: a slice of any `Serialize` struct of scalar fields (the wire
//! messages, the lab's rows) as one typed vector per field, in field order, named as
//! serde names them. For the wire messages those names are the CSV header that
//! `wire::trace::write_csv` writes (both come from the field list of `wire`'s `message!`
//! macro), so a column here is a column of `truth.csv` or `telemetry.csv`, with the
//! field's own type (`u64`, `i64`, `u32`, `f64`): Python gets the column's bytes and
//! numpy dtype ([`Values::into_bytes`]) and views them as `uint64`, `int64`, `uint32`
//! and `float64` arrays, bit for bit what the nodes wrote.
//!
//! serde is the only reflection a Rust struct offers; this is a minimal `Serializer` that
//! accepts a struct of scalars and refuses anything else (a nested struct, a string, a
//! sequence) with an error naming the field.

use serde::ser::{self, Impossible, Serialize, SerializeStruct, Serializer};

/// One column's values.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// `f64` fields.
    F64(Vec<f64>),
    /// `u64` fields (and `usize`).
    U64(Vec<u64>),
    /// `i64` fields.
    I64(Vec<i64>),
    /// `u32` fields.
    U32(Vec<u32>),
    /// `bool` fields.
    Bool(Vec<bool>),
}

/// A scalar of one field of one record.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    F64(f64),
    U64(u64),
    I64(i64),
    U32(u32),
    Bool(bool),
}

impl Values {
    fn with_first(v: Scalar, capacity: usize) -> Self {
        match v {
            Scalar::F64(x) => Values::F64(first(x, capacity)),
            Scalar::U64(x) => Values::U64(first(x, capacity)),
            Scalar::I64(x) => Values::I64(first(x, capacity)),
            Scalar::U32(x) => Values::U32(first(x, capacity)),
            Scalar::Bool(x) => Values::Bool(first(x, capacity)),
        }
    }

    fn push(&mut self, v: Scalar) -> bool {
        match (self, v) {
            (Values::F64(c), Scalar::F64(x)) => c.push(x),
            (Values::U64(c), Scalar::U64(x)) => c.push(x),
            (Values::I64(c), Scalar::I64(x)) => c.push(x),
            (Values::U32(c), Scalar::U32(x)) => c.push(x),
            (Values::Bool(c), Scalar::Bool(x)) => c.push(x),
            _ => return false,
        }
        true
    }

    /// The same type, no values.
    pub fn emptied(&self) -> Values {
        match self {
            Values::F64(_) => Values::F64(Vec::new()),
            Values::U64(_) => Values::U64(Vec::new()),
            Values::I64(_) => Values::I64(Vec::new()),
            Values::U32(_) => Values::U32(Vec::new()),
            Values::Bool(_) => Values::Bool(Vec::new()),
        }
    }

    /// The Rust name of the values' type (`f64`, `u64`, `i64`, `u32`, `bool`).
    pub fn kind(&self) -> &'static str {
        match self {
            Values::F64(_) => "f64",
            Values::U64(_) => "u64",
            Values::I64(_) => "i64",
            Values::U32(_) => "u32",
            Values::Bool(_) => "bool",
        }
    }

    /// The numpy dtype of the values in this machine's byte order (`=f8`, `=u8`, `=i8`,
    /// `=u4`, `?`), and their bytes: `numpy.frombuffer(bytes, dtype)` is the column.
    pub fn into_bytes(self) -> (&'static str, Vec<u8>) {
        fn bytes<T, const N: usize>(v: Vec<T>, f: fn(T) -> [u8; N]) -> Vec<u8> {
            v.into_iter().flat_map(f).collect()
        }
        match self {
            Values::F64(v) => ("=f8", bytes(v, f64::to_ne_bytes)),
            Values::U64(v) => ("=u8", bytes(v, u64::to_ne_bytes)),
            Values::I64(v) => ("=i8", bytes(v, i64::to_ne_bytes)),
            Values::U32(v) => ("=u4", bytes(v, u32::to_ne_bytes)),
            Values::Bool(v) => ("?", v.into_iter().map(u8::from).collect()),
        }
    }
}

fn first<T>(x: T, capacity: usize) -> Vec<T> {
    let mut v = Vec::with_capacity(capacity);
    v.push(x);
    v
}

/// Why records could not be made columns (a field that is not a scalar).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ColumnsError(String);

impl ser::Error for ColumnsError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        ColumnsError(msg.to_string())
    }
}

/// The records' fields as columns, in field order. An empty slice gives no columns: the
/// caller names them ([`wire::trace::CsvRecord::COLUMNS`] for a message).
pub fn to_columns<T: Serialize>(
    records: &[T],
) -> Result<Vec<(&'static str, Values)>, ColumnsError> {
    let mut cols: Vec<(&'static str, Values)> = Vec::new();
    for (row, r) in records.iter().enumerate() {
        r.serialize(RecordSerializer {
            cols: &mut cols,
            row,
            capacity: records.len(),
            field: 0,
        })?;
    }
    Ok(cols)
}

/// Serializes one record, appending each field to its column.
struct RecordSerializer<'a> {
    cols: &'a mut Vec<(&'static str, Values)>,
    row: usize,
    capacity: usize,
    field: usize,
}

macro_rules! refuse {
    ($($method:ident($($arg:ty),*) -> $ret:ty;)*) => {$(
        fn $method(self, $(_: $arg),*) -> Result<$ret, ColumnsError> {
            Err(ColumnsError(format!("a record is a struct of scalars, not {}", stringify!($method))))
        }
    )*};
}

impl<'a> Serializer for RecordSerializer<'a> {
    type Ok = ();
    type Error = ColumnsError;
    type SerializeSeq = Impossible<(), ColumnsError>;
    type SerializeTuple = Impossible<(), ColumnsError>;
    type SerializeTupleStruct = Impossible<(), ColumnsError>;
    type SerializeTupleVariant = Impossible<(), ColumnsError>;
    type SerializeMap = Impossible<(), ColumnsError>;
    type SerializeStruct = Self;
    type SerializeStructVariant = Impossible<(), ColumnsError>;

    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, ColumnsError> {
        Ok(self)
    }

    refuse! {
        serialize_bool(bool) -> ();
        serialize_i8(i8) -> ();
        serialize_i16(i16) -> ();
        serialize_i32(i32) -> ();
        serialize_i64(i64) -> ();
        serialize_u8(u8) -> ();
        serialize_u16(u16) -> ();
        serialize_u32(u32) -> ();
        serialize_u64(u64) -> ();
        serialize_f32(f32) -> ();
        serialize_f64(f64) -> ();
        serialize_char(char) -> ();
        serialize_str(&str) -> ();
        serialize_bytes(&[u8]) -> ();
        serialize_none() -> ();
        serialize_unit() -> ();
        serialize_unit_struct(&'static str) -> ();
        serialize_unit_variant(&'static str, u32, &'static str) -> ();
        serialize_seq(Option<usize>) -> Self::SerializeSeq;
        serialize_tuple(usize) -> Self::SerializeTuple;
        serialize_tuple_struct(&'static str, usize) -> Self::SerializeTupleStruct;
        serialize_tuple_variant(&'static str, u32, &'static str, usize) -> Self::SerializeTupleVariant;
        serialize_map(Option<usize>) -> Self::SerializeMap;
        serialize_struct_variant(&'static str, u32, &'static str, usize) -> Self::SerializeStructVariant;
    }

    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<(), ColumnsError> {
        Err(ColumnsError(
            "a record is a struct of scalars, not an Option".into(),
        ))
    }

    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: &T,
    ) -> Result<(), ColumnsError> {
        Err(ColumnsError(
            "a record is a struct of scalars, not a newtype".into(),
        ))
    }

    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), ColumnsError> {
        Err(ColumnsError(
            "a record is a struct of scalars, not an enum".into(),
        ))
    }
}

impl<'a> SerializeStruct for RecordSerializer<'a> {
    type Ok = ();
    type Error = ColumnsError;

    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), ColumnsError> {
        let v = value
            .serialize(ScalarSerializer)
            .map_err(|e| ColumnsError(format!("field `{key}`: {}", e.0)))?;
        let i = self.field;
        self.field += 1;
        if self.row == 0 {
            self.cols.push((key, Values::with_first(v, self.capacity)));
            return Ok(());
        }
        let pushed = match self.cols.get_mut(i) {
            Some((name, col)) if *name == key => col.push(v),
            _ => false,
        };
        if pushed {
            Ok(())
        } else {
            Err(ColumnsError(format!(
                "field `{key}` of row {} differs from row 0's field {i}",
                self.row
            )))
        }
    }

    fn end(self) -> Result<(), ColumnsError> {
        if self.field == self.cols.len() {
            Ok(())
        } else {
            Err(ColumnsError(format!(
                "row {} has {} fields, row 0 has {}",
                self.row,
                self.field,
                self.cols.len()
            )))
        }
    }
}

/// Serializes one field's value: a scalar, or an error.
struct ScalarSerializer;

macro_rules! refuse_scalar {
    ($($method:ident($($arg:ty),*) -> $ret:ty;)*) => {$(
        fn $method(self, $(_: $arg),*) -> Result<$ret, ColumnsError> {
            Err(ColumnsError(format!("not a scalar ({})", stringify!($method))))
        }
    )*};
}

impl Serializer for ScalarSerializer {
    type Ok = Scalar;
    type Error = ColumnsError;
    type SerializeSeq = Impossible<Scalar, ColumnsError>;
    type SerializeTuple = Impossible<Scalar, ColumnsError>;
    type SerializeTupleStruct = Impossible<Scalar, ColumnsError>;
    type SerializeTupleVariant = Impossible<Scalar, ColumnsError>;
    type SerializeMap = Impossible<Scalar, ColumnsError>;
    type SerializeStruct = Impossible<Scalar, ColumnsError>;
    type SerializeStructVariant = Impossible<Scalar, ColumnsError>;

    fn serialize_bool(self, v: bool) -> Result<Scalar, ColumnsError> {
        Ok(Scalar::Bool(v))
    }
    fn serialize_i64(self, v: i64) -> Result<Scalar, ColumnsError> {
        Ok(Scalar::I64(v))
    }
    fn serialize_u32(self, v: u32) -> Result<Scalar, ColumnsError> {
        Ok(Scalar::U32(v))
    }
    fn serialize_u64(self, v: u64) -> Result<Scalar, ColumnsError> {
        Ok(Scalar::U64(v))
    }
    fn serialize_f64(self, v: f64) -> Result<Scalar, ColumnsError> {
        Ok(Scalar::F64(v))
    }

    refuse_scalar! {
        serialize_i8(i8) -> Scalar;
        serialize_i16(i16) -> Scalar;
        serialize_i32(i32) -> Scalar;
        serialize_u8(u8) -> Scalar;
        serialize_u16(u16) -> Scalar;
        serialize_f32(f32) -> Scalar;
        serialize_char(char) -> Scalar;
        serialize_str(&str) -> Scalar;
        serialize_bytes(&[u8]) -> Scalar;
        serialize_none() -> Scalar;
        serialize_unit() -> Scalar;
        serialize_unit_struct(&'static str) -> Scalar;
        serialize_unit_variant(&'static str, u32, &'static str) -> Scalar;
        serialize_seq(Option<usize>) -> Self::SerializeSeq;
        serialize_tuple(usize) -> Self::SerializeTuple;
        serialize_tuple_struct(&'static str, usize) -> Self::SerializeTupleStruct;
        serialize_tuple_variant(&'static str, u32, &'static str, usize) -> Self::SerializeTupleVariant;
        serialize_map(Option<usize>) -> Self::SerializeMap;
        serialize_struct(&'static str, usize) -> Self::SerializeStruct;
        serialize_struct_variant(&'static str, u32, &'static str, usize) -> Self::SerializeStructVariant;
    }

    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<Scalar, ColumnsError> {
        Err(ColumnsError("not a scalar (an Option)".into()))
    }

    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        v: &T,
    ) -> Result<Scalar, ColumnsError> {
        v.serialize(self)
    }

    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<Scalar, ColumnsError> {
        Err(ColumnsError("not a scalar (an enum)".into()))
    }
}
