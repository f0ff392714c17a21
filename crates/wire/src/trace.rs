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

use std::fs::File;
use std::io::{self, BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

/// A field of a message that can be written to and read from one CSV cell.
pub trait CsvField: Sized {
    /// Writes the value, exactly.
    fn write_field<W: Write>(&self, w: &mut W) -> io::Result<()>;
    /// Parses a cell written by [`CsvField::write_field`].
    fn parse_field(cell: &str) -> Option<Self>;
}

macro_rules! int_field {
    ($($t:ty),*) => {$(
        impl CsvField for $t {
            fn write_field<W: Write>(&self, w: &mut W) -> io::Result<()> {
                write!(w, "{self}")
            }
            fn parse_field(cell: &str) -> Option<Self> {
                cell.trim().parse().ok()
            }
        }
    )*};
}
int_field!(u64, i64, u32);

impl CsvField for f64 {
    fn write_field<W: Write>(&self, w: &mut W) -> io::Result<()> {
        // Debug is the shortest round-trip form and switches to exponent notation for
        // very small or large magnitudes (Display would print 300 zeros for 1e-300).
        write!(w, "{self:?}")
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

/// A message that a trace can hold, one CSV line each.
pub trait CsvRecord: Sized {
    /// The field names, in layout order: the header of the file.
    const COLUMNS: &'static [&'static str];
    /// Writes one line (with its newline).
    fn write_csv_row<W: Write>(&self, w: &mut W) -> io::Result<()>;
    /// Reads one line written by [`CsvRecord::write_csv_row`].
    fn parse_csv_row(line: &str) -> Result<Self, ParseRowError>;
    /// The header line, without newline.
    fn csv_header() -> String {
        Self::COLUMNS.join(",")
    }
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

            fn write_csv_row<W: std::io::Write>(&self, w: &mut W) -> std::io::Result<()> {
                let mut first = true;
                $(
                    if !first {
                        w.write_all(b",")?;
                    }
                    first = false;
                    $crate::trace::CsvField::write_field(&self.$field, w)?;
                )*
                let _ = first;
                w.write_all(b"\n")
            }

            fn parse_csv_row(line: &str) -> Result<Self, $crate::trace::ParseRowError> {
                let mut cells = line.trim_end_matches(['\r', '\n']).split(',');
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
    let mut w = BufWriter::with_capacity(1 << 20, file);
    let body = (|| -> io::Result<()> {
        w.write_all(T::csv_header().as_bytes())?;
        w.write_all(b"\n")?;
        for r in rows {
            r.write_csv_row(&mut w)?;
        }
        w.flush()?;
        w.get_ref().sync_all()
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
    let mut lines = BufReader::new(File::open(path).map_err(io_err)?).lines();
    let expected = T::csv_header();
    let header = lines
        .next()
        .transpose()
        .map_err(io_err)?
        .unwrap_or_default();
    if header.trim_end() != expected {
        return Err(TraceError::Header {
            path: path.to_path_buf(),
            found: header,
            expected,
        });
    }
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate() {
        let line = line.map_err(io_err)?;
        if line.trim().is_empty() {
            continue;
        }
        rows.push(T::parse_csv_row(&line).map_err(|source| TraceError::Row {
            path: path.to_path_buf(),
            line: i + 2,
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
