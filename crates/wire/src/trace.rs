//! Traces: a run recorded message by message, as CSV.
//!
//! A trace file is plain CSV: one header line naming the message's fields (the names of
//! [`crate::messages`], units in the names), then one line per message. Integers are
//! decimal; floats are written as the shortest text that reads back to the same bits
//! (Rust's `{:?}`: `0.1`, `1e-7`, `inf`, `NaN`), so a trace read back is bit-identical to
//! what was sent, and `pandas.read_csv(path)` or `numpy.genfromtxt(path, delimiter=",",
//! names=True)` load it without custom code.
//!
//! A node fills a [`TraceBuffer`] (allocated before the first tick, never grown in the
//! loop) and writes it after the run with [`write_csv`], to a temporary file renamed into
//! place, so a reader never sees half a trace.
//!
//! The CSV itself (records, delimiters, line ends, and quoted cells when reading) is the
//! `csv` crate's; this module gives each cell its exact text.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The `csv` crate, for the code [`csv_record!`](crate::csv_record) writes in other
/// crates.
#[doc(hidden)]
pub use csv;

/// A field of a message that can be written to and read from one CSV cell.
pub trait CsvField: Sized {
    /// Appends the value's cell text, exactly, to `cell`.
    fn write_field(&self, cell: &mut String);
    /// Parses a cell written by [`CsvField::write_field`].
    fn parse_field(cell: &str) -> Option<Self>;
}

macro_rules! int_field {
    ($($t:ty),*) => {$(
        impl CsvField for $t {
            fn write_field(&self, cell: &mut String) {
                let _ = write!(cell, "{self}");
            }
            fn parse_field(cell: &str) -> Option<Self> {
                cell.trim().parse().ok()
            }
        }
    )*};
}
int_field!(u64, i64, u32);

impl CsvField for f64 {
    fn write_field(&self, cell: &mut String) {
        // Debug is the shortest round-trip form and switches to exponent notation for
        // very small or large magnitudes (Display would print 300 zeros for 1e-300).
        let _ = write!(cell, "{self:?}");
    }
    fn parse_field(cell: &str) -> Option<Self> {
        cell.trim().parse().ok()
    }
}

/// Why a trace line could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParseRowError {
    /// The line ended before this column.
    #[error("column `{column}` is missing")]
    MissingColumn {
        /// The first missing column.
        column: &'static str,
    },
    /// A cell is not a number of the column's type.
    #[error("column `{column}`: `{value}` is not a valid value")]
    BadValue {
        /// The column.
        column: &'static str,
        /// The cell as found.
        value: String,
    },
    /// The line has more cells than the message has fields.
    #[error("more than the {expected} columns of the header")]
    ExtraColumns {
        /// The number of fields.
        expected: usize,
    },
}

/// A message that a trace can hold, one CSV record (line) each.
pub trait CsvRecord: Sized {
    /// The field names, in layout order: the header of the file.
    const COLUMNS: &'static [&'static str];
    /// Writes one record (its cells, then the line end); `cell` is scratch space for
    /// each cell's text.
    fn write_record<W: Write>(&self, w: &mut csv::Writer<W>, cell: &mut String) -> csv::Result<()>;
    /// Reads one record written by [`CsvRecord::write_record`].
    fn from_record(record: &csv::StringRecord) -> Result<Self, ParseRowError>;
    /// Writes one line (with its newline), as [`write_csv`] writes it.
    fn write_csv_row<W: Write>(&self, w: &mut W) -> io::Result<()> {
        let mut csv = csv::Writer::from_writer(w);
        self.write_record(&mut csv, &mut String::new())
            .map_err(io_error)?;
        csv.flush()
    }
    /// Reads one line written by [`CsvRecord::write_csv_row`].
    fn parse_csv_row(line: &str) -> Result<Self, ParseRowError> {
        let mut record = csv::StringRecord::new();
        let mut rd = reader(line.as_bytes());
        // A line that is not text of a record reads as no cells.
        if !rd.read_record(&mut record).unwrap_or(false) {
            record.clear();
        }
        Self::from_record(&record)
    }
    /// The header line, without newline.
    fn csv_header() -> String {
        Self::COLUMNS.join(",")
    }
}

/// The reader of every trace: no header row of its own (the header is checked against
/// the message's columns), any number of cells (a record of the wrong length is a
/// [`ParseRowError`], not a CSV error).
fn reader<R: io::Read>(r: R) -> csv::Reader<R> {
    csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .buffer_capacity(1 << 20)
        .from_reader(r)
}

/// A CSV error as the I/O error it is, or as invalid data (a cell that is not UTF-8).
fn io_error(e: csv::Error) -> io::Error {
    if e.is_io_error() {
        if let csv::ErrorKind::Io(e) = e.into_kind() {
            return e;
        }
        unreachable!("is_io_error");
    }
    io::Error::new(io::ErrorKind::InvalidData, e)
}

/// Implements [`CsvRecord`] for a struct whose fields are all [`CsvField`]s: the header
/// is the field names in the order given (give them in layout order), one cell each.
/// Every message of the contract gets its CSV form from this macro; a record type of
/// another crate (a joined trace, a sweep row) uses the same one.
///
/// ```
/// #[derive(Debug, Default, PartialEq)]
/// struct Row { seq: u64, y_um: f64 }
/// wire::csv_record!(Row { seq, y_um });
///
/// use wire::trace::CsvRecord;
/// assert_eq!(Row::csv_header(), "seq,y_um");
/// let mut line = Vec::new();
/// Row { seq: 3, y_um: 0.1 }.write_csv_row(&mut line).unwrap();
/// assert_eq!(line, b"3,0.1\n");
/// assert_eq!(Row::parse_csv_row("3,0.1").unwrap(), Row { seq: 3, y_um: 0.1 });
/// ```
#[macro_export]
macro_rules! csv_record {
    ($name:ident { $($field:ident),* $(,)? }) => {
        impl $crate::trace::CsvRecord for $name {
            const COLUMNS: &'static [&'static str] = &[$(stringify!($field)),*];

            fn write_record<W: std::io::Write>(
                &self,
                w: &mut $crate::trace::csv::Writer<W>,
                cell: &mut String,
            ) -> $crate::trace::csv::Result<()> {
                $(
                    cell.clear();
                    $crate::trace::CsvField::write_field(&self.$field, cell);
                    w.write_field(cell.as_bytes())?;
                )*
                w.write_record(None::<&[u8]>)
            }

            fn from_record(
                record: &$crate::trace::csv::StringRecord,
            ) -> Result<Self, $crate::trace::ParseRowError> {
                let mut cells = record.iter();
                let row = Self {
                    $(
                        $field: {
                            let cell = cells.next().ok_or($crate::trace::ParseRowError::MissingColumn {
                                column: stringify!($field),
                            })?;
                            $crate::trace::CsvField::parse_field(cell).ok_or_else(|| {
                                $crate::trace::ParseRowError::BadValue {
                                    column: stringify!($field),
                                    value: cell.to_string(),
                                }
                            })?
                        },
                    )*
                };
                if cells.next().is_some() {
                    return Err($crate::trace::ParseRowError::ExtraColumns {
                        expected: <Self as $crate::trace::CsvRecord>::COLUMNS.len(),
                    });
                }
                Ok(row)
            }
        }
    };
}

/// Why a trace file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    /// The file system refused.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        source: io::Error,
    },
    /// The header is not the one of the expected message.
    #[error("{path}: header `{found}` is not the expected `{expected}`")]
    Header {
        /// The file.
        path: PathBuf,
        /// What the file has.
        found: String,
        /// What the message needs.
        expected: String,
    },
    /// A line could not be read.
    #[error("{path}:{line}: {source}")]
    Row {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        source: ParseRowError,
    },
}

/// Writes `rows` to `path` as CSV (header first), through a temporary file in the same
/// folder that is renamed into place when complete.
pub fn write_csv<T: CsvRecord>(path: &Path, rows: &[T]) -> Result<(), TraceError> {
    let io_err = |source| TraceError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".partial");
    let tmp = PathBuf::from(tmp);
    let file = File::create(&tmp).map_err(io_err)?;
    let body = (|| -> io::Result<()> {
        let mut w = csv::WriterBuilder::new()
            .buffer_capacity(1 << 20)
            .from_writer(file);
        w.write_record(T::COLUMNS).map_err(io_error)?;
        let mut cell = String::new();
        for r in rows {
            r.write_record(&mut w, &mut cell).map_err(io_error)?;
        }
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()
    })();
    if let Err(e) = body {
        let _ = std::fs::remove_file(&tmp);
        return Err(io_err(e));
    }
    std::fs::rename(&tmp, path).map_err(io_err)
}

/// Reads a trace written by [`write_csv`], checking its header.
pub fn read_csv<T: CsvRecord>(path: &Path) -> Result<Vec<T>, TraceError> {
    let io_err = |source| TraceError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut rd = reader(File::open(path).map_err(io_err)?);
    let mut record = csv::StringRecord::new();
    let expected = T::csv_header();
    let header = if rd
        .read_record(&mut record)
        .map_err(|e| io_err(io_error(e)))?
    {
        record.iter().collect::<Vec<_>>().join(",")
    } else {
        String::new()
    };
    if header.trim_end() != expected {
        return Err(TraceError::Header {
            path: path.to_path_buf(),
            found: header,
            expected,
        });
    }
    let mut rows = Vec::new();
    while rd
        .read_record(&mut record)
        .map_err(|e| io_err(io_error(e)))?
    {
        // A line of blanks (csv skips empty ones).
        if record.len() == 1 && record[0].trim().is_empty() {
            continue;
        }
        rows.push(T::from_record(&record).map_err(|source| TraceError::Row {
            path: path.to_path_buf(),
            line: record.position().map_or(0, |p| p.line() as usize),
            source,
        })?);
    }
    Ok(rows)
}

/// A trace recorded in the loop: its storage is allocated up front, and a push never
/// allocates. When full it stops recording and counts what it dropped, so a long run
/// keeps its beginning and says how much is missing.
#[derive(Debug)]
pub struct TraceBuffer<T> {
    rows: Vec<T>,
    dropped: u64,
}

impl<T: Copy + Default> TraceBuffer<T> {
    /// A buffer for `capacity` messages, its memory touched now so that the first pushes
    /// take no page faults.
    pub fn with_capacity(capacity: usize) -> Self {
        let mut rows = Vec::with_capacity(capacity);
        rows.resize(capacity, T::default());
        rows.clear();
        Self { rows, dropped: 0 }
    }

    /// Records one message, or counts it as dropped when the buffer is full.
    #[inline]
    pub fn push(&mut self, row: T) {
        if self.rows.len() < self.rows.capacity() {
            self.rows.push(row);
        } else {
            self.dropped += 1;
        }
    }

    /// What was recorded.
    pub fn rows(&self) -> &[T] {
        &self.rows
    }

    /// Messages not recorded because the buffer was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{PlantTruth, PositionSample};

    #[test]
    fn a_trace_reads_back_bit_identical() {
        let dir = std::env::temp_dir().join(format!("wire-trace-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("truth.csv");
        let rows = vec![
            PlantTruth {
                seq: 0,
                y_um: 0.1 + 0.2,
                d_um: 1e-300,
                lateness_ns: -12,
                yv_um: f64::INFINITY,
                ..Default::default()
            },
            PlantTruth {
                seq: 1,
                y_um: -std::f64::consts::PI,
                yp_um: f64::MIN_POSITIVE,
                miss: 1,
                ..Default::default()
            },
        ];
        write_csv(&path, &rows).unwrap();
        let back: Vec<PlantTruth> = read_csv(&path).unwrap();
        assert_eq!(back.len(), 2);
        for (a, b) in rows.iter().zip(&back) {
            assert_eq!(a.y_um.to_bits(), b.y_um.to_bits());
            assert_eq!(a.d_um.to_bits(), b.d_um.to_bits());
            assert_eq!(a, b);
        }
        assert!(!dir.join("truth.csv.partial").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[derive(Debug, Default, PartialEq)]
    struct Row {
        seq: u64,
        lateness_ns: i64,
        miss: u32,
        y_um: f64,
    }
    crate::csv_record!(Row {
        seq,
        lateness_ns,
        miss,
        y_um
    });

    #[test]
    fn the_file_is_the_hand_written_writers_byte_for_byte() {
        // What the writer before the `csv` crate wrote: the names, then `{}` of the
        // integers and `{:?}` of the floats, comma-separated, `\n` after each line.
        let dir = std::env::temp_dir().join(format!("wire-trace-b-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rows.csv");
        let ys = [
            0.1 + 0.2,
            1e-300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -0.0,
            1e16,
            123_456.0,
            -std::f64::consts::PI,
            f64::MIN_POSITIVE,
        ];
        let rows: Vec<Row> = ys
            .iter()
            .enumerate()
            .map(|(k, &y_um)| Row {
                seq: k as u64 * 1_000_000_007,
                lateness_ns: -(k as i64) * 12,
                miss: k as u32 % 2,
                y_um,
            })
            .collect();
        write_csv(&path, &rows).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            "seq,lateness_ns,miss,y_um\n\
             0,0,0,0.30000000000000004\n\
             1000000007,-12,1,1e-300\n\
             2000000014,-24,0,inf\n\
             3000000021,-36,1,-inf\n\
             4000000028,-48,0,NaN\n\
             5000000035,-60,1,-0.0\n\
             6000000042,-72,0,1e16\n\
             7000000049,-84,1,123456.0\n\
             8000000056,-96,0,-3.141592653589793\n\
             9000000063,-108,1,2.2250738585072014e-308\n"
        );
        let back: Vec<Row> = read_csv(&path).unwrap();
        for (a, b) in rows.iter().zip(&back) {
            assert_eq!(
                (a.seq, a.lateness_ns, a.miss, a.y_um.to_bits()),
                (b.seq, b.lateness_ns, b.miss, b.y_um.to_bits())
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn blank_lines_are_skipped_and_a_bad_line_is_named_by_its_number() {
        let dir = std::env::temp_dir().join(format!("wire-trace-l-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rows.csv");
        std::fs::write(
            &path,
            "seq,lateness_ns,miss,y_um\n\n0,0,0,1.0\r\n   \n1,2,3,4.5\n2,0,0,x\n",
        )
        .unwrap();
        let err = read_csv::<Row>(&path).unwrap_err();
        match err {
            TraceError::Row { line, source, .. } => {
                assert_eq!(line, 6);
                assert_eq!(
                    source,
                    ParseRowError::BadValue {
                        column: "y_um",
                        value: "x".into()
                    }
                );
            }
            e => panic!("{e}"),
        }
        std::fs::write(
            &path,
            "seq,lateness_ns,miss,y_um\n\n0,0,0,1.0\r\n   \n1,2,3,4.5\n",
        )
        .unwrap();
        let rows: Vec<Row> = read_csv(&path).unwrap();
        assert_eq!(
            rows,
            [
                Row {
                    y_um: 1.0,
                    ..Row::default()
                },
                Row {
                    seq: 1,
                    lateness_ns: 2,
                    miss: 3,
                    y_um: 4.5
                }
            ]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_trace_of_another_message_is_refused_by_its_header() {
        let dir = std::env::temp_dir().join(format!("wire-trace-h-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.csv");
        write_csv(&path, &[PositionSample::default()]).unwrap();
        let err = read_csv::<PlantTruth>(&path).unwrap_err();
        assert!(matches!(err, TraceError::Header { .. }), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_bad_cell_names_its_line_and_column() {
        let err = PositionSample::parse_csv_row("1,0.0,abc,0,25000,10000,0,0,7").unwrap_err();
        assert_eq!(
            err,
            ParseRowError::BadValue {
                column: "y_meas_um",
                value: "abc".into()
            }
        );
        assert!(matches!(
            PositionSample::parse_csv_row("1,0.0"),
            Err(ParseRowError::MissingColumn {
                column: "y_meas_um"
            })
        ));
        assert!(matches!(
            PositionSample::parse_csv_row("1,0.0,0,0,1,1,0,0,7,0,0,9"),
            Err(ParseRowError::ExtraColumns { expected: 11 })
        ));
    }

    #[test]
    fn a_full_buffer_counts_what_it_drops() {
        let mut b = TraceBuffer::<PositionSample>::with_capacity(2);
        for seq in 0..5 {
            b.push(PositionSample {
                seq,
                ..Default::default()
            });
        }
        assert_eq!(b.rows().len(), 2);
        assert_eq!(b.rows()[1].seq, 1);
        assert_eq!(b.dropped(), 3);
    }
}
