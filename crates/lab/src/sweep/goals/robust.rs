//! The goals of a controller that is robust and fast at once (issue 24), checked with the
//! sweep:
//!
//! 1. On the nominal drive, at Table I's lengths (both directions): within one sample of
//!    the tuned schedule (`controllers/tuned.toml`).
//! 2. On the nominal drive, at every length of the default sweep (90, both directions):
//!    no later than conventional + 1 sample wherever conventional settles.
//! 3. On the nominal drive: dual-stage track-following PES 3σ (`launch paper`'s run) at
//!    most 135 nm.
//! 4. Over a family of independent variations (`drives/family-independent.toml`): every
//!    Table I seek (both directions) settles within 1 ms.
//! 5. Over the family, at those seeks: no later than conventional + 1 sample wherever
//!    conventional settles.
//!
//! And it reports the dual-stage PES 3σ over the family (median and worst, 2 s of track
//! following per member). "Conventional" is the paper's controller in conventional mode;
//! the candidate and the tuned schedule run in proposed mode. Settling is the paper's:
//! ±5 % of the length.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use plant_node::family::DriveFamily;
use rayon::prelude::*;
use servo_node::{ControllerConfig, Mode};

use super::{list, ms, one_sample_ms, sweep_rows, Goal};
use crate::paper::{reproduce, run_track_following, PaperSetup, TABLE1_LENGTHS_UM};
use crate::sweep::grid::{Directions, LengthsFile, SweepFile, PAPER};
use crate::sweep::run::CaseRow;

/// Settling within this on every family seek, ms (goal 4).
pub const FAMILY_SETTLE_MS: f64 = 1.0;
/// The nominal drive's dual-stage PES 3σ at most this, nm (goal 3).
pub const PES_MAX_NM: f64 = 135.0;

/// What to check.
#[derive(Clone, Debug)]
pub struct RobustSetup {
    /// The candidate controller file.
    pub candidate: String,
    /// The tuned schedule it is held to at Table I's lengths (goal 1).
    pub tuned: String,
    /// The family of independent variations (goals 4, 5).
    pub family: String,
    /// Lengths on the nominal drive (goal 2).
    pub lengths: LengthsFile,
    /// Lengths over the family (goals 4, 5): Table I's, both directions, by default.
    pub family_lengths: LengthsFile,
    /// Whether to measure the PES over the family (the report; goal 3 always runs).
    pub family_pes: bool,
}

impl RobustSetup {
    /// The checks for `candidate`: the default sweep's lengths on the nominal
    /// drive, Table I's over `family`.
    pub fn new(candidate: &str, tuned: &str, family: &str) -> Self {
        Self {
            candidate: candidate.to_owned(),
            tuned: tuned.to_owned(),
            family: family.to_owned(),
            lengths: LengthsFile::default(),
            family_lengths: LengthsFile {
                values_um: Some(TABLE1_LENGTHS_UM.to_vec()),
                directions: Some(Directions::Both),
                ..LengthsFile::default()
            },
            family_pes: true,
        }
    }
}

/// One length: the worst of the cases there (both directions; every member over the
/// family), ms (`None`: some case did not settle).
#[derive(Clone, Debug, PartialEq)]
pub struct RobustRow {
    /// |L|, µm.
    pub length_um: f64,
    /// The paper's conventional control.
    pub conventional_ms: Option<f64>,
    /// The tuned schedule (nominal drive only).
    pub tuned_ms: Option<f64>,
    /// The candidate.
    pub candidate_ms: Option<f64>,
}

/// The PES 3σ over the family.
#[derive(Clone, Debug, PartialEq)]
pub struct FamilyPes {
    /// Members measured.
    pub members: usize,
    /// Median, nm.
    pub median_nm: f64,
    /// Worst, nm (infinite: a member's loop diverged).
    pub worst_nm: f64,
    /// The worst member.
    pub worst_member: usize,
}

/// What the check found.
#[derive(Clone, Debug)]
pub struct RobustReport {
    /// Nominal drive, per |L|.
    pub nominal: Vec<RobustRow>,
    /// Over the family, per |L|.
    pub family: Vec<RobustRow>,
    /// Family seeks: (cases, conventional settled, candidate settled).
    pub family_counts: (usize, usize, usize),
    /// Nominal dual-stage PES 3σ: (tuned, candidate), nm.
    pub pes_nm: (f64, f64),
    /// The PES over the family.
    pub family_pes: Option<FamilyPes>,
    /// Every goal.
    pub goals: Vec<Goal>,
}

/// (candidate, conventional, tuned) settling, ms.
type Three = [Option<f64>; 3];
/// (member, signed length).
type At = (Option<usize>, f64);

fn three(rows: &[CaseRow], s: &RobustSetup) -> Vec<(At, Three)> {
    let mut order = Vec::new();
    let mut map: HashMap<(Option<usize>, u64), Three> = HashMap::new();
    for r in rows {
        let slot = match (r.controller.as_str(), r.mode) {
            (c, Mode::Proposed) if c == s.candidate => 0,
            (PAPER, Mode::Conventional) => 1,
            (c, Mode::Proposed) if c == s.tuned => 2,
            _ => continue,
        };
        let k = (r.member, r.length_um.to_bits());
        if !map.contains_key(&k) {
            order.push((r.member, r.length_um));
        }
        map.entry(k).or_insert([None; 3])[slot] = r.settling_5pct_ms;
    }
    order
        .into_iter()
        .map(|(m, l)| ((m, l), map[&(m, l.to_bits())]))
        .collect()
}

/// The worst per |L| (a case that never settled is the worst).
fn worst_by_length(t: &[(At, Three)]) -> Vec<RobustRow> {
    let worse = |a: Option<f64>, b: Option<f64>| Some(a?.max(b?));
    let mut out: Vec<RobustRow> = Vec::new();
    for ((_, l), [ca, co, tu]) in t {
        match out.iter_mut().find(|r| r.length_um == l.abs()) {
            Some(r) => {
                r.candidate_ms = worse(r.candidate_ms, *ca);
                r.conventional_ms = worse(r.conventional_ms, *co);
                r.tuned_ms = worse(r.tuned_ms, *tu);
            }
            None => out.push(RobustRow {
                length_um: l.abs(),
                conventional_ms: *co,
                tuned_ms: *tu,
                candidate_ms: *ca,
            }),
        }
    }
    out.sort_by(|a, b| a.length_um.total_cmp(&b.length_um));
    out
}

/// Goals 1 and 2 (the nominal drive).
fn nominal(s: &RobustSetup, goals: &mut Vec<Goal>) -> anyhow::Result<Vec<RobustRow>> {
    let slack = one_sample_ms();
    let rows = sweep_rows(&SweepFile {
        lengths: s.lengths.clone(),
        modes: Some(vec![Mode::Proposed, Mode::Conventional]),
        controllers: Some(vec![PAPER.to_owned(), s.tuned.clone(), s.candidate.clone()]),
        drives: Some(vec![PAPER.to_owned()]),
        ..SweepFile::default()
    })?;
    let t = three(&rows, s);
    let (mut vs_tuned, mut vs_conv) = (Vec::new(), Vec::new());
    for ((_, l), [ca, co, tu]) in &t {
        if TABLE1_LENGTHS_UM.contains(&l.abs()) {
            if let Some(r) = tu {
                if ca.is_none_or(|v| v > r + slack) {
                    vs_tuned.push(format!("{l} µm: {} vs tuned {r:.3}", ms(*ca)));
                }
            }
        }
        if let Some(c) = co {
            if ca.is_none_or(|v| v > c + slack) {
                vs_conv.push(format!("{l} µm: {} vs conventional {c:.3}", ms(*ca)));
            }
        }
    }
    goals.push(Goal {
        name: "nominal drive, Table I lengths: within 1 sample of the tuned schedule".to_owned(),
        met: vs_tuned.is_empty(),
        detail: list(&vs_tuned),
    });
    goals.push(Goal {
        name: format!(
            "nominal drive, {} lengths: <= conventional + 1 sample",
            t.len()
        ),
        met: vs_conv.is_empty(),
        detail: list(&vs_conv),
    });
    Ok(worst_by_length(&t))
}

/// Goals 4 and 5 (the family): the rows and the counts.
fn family(
    s: &RobustSetup,
    goals: &mut Vec<Goal>,
) -> anyhow::Result<(Vec<RobustRow>, (usize, usize, usize))> {
    let slack = one_sample_ms();
    let rows = sweep_rows(&SweepFile {
        lengths: s.family_lengths.clone(),
        modes: Some(vec![Mode::Proposed, Mode::Conventional]),
        controllers: Some(vec![PAPER.to_owned(), s.candidate.clone()]),
        drives: Some(Vec::new()),
        families: Some(vec![s.family.clone()]),
        ..SweepFile::default()
    })?;
    let t = three(&rows, s);
    let (mut slow, mut vs_conv) = (Vec::new(), Vec::new());
    let (mut conv_settled, mut settled) = (0, 0);
    for ((m, l), [ca, co, _]) in &t {
        let member = m.unwrap_or(0);
        settled += usize::from(ca.is_some());
        if ca.is_none_or(|v| v > FAMILY_SETTLE_MS + 1e-9) {
            slow.push(format!("member {member} at {l} µm: {}", ms(*ca)));
        }
        if let Some(c) = co {
            conv_settled += 1;
            if ca.is_none_or(|v| v > c + slack) {
                vs_conv.push(format!(
                    "member {member} at {l} µm: {} vs conventional {c:.3}",
                    ms(*ca)
                ));
            }
        }
    }
    goals.push(Goal {
        name: format!(
            "family {}, {} seeks: every one settles within {FAMILY_SETTLE_MS} ms",
            s.family,
            t.len()
        ),
        met: slow.is_empty(),
        detail: list(&slow),
    });
    goals.push(Goal {
        name: format!(
            "family {}: <= conventional + 1 sample wherever conventional settles ({conv_settled} seeks)",
            s.family
        ),
        met: vs_conv.is_empty(),
        detail: list(&vs_conv),
    });
    Ok((worst_by_length(&t), (t.len(), conv_settled, settled)))
}

/// The dual-stage PES 3σ of `controller` on every member of `family`, nm (infinite for a
/// member whose loop diverged), in member order.
///
/// # Errors
/// A file that cannot be read, a loop that cannot be built.
pub fn family_pes_nm(family: &Path, controller: &ControllerConfig) -> anyhow::Result<Vec<f64>> {
    let members = DriveFamily::load(family)?.members()?;
    members
        .par_iter()
        .map(|m| {
            let setup = PaperSetup {
                drive: m.drive.clone(),
                controller: controller.clone(),
                ..PaperSetup::default()
            };
            let trace = run_track_following(&setup, Mode::Proposed)?;
            Ok(monitor::pes_stats(&trace.pes_um(0)).map_or(f64::INFINITY, |s| s.three_sigma * 1e3))
        })
        .collect()
}

fn summarize(pes: &[f64]) -> FamilyPes {
    let mut sorted = pes.to_vec();
    sorted.sort_by(f64::total_cmp);
    let (worst_member, worst_nm) = pes
        .iter()
        .copied()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, f64::NAN));
    FamilyPes {
        members: pes.len(),
        median_nm: sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN),
        worst_nm,
        worst_member,
    }
}

/// Runs the checks.
///
/// # Errors
/// A file that cannot be read, a loop that cannot be built.
pub fn check(s: &RobustSetup) -> anyhow::Result<RobustReport> {
    let mut goals = Vec::new();
    let nominal = nominal(s, &mut goals)?;
    let candidate = ControllerConfig::load(Path::new(&s.candidate))?;
    let tuned = ControllerConfig::load(Path::new(&s.tuned))?;
    let pes = |controller: ControllerConfig| -> anyhow::Result<f64> {
        let r = reproduce(&PaperSetup {
            controller,
            ..PaperSetup::default()
        })?;
        Ok(r.track_following.pes_3sigma_dual_nm)
    };
    let pes_nm = (pes(tuned)?, pes(candidate.clone())?);
    goals.push(Goal {
        name: format!("nominal drive: dual-stage PES 3σ <= {PES_MAX_NM} nm"),
        met: pes_nm.1 <= PES_MAX_NM,
        detail: format!("{:.1} nm (tuned schedule {:.1} nm)", pes_nm.1, pes_nm.0),
    });
    let (family, family_counts) = family(s, &mut goals)?;
    let family_pes = if s.family_pes {
        Some(summarize(&family_pes_nm(Path::new(&s.family), &candidate)?))
    } else {
        None
    };
    Ok(RobustReport {
        nominal,
        family,
        family_counts,
        pes_nm,
        family_pes,
        goals,
    })
}

/// The tables and the verdicts.
pub fn render(r: &RobustReport) -> String {
    let mut s = String::from(
        "settling time (±5 %), ms, worst of +L and -L; Δ in samples (25 µs) against conventional\n",
    );
    let d = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => format!("{:+.0}", (a - b) / 0.025),
        _ => "-".to_owned(),
    };
    s.push_str("nominal drive\n  |L| (µm)  conventional     tuned  candidate  Δ conv  Δ tuned\n");
    for row in &r.nominal {
        let _ = writeln!(
            s,
            "{:>10}  {:>12}  {:>8}  {:>9}  {:>6}  {:>7}",
            row.length_um,
            ms(row.conventional_ms),
            ms(row.tuned_ms),
            ms(row.candidate_ms),
            d(row.candidate_ms, row.conventional_ms),
            d(row.candidate_ms, row.tuned_ms)
        );
    }
    let (n, c, k) = r.family_counts;
    let _ = writeln!(
        s,
        "\nfamily, worst member at each length ({n} seeks; conventional settles in {c}, the candidate in {k})\n  |L| (µm)  conventional  candidate"
    );
    for row in &r.family {
        let _ = writeln!(
            s,
            "{:>10}  {:>12}  {:>9}",
            row.length_um,
            ms(row.conventional_ms),
            ms(row.candidate_ms)
        );
    }
    let _ = writeln!(
        s,
        "\nPES 3σ, nominal drive: tuned {:.1} nm, candidate {:.1} nm",
        r.pes_nm.0, r.pes_nm.1
    );
    if let Some(p) = &r.family_pes {
        let _ = writeln!(
            s,
            "PES 3σ over the family ({} members): median {:.1} nm, worst {:.1} nm (member {})",
            p.members, p.median_nm, p.worst_nm, p.worst_member
        );
    }
    s.push('\n');
    s.push_str(&super::render_goals(&r.goals));
    s
}
