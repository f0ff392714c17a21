//! `cases.csv`: one row per case, written so that it reads back to the same values
//! (floats in Rust's shortest round-trip form), which is what lets `launch sweep merge`
//! rebuild every output of a sharded sweep byte for byte.
//!
//! Columns (units in the names; an empty cell is "not settled" or "not a family member"):
//!
//! | column | what |
//! |---|---|
//! | `case` | the case's number in the sweep (the order of the grid) |
//! | `controller`, `mode` | the controller (`paper` or its file) and the mode (`vcm-only`) |
//! | `drive`, `member` | the drive (`paper`, a drive file or a family file) and the member of the family |
//! | `vcm_shift_pct`, `pzt_shift_pct` | the member's resonance shifts |
//! | `damping_factor`, `vcm_gain_pct`, `pzt_gain_pct` | the member's damping factor and gain variations |
//! | `each_shift_pct`, `each_damping_factor` | what each resonance changes on its own (a family of independent variations), `;`-separated in the family's resonance order; empty otherwise |
//! | `td_us`, `seed` | the computation delay and the seed |
//! | `length_um` | the signed seek length |
//! | `settled_5pct`, `settling_5pct_ms` | settled into ±5 % of the length (the paper's), and when |
//! | `settled_track`, `settling_track_ms` | settled into the track window (±10 % of a 250 nm pitch), and when |
//! | `overshoot_um`, `overshoot_pct` | overshoot past the target |
//! | `rise_time_ms` | 10–90 % rise time |
//! | `pzt_stroke_um` | largest PZT displacement |

use std::io::{Read, Write};

use plant_node::family::{EachResonance, Variation, MAX_EACH};
use servo_node::Mode;

use super::run::CaseRow;

/// The header of `cases.csv`.
pub const HEADER: [&str; 23] = [
    "case",
    "controller",
    "mode",
    "drive",
    "member",
    "vcm_shift_pct",
    "pzt_shift_pct",
    "damping_factor",
    "vcm_gain_pct",
    "pzt_gain_pct",
    "each_shift_pct",
    "each_damping_factor",
    "td_us",
    "seed",
    "length_um",
    "settled_5pct",
    "settling_5pct_ms",
    "settled_track",
    "settling_track_ms",
    "overshoot_um",
    "overshoot_pct",
    "rise_time_ms",
    "pzt_stroke_um",
];

/// Why `cases.csv` could not be read back.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The csv layer refused (I/O, quoting).
    #[error("cases.csv: {0}")]
    Csv(#[from] ::csv::Error),
    /// The header is not the one this version writes.
    #[error("cases.csv: header {found:?} is not this version's {expected:?}")]
    Header {
        /// What the file has.
        found: Vec<String>,
        /// What was expected.
        expected: Vec<String>,
    },
    /// A cell does not parse.
    #[error("cases.csv line {line}: column {column} = {value:?}: {reason}")]
    Cell {
        /// 1-based line.
        line: u64,
        /// The column.
        column: &'static str,
        /// The cell.
        value: String,
        /// What was expected.
        reason: &'static str,
    },
}

/// One of the `each_*` cells: the values in use, `;`-separated.
fn each_cell(values: &[f64]) -> String {
    values
        .iter()
        .map(f64::to_string)
        .collect::<Vec<_>>()
        .join(";")
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

/// Writes the header and `rows` (in the given order).
///
/// # Errors
/// The writer's error.
pub fn write_rows(w: impl Write, rows: &[CaseRow]) -> Result<(), ::csv::Error> {
    let mut out = ::csv::WriterBuilder::new().from_writer(w);
    out.write_record(HEADER)?;
    for r in rows {
        let v = &r.variation;
        out.write_record([
            r.case.to_string(),
            r.controller.clone(),
            r.mode.as_str().to_string(),
            r.drive.clone(),
            r.member.map(|m| m.to_string()).unwrap_or_default(),
            v.vcm_resonance_shift_pct.to_string(),
            v.pzt_resonance_shift_pct.to_string(),
            v.resonance_damping_factor.to_string(),
            v.vcm_gain_pct.to_string(),
            v.pzt_gain_pct.to_string(),
            each_cell(&v.each.shift_pct[..v.each.len]),
            each_cell(&v.each.damping_factor[..v.each.len]),
            r.td_us.to_string(),
            r.seed.to_string(),
            r.length_um.to_string(),
            r.settling_5pct_ms.is_some().to_string(),
            opt(r.settling_5pct_ms),
            r.settling_track_ms.is_some().to_string(),
            opt(r.settling_track_ms),
            r.overshoot_um.to_string(),
            r.overshoot_pct.to_string(),
            opt(r.rise_time_ms),
            r.pzt_stroke_um.to_string(),
        ])?;
    }
    out.flush()?;
    Ok(())
}

/// The rows as `cases.csv` text.
pub fn to_string(rows: &[CaseRow]) -> String {
    let mut buf = Vec::new();
    write_rows(&mut buf, rows).expect("writing to memory cannot fail");
    String::from_utf8(buf).expect("every cell is UTF-8")
}

/// Reads `cases.csv` back.
///
/// # Errors
/// [`CsvError`] naming the line and the column.
pub fn read_rows(r: impl Read) -> Result<Vec<CaseRow>, CsvError> {
    let mut rd = ::csv::ReaderBuilder::new().from_reader(r);
    let header: Vec<String> = rd.headers()?.iter().map(str::to_owned).collect();
    if header != HEADER {
        return Err(CsvError::Header {
            found: header,
            expected: HEADER.iter().map(|s| (*s).to_owned()).collect(),
        });
    }
    let mut rows = Vec::new();
    for rec in rd.records() {
        let rec = rec?;
        let line = rec.position().map_or(0, |p| p.line());
        let cell = |i: usize| rec.get(i).unwrap_or("");
        let bad = |i: usize, reason: &'static str| CsvError::Cell {
            line,
            column: HEADER[i],
            value: cell(i).to_owned(),
            reason,
        };
        let f = |i: usize| -> Result<f64, CsvError> {
            cell(i).parse::<f64>().map_err(|_| bad(i, "a number"))
        };
        let of = |i: usize| -> Result<Option<f64>, CsvError> {
            if cell(i).is_empty() {
                Ok(None)
            } else {
                f(i).map(Some)
            }
        };
        let u = |i: usize| -> Result<u64, CsvError> {
            cell(i).parse::<u64>().map_err(|_| bad(i, "a whole number"))
        };
        let flag = |i: usize, value: Option<f64>| -> Result<(), CsvError> {
            let expected = if value.is_some() { "true" } else { "false" };
            if cell(i) == expected {
                Ok(())
            } else {
                Err(bad(i, "the settled flag of the time beside it"))
            }
        };
        let list = |i: usize| -> Result<Vec<f64>, CsvError> {
            if cell(i).is_empty() {
                return Ok(Vec::new());
            }
            cell(i)
                .split(';')
                .map(|v| {
                    v.parse::<f64>()
                        .map_err(|_| bad(i, "numbers separated by `;`"))
                })
                .collect()
        };
        let each = |i: usize, j: usize| -> Result<EachResonance, CsvError> {
            let (shift, factor) = (list(i)?, list(j)?);
            if shift.len() != factor.len() || shift.len() > MAX_EACH {
                return Err(bad(j, "as many factors as shifts, at most MAX_EACH"));
            }
            let mut e = EachResonance {
                len: shift.len(),
                ..EachResonance::default()
            };
            e.shift_pct[..shift.len()].copy_from_slice(&shift);
            e.damping_factor[..factor.len()].copy_from_slice(&factor);
            Ok(e)
        };
        let settling_5pct_ms = of(16)?;
        flag(15, settling_5pct_ms)?;
        let settling_track_ms = of(18)?;
        flag(17, settling_track_ms)?;
        rows.push(CaseRow {
            case: u(0)? as usize,
            controller: cell(1).to_owned(),
            mode: Mode::from_name(cell(2)).ok_or_else(|| bad(2, "a mode name"))?,
            drive: cell(3).to_owned(),
            member: if cell(4).is_empty() {
                None
            } else {
                Some(u(4)? as usize)
            },
            variation: Variation {
                vcm_resonance_shift_pct: f(5)?,
                pzt_resonance_shift_pct: f(6)?,
                resonance_damping_factor: f(7)?,
                vcm_gain_pct: f(8)?,
                pzt_gain_pct: f(9)?,
                // The case's Td is in its own column.
                td_s: None,
                each: each(10, 11)?,
            },
            td_us: f(12)?,
            seed: u(13)?,
            length_um: f(14)?,
            settling_5pct_ms,
            settling_track_ms,
            overshoot_um: f(19)?,
            overshoot_pct: f(20)?,
            rise_time_ms: of(21)?,
            pzt_stroke_um: f(22)?,
        });
    }
    Ok(rows)
}
