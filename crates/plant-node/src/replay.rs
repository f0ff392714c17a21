//! Open-loop replay of a command file through the drive (the `replay` command).
//!
//! Input: CSV with header exactly [`INPUT_HEADER`], row k holding the commands computed
//! for sample k, t_s = k·Ts within 1e-9 s. Output: CSV with header [`OUTPUT_HEADER`];
//! output row k is [`Drive::sample`] at t_k, taken *before* input row k is applied, so it
//! reflects input rows 0..k−1; input row k acts from t_k + Td and shows first in output
//! row k+1. The whole input is read and validated before anything is written, and the
//! output appears by renaming a finished temporary file in the same directory, so a
//! refused input or a failed write leaves no output file behind.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::drive::{Drive, Sample};

/// Header of the command file.
pub const INPUT_HEADER: &str = "t_s,u_vcm_v,u_pzt_v";
/// Header of the output file.
pub const OUTPUT_HEADER: &str = "t_s,y_um,yv_um,yp_um,y_meas_um,d_um";
/// Largest accepted |t_s − k·Ts|, s.
pub const TIME_TOLERANCE_S: f64 = 1e-9;

/// One command row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplayRow {
    /// Sample instant of the row, s.
    pub t_s: f64,
    /// VCM command, V (clipped by the drive).
    pub u_vcm_v: f64,
    /// PZT command, V (clipped by the drive).
    pub u_pzt_v: f64,
}

/// Why a replay could not run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The input could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// Input file.
        path: PathBuf,
        /// Operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The input is malformed; nothing was written.
    #[error("{path}, line {line}: {reason}")]
    Malformed {
        /// Input file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// What is wrong and what was expected.
        reason: String,
    },
    /// The output could not be written (no output file is left behind).
    #[error("cannot write {path}: {source}")]
    Write {
        /// Output file.
        path: PathBuf,
        /// Operating-system error.
        #[source]
        source: std::io::Error,
    },
}

/// Parses and validates command-file text for a drive sampled every `ts_s` seconds.
/// Errors are (1-based line, reason).
pub fn parse_input(text: &str, ts_s: f64) -> Result<Vec<ReplayRow>, (u64, String)> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut records = reader.records();
    let header = match records.next() {
        None => {
            return Err((
                1,
                format!("empty file: expected the header `{INPUT_HEADER}`"),
            ))
        }
        Some(Err(e)) => return Err((csv_line(&e), format!("unreadable CSV: {e}"))),
        Some(Ok(r)) => r,
    };
    let line = header.position().map_or(1, |p| p.line());
    if header.iter().collect::<Vec<_>>().join(",") != INPUT_HEADER {
        return Err((
            line,
            format!(
                "header is `{}`, expected exactly `{INPUT_HEADER}`",
                header.iter().collect::<Vec<_>>().join(",")
            ),
        ));
    }
    const NAMES: [&str; 3] = ["t_s", "u_vcm_v", "u_pzt_v"];
    let mut rows: Vec<ReplayRow> = Vec::new();
    for record in records {
        let record = record.map_err(|e| (csv_line(&e), format!("unreadable CSV: {e}")))?;
        let line = record.position().map_or(0, |p| p.line());
        if record.len() != 3 {
            return Err((
                line,
                format!("{} columns, expected 3 ({INPUT_HEADER})", record.len()),
            ));
        }
        let mut v = [0.0; 3];
        for (i, cell) in record.iter().enumerate() {
            let x: f64 = cell
                .parse()
                .map_err(|_| (line, format!("{} = `{cell}` is not a number", NAMES[i])))?;
            if !x.is_finite() {
                return Err((line, format!("{} = {x} is not finite", NAMES[i])));
            }
            v[i] = x;
        }
        let k = rows.len();
        let t_s = v[0];
        if let Some(prev) = rows.last() {
            if t_s <= prev.t_s {
                return Err((
                    line,
                    format!("t_s = {t_s} does not increase (previous row {})", prev.t_s),
                ));
            }
        }
        let expected = k as f64 * ts_s;
        if (t_s - expected).abs() > TIME_TOLERANCE_S {
            return Err((
                line,
                format!(
                    "t_s = {t_s}, expected {expected} (row {k} of a {} Hz sampling, k·Ts within {TIME_TOLERANCE_S} s)",
                    1.0 / ts_s
                ),
            ));
        }
        rows.push(ReplayRow {
            t_s,
            u_vcm_v: v[1],
            u_pzt_v: v[2],
        });
    }
    Ok(rows)
}

fn csv_line(e: &csv::Error) -> u64 {
    e.position().map_or(0, |p| p.line())
}

/// Reads and validates a command file (see [`parse_input`]).
pub fn read_input(path: &Path, ts_s: f64) -> Result<Vec<ReplayRow>, ReplayError> {
    let text = std::fs::read_to_string(path).map_err(|source| ReplayError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_input(&text, ts_s).map_err(|(line, reason)| ReplayError::Malformed {
        path: path.to_path_buf(),
        line,
        reason,
    })
}

/// Drives `drive` open loop: for each row k, records the sample at t_k, then applies the
/// row's commands. Returns one sample per row.
pub fn replay(drive: &mut Drive, rows: &[ReplayRow]) -> Vec<Sample> {
    rows.iter()
        .map(|r| {
            let s = drive.sample();
            drive.step(r.u_vcm_v, r.u_pzt_v);
            s
        })
        .collect()
}

/// Writes the samples as CSV ([`OUTPUT_HEADER`]) to a temporary file beside `path`, then
/// renames it to `path`; on any error the temporary file is removed.
pub fn write_output_atomic(path: &Path, samples: &[Sample]) -> Result<(), ReplayError> {
    let err = |source| ReplayError::Write {
        path: path.to_path_buf(),
        source,
    };
    let name = path
        .file_name()
        .ok_or_else(|| err(std::io::Error::other("the output path names no file")))?;
    let tmp = path.with_file_name(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::new(file);
        writeln!(w, "{OUTPUT_HEADER}")?;
        for s in samples {
            writeln!(
                w,
                "{},{},{},{},{},{}",
                s.t_s, s.y_um, s.yv_um, s.yp_um, s.y_meas_um, s.d_um
            )?;
        }
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(err(e));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const TS: f64 = 25e-6;

    #[test]
    fn a_well_formed_file_parses_row_by_row() {
        let rows = parse_input("t_s,u_vcm_v,u_pzt_v\n0,0.5,-0.25\n0.000025,1,2\n", TS).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(
            rows[1],
            ReplayRow {
                t_s: 25e-6,
                u_vcm_v: 1.0,
                u_pzt_v: 2.0
            }
        );
    }

    #[test]
    fn each_malformation_is_refused_with_its_line_number() {
        let cases: &[(&str, u64, &str)] = &[
            ("", 1, "empty"),
            ("t,u_vcm_v,u_pzt_v\n0,0,0\n", 1, "header"),
            ("t_s,u_vcm_v,u_pzt_v\n0,0,0\n0.000025,0\n", 3, "columns"),
            (
                "t_s,u_vcm_v,u_pzt_v\n0,0,0\n0.000025,x,0\n",
                3,
                "u_vcm_v = `x` is not a number",
            ),
            (
                "t_s,u_vcm_v,u_pzt_v\n0,0,inf\n",
                2,
                "u_pzt_v = inf is not finite",
            ),
            (
                "t_s,u_vcm_v,u_pzt_v\n0,0,0\n0.000025,0,0\n0.00002,0,0\n",
                4,
                "does not increase",
            ),
            (
                "t_s,u_vcm_v,u_pzt_v\n0,0,0\n0.00003,0,0\n",
                3,
                "expected 0.000025",
            ),
            ("t_s,u_vcm_v,u_pzt_v\n0.001,0,0\n", 2, "expected 0"),
        ];
        for (text, line, what) in cases {
            let (l, reason) = parse_input(text, TS).unwrap_err();
            assert_eq!(l, *line, "{text:?}: {reason}");
            assert!(reason.contains(what), "{text:?}: {reason}");
        }
    }

    #[test]
    fn a_time_off_by_less_than_a_nanosecond_is_accepted() {
        assert!(parse_input("t_s,u_vcm_v,u_pzt_v\n0,0,0\n0.0000250009,0,0\n", TS).is_ok());
        assert!(parse_input("t_s,u_vcm_v,u_pzt_v\n0,0,0\n0.0000250011,0,0\n", TS).is_err());
    }
}
