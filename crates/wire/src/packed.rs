//! The packed little-endian form of a record: its fields one after the other in layout
//! order, each in little-endian byte order, with no padding and no header. For every
//! message of the contract this is its `#[repr(C)]` layout on a little-endian machine
//! (the messages have no implicit padding), so a reader maps it with one dtype:
//!
//! ```python
//! import json, numpy as np
//! layout = json.loads(schema_text)          # wire::packed::layout_json
//! dtype = np.dtype({"names": [f["name"] for f in layout["fields"]],
//!                   "formats": [f["dtype"] for f in layout["fields"]],
//!                   "offsets": [f["offset"] for f in layout["fields"]],
//!                   "itemsize": layout["record_size"]})
//! records = np.frombuffer(frame_bytes, dtype=dtype)
//! ```
//!
//! The monitor's MCAP recording stores the loop's messages this way, in frames of
//! consecutive records (`monitor::mcap`); [`layout_json`] is the schema it stores beside
//! them.

use std::fmt::Write as _;

/// A scalar field of a packed record.
pub trait PackedField: Copy {
    /// NumPy's type code of the field in the packed form (`<u8`, `<i8`, `<u4`, `<f8`).
    const DTYPE: &'static str;
    /// Size in bytes.
    const SIZE: usize;
    /// Appends the field's little-endian bytes to `out`.
    fn put(self, out: &mut Vec<u8>);
}

macro_rules! packed_field {
    ($($t:ty => $code:literal),*) => {$(
        impl PackedField for $t {
            const DTYPE: &'static str = $code;
            const SIZE: usize = core::mem::size_of::<$t>();
            #[inline]
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    )*};
}
packed_field!(u64 => "<u8", i64 => "<i8", u32 => "<u4", f64 => "<f8");

/// One field of a packed record's layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldLayout {
    /// The field's name (its unit in the name: `y_um`, `published_ns`).
    pub name: &'static str,
    /// NumPy's type code ([`PackedField::DTYPE`]).
    pub dtype: &'static str,
    /// Size in bytes.
    pub size: usize,
}

/// A record with a packed little-endian form.
pub trait PackedRecord {
    /// Every field, in layout order.
    const FIELDS: &'static [FieldLayout];
    /// Appends the record's packed bytes to `out` (exactly [`record_size`] of them).
    ///
    /// [`record_size`]: PackedRecord::record_size
    fn put_packed(&self, out: &mut Vec<u8>);
    /// Bytes of one record: the sum of the field sizes.
    fn record_size() -> usize {
        Self::FIELDS.iter().map(|f| f.size).sum()
    }
}

/// Implements [`PackedRecord`] for a struct whose fields are all [`PackedField`]s, in
/// the order given (give them in layout order, as [`csv_record!`](crate::csv_record)).
///
/// ```
/// struct Row { seq: u64, y_um: f64 }
/// wire::packed_record!(Row { seq: u64, y_um: f64 });
///
/// use wire::packed::PackedRecord;
/// let mut out = Vec::new();
/// Row { seq: 1, y_um: 0.5 }.put_packed(&mut out);
/// assert_eq!(out.len(), Row::record_size());
/// assert_eq!(&out[..8], &1u64.to_le_bytes());
/// ```
#[macro_export]
macro_rules! packed_record {
    ($name:ident { $($field:ident : $ty:ty),* $(,)? }) => {
        impl $crate::packed::PackedRecord for $name {
            const FIELDS: &'static [$crate::packed::FieldLayout] = &[$(
                $crate::packed::FieldLayout {
                    name: stringify!($field),
                    dtype: <$ty as $crate::packed::PackedField>::DTYPE,
                    size: <$ty as $crate::packed::PackedField>::SIZE,
                }
            ),*];

            #[inline]
            fn put_packed(&self, out: &mut Vec<u8>) {
                $( $crate::packed::PackedField::put(self.$field, out); )*
            }
        }
    };
}

/// The layout of `T` as JSON, the schema a reader builds its dtype from:
/// `{"type_name": NAME, "byte_order": "little", "record_size": N, "fields": [{"name":
/// "seq", "dtype": "<u8", "offset": 0}, …]}`.
pub fn layout_json<T: PackedRecord>(type_name: &str) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "{{\"type_name\":\"{type_name}\",\"byte_order\":\"little\",\"record_size\":{},\"fields\":[",
        T::record_size()
    );
    let mut offset = 0;
    for (i, f) in T::FIELDS.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        let _ = write!(
            s,
            "{{\"name\":\"{}\",\"dtype\":\"{}\",\"offset\":{offset}}}",
            f.name, f.dtype
        );
        offset += f.size;
    }
    s.push_str("]}");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Command, Message, PlantTruth, PositionSample, SeekRequest, ServoTelemetry};

    /// The packed bytes of a message are its in-memory bytes on a little-endian machine.
    fn same_as_memory<T: Message + PackedRecord>(m: T) {
        assert_eq!(
            T::record_size(),
            core::mem::size_of::<T>(),
            "{}",
            T::TYPE_NAME
        );
        let mut out = Vec::new();
        m.put_packed(&mut out);
        // SAFETY: the messages are repr(C) of u64/i64/f64/u32 with no padding
        // (`layouts_have_no_implicit_padding`), so every byte is initialized.
        let raw = unsafe {
            core::slice::from_raw_parts((&m as *const T).cast::<u8>(), core::mem::size_of::<T>())
        };
        if cfg!(target_endian = "little") {
            assert_eq!(out, raw, "{}", T::TYPE_NAME);
        }
    }

    #[test]
    fn every_message_packs_to_its_memory_layout() {
        same_as_memory(PositionSample {
            seq: 3,
            t_s: 0.5,
            y_meas_um: -1.25,
            ts_ns: 25_000,
            flags: 2,
            plant_run_id: u64::MAX - 1,
            ..Default::default()
        });
        same_as_memory(Command {
            seq: 9,
            u_vcm_v: 0.1,
            flags: 1,
            ..Default::default()
        });
        same_as_memory(ServoTelemetry {
            seq: 4,
            gamma: 0.75,
            mode: 2,
            on_track: 1,
            ..Default::default()
        });
        same_as_memory(PlantTruth {
            seq: 5,
            lateness_ns: -7,
            events: 8,
            ..Default::default()
        });
        same_as_memory(SeekRequest {
            request_id: 1,
            yr_um: 2.0,
            at_seq: 7,
        });
    }

    #[test]
    fn the_layout_names_every_field_with_its_offset() {
        let j: serde_json::Value =
            serde_json::from_str(&layout_json::<Command>(Command::TYPE_NAME)).unwrap();
        assert_eq!(j["type_name"], Command::TYPE_NAME);
        assert_eq!(j["record_size"], 56);
        let fields = j["fields"].as_array().unwrap();
        assert_eq!(fields.len(), 8);
        assert_eq!(fields[0]["name"], "seq");
        assert_eq!(fields[1]["dtype"], "<f8");
        assert_eq!(fields[6]["name"], "flags");
        assert_eq!(fields[6]["offset"], 48);
        assert_eq!(fields[7]["dtype"], "<u4");
    }
}
