//! `launch sweep goals`: the goals of a tuned schedule, checked with the sweep (this
//! module), and those of a controller that is robust and fast at once ([`robust`]).
//!
//! 1. On the nominal drive, at every length of the sweep (both directions): tuned
//!    settles no later than conventional + 1 sample and no later than the paper's
//!    schedule + 1 sample (wherever that one settles).
//! 2. At the paper's six lengths it is at least as fast as the paper's schedule.
//! 3. Over the drive family, at every length: never slower than conventional by more
//!    than 1 sample in any case where conventional settles.
//! 4. Track-following PES 3σ (`launch paper`'s run) no worse than the paper's proposed
//!    control.
//!
//! "Conventional" and "the paper's schedule" are the paper's controller
//! (`controllers/paper.toml`) in conventional and proposed mode; "tuned" is the given
//! controller in proposed mode. Settling is the paper's: ±5 % of the length.

use std::collections::HashMap;
use std::fmt::Write as _;

use indicatif::ProgressBar;
use servo_node::{ControllerConfig, Mode};

pub mod robust;

use super::grid::{LengthsFile, Plan, SweepFile, PAPER};
use super::run::{run_cases, CaseRow};
use crate::paper::{reproduce, PaperSetup, TABLE1_LENGTHS_UM};

/// What to check.
#[derive(Clone, Debug)]
pub struct GoalsSetup {
    /// The tuned controller file.
    pub tuned: String,
    /// The drive family (goal 3), if any.
    pub family: Option<String>,
    /// Lengths on the nominal drive (goals 1, 2).
    pub lengths: LengthsFile,
    /// Lengths over the family (goal 3).
    pub family_lengths: LengthsFile,
    /// Whether to run the track-following comparison (goal 4).
    pub pes: bool,
}

/// One length on the nominal drive: the worst of its directions.
#[derive(Clone, Debug, PartialEq)]
pub struct LengthRow {
    /// |L|, µm.
    pub length_um: f64,
    /// Conventional, ms.
    pub conventional_ms: Option<f64>,
    /// The paper's schedule, ms.
    pub paper_ms: Option<f64>,
    /// Tuned, ms.
    pub tuned_ms: Option<f64>,
}

/// One goal and whether it is met.
#[derive(Clone, Debug, PartialEq)]
pub struct Goal {
    /// The goal in words.
    pub name: String,
    /// Met?
    pub met: bool,
    /// The cases that break it (at most 10 listed) or the figures.
    pub detail: String,
}

/// What the check found.
#[derive(Clone, Debug)]
pub struct GoalsReport {
    /// Goals 1–2, per length.
    pub nominal: Vec<LengthRow>,
    /// Goal 3: cases, cases where conventional settles, cases where tuned settles.
    pub family_counts: Option<(usize, usize, usize)>,
    /// Goal 4: PES 3σ of the paper's proposed control and of tuned, nm.
    pub pes_nm: Option<(f64, f64)>,
    /// Every goal.
    pub goals: Vec<Goal>,
}

impl GoalsReport {
    /// Whether every goal is met.
    pub fn all_met(&self) -> bool {
        self.goals.iter().all(|g| g.met)
    }
}

pub(crate) fn sweep_rows(file: &SweepFile) -> anyhow::Result<Vec<CaseRow>> {
    let plan = Plan::resolve(file)?;
    let all: Vec<usize> = (0..plan.grid.cases).collect();
    Ok(run_cases(&plan, &all, &ProgressBar::hidden())?)
}

/// (tuned, conventional, paper) settling times.
type Triple = [Option<f64>; 3];
/// A case without its controller and mode: (drive, member, signed length).
type Where = (String, Option<usize>, f64);

/// (tuned, conventional, paper) per (drive, member, signed length), in case order.
fn triples(rows: &[CaseRow], tuned: &str) -> Vec<(Where, Triple)> {
    let mut order = Vec::new();
    let mut map: HashMap<(String, Option<usize>, u64), Triple> = HashMap::new();
    for r in rows {
        let slot = match (r.controller.as_str(), r.mode) {
            (c, Mode::Proposed) if c == tuned => 0,
            (PAPER, Mode::Conventional) => 1,
            (PAPER, Mode::Proposed) => 2,
            _ => continue,
        };
        let k = (r.drive.clone(), r.member, r.length_um.to_bits());
        if !map.contains_key(&k) {
            order.push((r.drive.clone(), r.member, r.length_um));
        }
        map.entry(k).or_insert([None; 3])[slot] = r.settling_5pct_ms;
    }
    order
        .into_iter()
        .map(|(d, m, l)| {
            let t = map[&(d.clone(), m, l.to_bits())];
            ((d, m, l), t)
        })
        .collect()
}

fn worse(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    Some(a?.max(b?))
}

pub(crate) fn ms(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_owned(), |x| format!("{x:.3}"))
}

/// The worst of both directions per |L|, in the order of the lengths.
fn by_length(t: &[(Where, Triple)]) -> Vec<LengthRow> {
    let mut nominal: Vec<LengthRow> = Vec::new();
    for ((_, _, l), [tu, co, pa]) in t {
        let len = l.abs();
        match nominal.iter_mut().find(|r| r.length_um == len) {
            Some(r) => {
                r.tuned_ms = worse(r.tuned_ms, *tu);
                r.conventional_ms = worse(r.conventional_ms, *co);
                r.paper_ms = worse(r.paper_ms, *pa);
            }
            None => nominal.push(LengthRow {
                length_um: len,
                conventional_ms: *co,
                paper_ms: *pa,
                tuned_ms: *tu,
            }),
        }
    }
    nominal
}

/// At most 10 of `v`, `; `-separated, and how many more.
pub(crate) fn list(v: &[String]) -> String {
    let mut s = v.iter().take(10).cloned().collect::<Vec<_>>().join("; ");
    if v.len() > 10 {
        let _ = write!(s, "; and {} more", v.len() - 10);
    }
    s
}

/// One sample of the default controller, ms, with room for rounding.
pub(crate) fn one_sample_ms() -> f64 {
    ControllerConfig::default().timing.ts_s * 1e3 + 1e-9
}

/// The paper's and the given controller in proposed and conventional mode.
fn base_file(tuned: &str) -> SweepFile {
    SweepFile {
        modes: Some(vec![Mode::Proposed, Mode::Conventional]),
        controllers: Some(vec![PAPER.to_owned(), tuned.to_owned()]),
        ..SweepFile::default()
    }
}

/// Goals 1 and 2 on the nominal drive.
fn nominal_goals(s: &GoalsSetup, goals: &mut Vec<Goal>) -> anyhow::Result<Vec<LengthRow>> {
    let slack = one_sample_ms();
    let rows = sweep_rows(&SweepFile {
        lengths: s.lengths.clone(),
        drives: Some(vec![PAPER.to_owned()]),
        ..base_file(&s.tuned)
    })?;
    let t = triples(&rows, &s.tuned);
    let mut broken1 = Vec::new();
    let mut broken2 = Vec::new();
    for ((_, _, l), [tu, co, pa]) in &t {
        for (name, reference) in [("conventional", co), ("paper's schedule", pa)] {
            if let Some(r) = reference {
                if tu.is_none_or(|v| v > r + slack) {
                    broken1.push(format!("{l} µm: tuned {} vs {name} {r:.3}", ms(*tu)));
                }
            }
        }
        if TABLE1_LENGTHS_UM.contains(&l.abs()) {
            if let Some(p) = pa {
                if tu.is_none_or(|v| v > p + 1e-9) {
                    broken2.push(format!("{l} µm: tuned {} vs paper's {p:.3}", ms(*tu)));
                }
            }
        }
    }
    goals.push(Goal {
        name: format!(
            "nominal drive, {} lengths: tuned <= conventional + 1 sample and <= paper's schedule + 1 sample",
            t.len()
        ),
        met: broken1.is_empty(),
        detail: list(&broken1),
    });
    goals.push(Goal {
        name: "Table I lengths: tuned <= paper's schedule".to_owned(),
        met: broken2.is_empty(),
        detail: list(&broken2),
    });
    Ok(by_length(&t))
}

/// Goal 3 over a family: (cases, conventional settled, tuned settled).
fn family_goal(
    s: &GoalsSetup,
    family: &str,
    goals: &mut Vec<Goal>,
) -> anyhow::Result<(usize, usize, usize)> {
    let slack = one_sample_ms();
    let rows = sweep_rows(&SweepFile {
        lengths: s.family_lengths.clone(),
        drives: Some(Vec::new()),
        families: Some(vec![family.to_owned()]),
        ..base_file(&s.tuned)
    })?;
    let t = triples(&rows, &s.tuned);
    let mut broken = Vec::new();
    let (mut conv_settled, mut tuned_settled) = (0, 0);
    for ((_, m, l), [tu, co, _]) in &t {
        tuned_settled += usize::from(tu.is_some());
        if let Some(c) = co {
            conv_settled += 1;
            if tu.is_none_or(|v| v > c + slack) {
                broken.push(format!(
                    "member {} at {l} µm: tuned {} vs conventional {c:.3}",
                    m.unwrap_or(0),
                    ms(*tu)
                ));
            }
        }
    }
    goals.push(Goal {
        name: format!(
            "family {family}, {} cases: tuned <= conventional + 1 sample wherever conventional settles ({conv_settled} cases)",
            t.len()
        ),
        met: broken.is_empty(),
        detail: list(&broken),
    });
    Ok((t.len(), conv_settled, tuned_settled))
}

/// Goal 4: (paper's, tuned) dual-stage PES 3σ, nm.
fn pes_goal(s: &GoalsSetup, goals: &mut Vec<Goal>) -> anyhow::Result<(f64, f64)> {
    let paper = reproduce(&PaperSetup::default())?;
    let tuned = reproduce(&PaperSetup {
        controller: ControllerConfig::load(std::path::Path::new(&s.tuned))?,
        ..PaperSetup::default()
    })?;
    let (p, q) = (
        paper.track_following.pes_3sigma_dual_nm,
        tuned.track_following.pes_3sigma_dual_nm,
    );
    goals.push(Goal {
        name: "track-following PES 3σ: tuned <= paper's proposed control".to_owned(),
        met: q <= p,
        detail: format!("tuned {q:.1} nm, paper's {p:.1} nm"),
    });
    Ok((p, q))
}

/// Runs the checks of a tuned schedule (goals 1–4).
///
/// # Errors
/// A file that cannot be read, a loop that cannot be built.
pub fn check(s: &GoalsSetup) -> anyhow::Result<GoalsReport> {
    let mut goals = Vec::new();
    let nominal = nominal_goals(s, &mut goals)?;
    let family_counts = match &s.family {
        Some(f) => Some(family_goal(s, f, &mut goals)?),
        None => None,
    };
    let pes_nm = if s.pes {
        Some(pes_goal(s, &mut goals)?)
    } else {
        None
    };
    Ok(GoalsReport {
        nominal,
        family_counts,
        pes_nm,
        goals,
    })
}

/// The goals table and the verdicts.
pub fn render(r: &GoalsReport) -> String {
    let mut s = String::from(
        "settling time (±5 %), ms, nominal drive, worst of +L and -L; Δ in samples (25 µs)\n",
    );
    s.push_str("  |L| (µm)  conventional  paper's schedule     tuned  Δ conv  Δ paper\n");
    let d = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => format!("{:+.0}", (a - b) / 0.025),
        _ => "-".to_owned(),
    };
    for row in &r.nominal {
        let _ = writeln!(
            s,
            "{:>10}  {:>12}  {:>16}  {:>8}  {:>6}  {:>7}",
            row.length_um,
            ms(row.conventional_ms),
            ms(row.paper_ms),
            ms(row.tuned_ms),
            d(row.tuned_ms, row.conventional_ms),
            d(row.tuned_ms, row.paper_ms)
        );
    }
    if let Some((n, c, t)) = r.family_counts {
        let _ = writeln!(
            s,
            "\nfamily: {n} cases; conventional settles in {c}, tuned in {t}"
        );
    }
    if let Some((p, q)) = r.pes_nm {
        let _ = writeln!(s, "PES 3σ: paper's proposed {p:.1} nm, tuned {q:.1} nm");
    }
    s.push('\n');
    s.push_str(&render_goals(&r.goals));
    s
}

/// The verdicts, one line per goal and the cases that break it below.
pub fn render_goals(goals: &[Goal]) -> String {
    let mut s = String::new();
    for g in goals {
        let _ = writeln!(
            s,
            "{} {}{}",
            if g.met { "met:   " } else { "FAILED:" },
            g.name,
            if g.detail.is_empty() {
                String::new()
            } else {
                format!("\n         {}", g.detail)
            }
        );
    }
    s
}

/// Arguments of `launch sweep goals`.
#[derive(clap::Args, Debug)]
pub struct GoalsArgs {
    /// The tuned controller file (the tuned schedule's goals, and the reference of the
    /// robust goals at Table I's lengths).
    #[arg(
        long,
        default_value = "crates/servo-node/controllers/tuned.toml",
        value_name = "FILE"
    )]
    controller: String,
    /// The drive family of the tuned schedule's goal 3.
    #[arg(
        long,
        default_value = "crates/plant-node/drives/family-nominal.toml",
        value_name = "FILE"
    )]
    family: String,
    /// The controller held to the robust-and-fast goals.
    #[arg(
        long,
        default_value = "crates/servo-node/controllers/adaptive.toml",
        value_name = "FILE"
    )]
    robust: String,
    /// The family of independent variations of the robust goals.
    #[arg(
        long,
        default_value = "crates/plant-node/drives/family-independent.toml",
        value_name = "FILE"
    )]
    independent: String,
    /// Only the tuned schedule's goals, or only the robust ones.
    #[arg(long, value_enum)]
    only: Option<GoalSet>,
    /// Worker threads (default: every core).
    #[arg(long)]
    jobs: Option<usize>,
}

/// One set of goals of `launch sweep goals`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum GoalSet {
    /// The tuned schedule's (`--controller` over `--family`).
    Tuned,
    /// Robust and fast at once (`--robust` over `--independent`).
    Robust,
}

/// Runs `launch sweep goals`: the tuned schedule's goals at the default sweep's lengths
/// (40 log-spaced 0.05–20 µm plus Table I, both directions) on the nominal drive and
/// over its family, then the robust-and-fast goals ([`robust`]); fails (exit 1) if a goal
/// is not met.
///
/// # Errors
/// A goal not met, a file that cannot be read.
pub fn main(a: &GoalsArgs) -> anyhow::Result<()> {
    let pool = super::run::pool(a.jobs)?;
    let mut failed = 0;
    if a.only != Some(GoalSet::Robust) {
        let setup = GoalsSetup {
            tuned: a.controller.clone(),
            family: Some(a.family.clone()),
            lengths: LengthsFile::default(),
            family_lengths: LengthsFile::default(),
            pes: true,
        };
        let report = pool.install(|| check(&setup))?;
        println!("tuned schedule: {}\n", a.controller);
        print!("{}", render(&report));
        failed += report.goals.iter().filter(|g| !g.met).count();
    }
    if a.only != Some(GoalSet::Tuned) {
        let setup = robust::RobustSetup::new(&a.robust, &a.controller, &a.independent);
        let report = pool.install(|| robust::check(&setup))?;
        println!("\nrobust and fast: {}\n", a.robust);
        print!("{}", robust::render(&report));
        failed += report.goals.iter().filter(|g| !g.met).count();
    }
    anyhow::ensure!(failed == 0, "{failed} goal(s) not met");
    Ok(())
}
