//! `host-doctor`, a tool: what this host can do for a 40 kHz loop, checked and explained
//! (`launch doctor`), in the spirit of LinuxCNC's latency-test and rt-tests' cyclictest.
//! It stands on `node_runtime` (the clock, the pacer, the real-time knobs, the
//! machine and scheduler readers of `node_runtime::host`) and is no part of it: a node
//! links it only for the verdict its summary embeds.
//!
//! - [`checks`]: static checks from `/proc` and `/sys` (cores and SMT, isolated CPUs,
//!   nohz_full, rcu_nocbs, RT throttling, SCHED_FIFO and memlock permission, cpufreq
//!   governor, cpuidle driver, clocksource, VM), each a [`Finding`]; [`sources`] reads
//!   the files and the permissions they judge.
//! - [`probes`]: measurements: a spinning thread on every CPU records its pauses and who
//!   took them (another task, the hypervisor, or time charged to the thread: this kernel's
//!   interrupts or the host's handling of VM exits), the cost of a timer sleep and
//!   of a past-target one, and the floor of the node's own pacer.
//! - [`render`]: the report as text.
//!
//! Every finding has a severity ([`Severity`]: ok, degrades, blocks) and, unless it is
//! ok, the tuning step that would fix it. The verdict is the worst severity
//! ([`decide`]), and its reasons are the findings of that severity. What blocks and what
//! degrades is set by named constants:
//!
//! - **cannot hold 40 kHz** (a finding blocks): fewer than 2 physical cores; the pacer's
//!   floor has [`FLOOR_BLOCKS_PCT`] % of ticks or more late by more than Td; or a pause
//!   of [`GAP_BLOCKS_NS`] (1 ms) or longer was seen.
//! - **marginal** (a finding degrades): the floor's late-by-Td share is at least
//!   [`FLOOR_DEGRADES_PCT`] %, any pause over [`GAP_THRESHOLD_NS`], `/proc/stat` steal,
//!   SMT, no isolated CPUs, no nohz_full or rcu_nocbs, RT throttling on, SCHED_FIFO or
//!   memlock refused, a governor other than performance, haltpoll, a slow clocksource,
//!   a timer sleep that wakes later than the pacer's spin margin at p99.
//! - **can hold 40 kHz** otherwise.
//!
//! Nodes embed the verdict ([`DoctorVerdict`]) in their summaries: the launcher runs a
//! quick doctor ([`DoctorOptions::quick`]) before a real-time run and passes its file
//! (`--doctor`); a node without one runs the static checks itself ([`node_verdict`]).
//! A probe's verdict is a sample: on a noisy host two runs can differ.
//!
//! ```
//! use host_doctor::{decide, Finding, Severity, Verdict};
//!
//! let f = |name: &str, severity| Finding {
//!     name: name.into(),
//!     severity,
//!     observed: "seen".into(),
//!     fix: if severity == Severity::Ok { String::new() } else { "the fix".into() },
//! };
//! let (v, reasons) = decide(&[f("cores", Severity::Ok), f("steal", Severity::Degrades)]);
//! assert_eq!(v, Verdict::Marginal);
//! assert_eq!(reasons, vec!["steal: seen"]);
//! ```

#![deny(missing_docs)]

pub mod checks;
pub mod probes;
pub mod render;
pub mod sources;

use std::path::Path;

use serde::{Deserialize, Serialize};

use node_runtime::ArgError;

pub use checks::static_findings;
pub use probes::Probes;
pub use sources::{HostFiles, Permissions};

/// The loop's period the doctor judges for, ns (40 kHz).
pub const LOOP_TS_NS: u64 = 25_000;
/// The computation delay it judges against, ns (the paper's Td = 10 µs): a tick later
/// than this leaves even an infinitely fast servo no time.
pub const LOOP_TD_NS: u64 = 10_000;
/// A pause between two clock reads of a spinning thread counts when longer than this,
/// ns: two periods. Any pause over Ts + Td (35 µs) covers a deadline and the Td after
/// it, so it costs at least one tick.
pub const GAP_THRESHOLD_NS: u64 = 50_000;
/// A pause this long blocks, ns (1 ms, 40 ticks): ten times the default amplifier
/// watchdog (4 missed commands), so the drive sits in its safe output for most of a
/// millisecond, an outage no track following or write rides out. Shorter pauses trip
/// the watchdog too but recover within a few ticks of it: they degrade.
pub const GAP_BLOCKS_NS: u64 = 1_000_000;
/// The floor blocks at this share of ticks late by more than Td, % (1 %: 400 a second,
/// far beyond the few misses in a row the watchdog tolerates).
pub const FLOOR_BLOCKS_PCT: f64 = 1.0;
/// The floor degrades at this share, % (0.01 %: one tick in 10 000, 4 a second).
pub const FLOOR_DEGRADES_PCT: f64 = 0.01;

/// The full doctor's gap probe, s (both CPUs at once).
pub const FULL_GAP_PROBE_S: f64 = 1.0;
/// The full doctor's floor, s (`launch doctor --seconds`).
pub const FULL_FLOOR_S: f64 = 2.0;
/// The full doctor's timer sleeps (and past-target sleeps).
pub const FULL_SLEEPS: usize = 1000;
/// The quick doctor's gap probe, s (before every real-time run).
pub const QUICK_GAP_PROBE_S: f64 = 0.2;
/// The quick doctor's floor, s.
pub const QUICK_FLOOR_S: f64 = 0.2;
/// The quick doctor's timer sleeps: about 25 ms of them with the past-target ones, so
/// the quick doctor stays under half a second.
pub const QUICK_SLEEPS: usize = 200;
/// Longest floor `--seconds` accepted, s.
pub const FLOOR_MAX_S: f64 = 60.0;

/// The verdict rule in words, for `launch doctor --help` (a test checks that its
/// figures are the constants').
pub const RULE: &str = "Verdict: `cannot hold 40 kHz` when a finding blocks: fewer than 2 \
physical cores, the pacer's floor with 1 % of ticks or more late by more than Td (10 µs), \
or a pause of 1 ms or longer (40 ticks, ten times the default watchdog's 4 missed \
commands). `marginal` when a finding degrades: a floor with 0.01 % or more late by more \
than Td, any pause over 50 µs or /proc/stat steal, SMT, no isolated CPUs, no nohz_full or \
rcu_nocbs, RT throttling, SCHED_FIFO or memlock refused, a governor other than \
performance, haltpoll, a slow clocksource, or a timer sleep later than the pacer's 50 µs \
spin margin at p99. `can hold 40 kHz` otherwise. The probes are samples: on a noisy host \
two runs can differ.";

/// How much a finding matters for a 40 kHz loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Severity {
    /// Nothing to fix.
    Ok,
    /// The loop runs, with misses or outages this would remove.
    Degrades,
    /// The loop cannot hold its period here.
    Blocks,
}

impl Severity {
    /// `ok`, `degrades`, `blocks`.
    pub fn as_str(self) -> &'static str {
        match self {
            Severity::Ok => "ok",
            Severity::Degrades => "degrades",
            Severity::Blocks => "blocks",
        }
    }
}

/// One thing checked or measured.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Finding {
    /// What was checked (`isolcpus`, `steal`, `timer_floor`…).
    pub name: String,
    /// How much it matters.
    pub severity: Severity,
    /// What was seen, with numbers and units.
    pub observed: String,
    /// The tuning step that would fix it (empty when ok).
    pub fix: String,
}

impl Finding {
    /// A finding; `fix` is kept only when the severity is not ok.
    pub fn new(name: &str, severity: Severity, observed: String, fix: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            severity,
            observed,
            fix: if severity == Severity::Ok {
                String::new()
            } else {
                fix.into()
            },
        }
    }
}

/// What this host can do for a 40 kHz loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// No finding degrades or blocks.
    CanHold,
    /// A finding degrades: the loop runs, with misses or outages.
    Marginal,
    /// A finding blocks.
    CannotHold,
}

impl Verdict {
    /// `can hold 40 kHz`, `marginal`, `cannot hold 40 kHz`.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::CanHold => "can hold 40 kHz",
            Verdict::Marginal => "marginal",
            Verdict::CannotHold => "cannot hold 40 kHz",
        }
    }
}

/// How much of the doctor ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scope {
    /// The static checks only: no probe ran (a node without `--doctor`).
    StaticOnly,
    /// Static checks and short probes (the launcher, before a real-time run).
    Quick,
    /// Static checks and the full probes (`launch doctor`).
    Full,
}

impl Scope {
    /// `static checks only`, `quick probes`, `full probes`.
    pub fn as_str(self) -> &'static str {
        match self {
            Scope::StaticOnly => "static checks only",
            Scope::Quick => "quick probes",
            Scope::Full => "full probes",
        }
    }
}

/// The verdict of `findings`: the worst severity, and the findings of that severity as
/// `name: observed` (none when it can hold).
pub fn decide(findings: &[Finding]) -> (Verdict, Vec<String>) {
    let worst = findings
        .iter()
        .map(|f| f.severity)
        .max()
        .unwrap_or(Severity::Ok);
    let verdict = match worst {
        Severity::Ok => Verdict::CanHold,
        Severity::Degrades => Verdict::Marginal,
        Severity::Blocks => Verdict::CannotHold,
    };
    let reasons = findings
        .iter()
        .filter(|f| worst != Severity::Ok && f.severity == worst)
        .map(|f| format!("{}: {}", f.name, f.observed))
        .collect();
    (verdict, reasons)
}

/// A doctor run: the machine, the verdict and why, every finding, the figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoctorReport {
    /// CPU model, cores, kernel.
    pub machine: String,
    /// How much ran.
    pub scope: Scope,
    /// The verdict ([`decide`] of the findings).
    pub verdict: Verdict,
    /// The findings that decided it, `name: observed`.
    pub reasons: Vec<String>,
    /// Every finding, static checks first.
    pub findings: Vec<Finding>,
    /// The measurements (`None`: static checks only).
    pub probes: Option<Probes>,
}

/// The verdict in a node's summary or a run's report.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoctorVerdict {
    /// The verdict.
    pub verdict: Verdict,
    /// How much ran (`static_only`: no probe ran).
    pub scope: Scope,
    /// The findings that decided it, `name: observed`.
    pub reasons: Vec<String>,
}

impl DoctorVerdict {
    /// Whether the probes ran (not the static checks only).
    pub fn probes_ran(&self) -> bool {
        self.scope != Scope::StaticOnly
    }

    /// Says on stderr, in one loud line, that this host cannot hold 40 kHz (nothing when
    /// it can or is marginal); returns whether it said so.
    pub fn warn(&self, who: &str) -> bool {
        let cannot = self.verdict == Verdict::CannotHold;
        if cannot {
            eprintln!(
                "{who}: !!! THIS HOST CANNOT HOLD 40 kHz ({}): {} (`launch doctor` explains)",
                self.scope.as_str(),
                self.reasons.join("; ")
            );
        }
        cannot
    }

    /// One line: `marginal (quick probes): steal: …; isolcpus: …`.
    /// The verdict and its scope alone, as a node's summary line ends: `host cannot
    /// hold 40 kHz (quick probes)`.
    pub fn short(&self) -> String {
        format!("host {} ({})", self.verdict.as_str(), self.scope.as_str())
    }

    /// The verdict, its scope and the findings that decided it, on one line.
    pub fn line(&self) -> String {
        let mut s = format!("{} ({})", self.verdict.as_str(), self.scope.as_str());
        if !self.reasons.is_empty() {
            s.push_str(": ");
            s.push_str(&self.reasons.join("; "));
        }
        s
    }
}

/// What a doctor run measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DoctorOptions {
    /// How much to run ([`Scope::StaticOnly`]: no probe).
    pub scope: Scope,
    /// The gap probe's length, s.
    pub gap_seconds: f64,
    /// The floor's length, s, in (0, [`FLOOR_MAX_S`]].
    pub floor_seconds: f64,
    /// Timer sleeps, and past-target sleeps.
    pub sleeps: usize,
    /// The CPU of the floor and the sleeps, below the online CPUs.
    pub cpu: usize,
}

impl DoctorOptions {
    /// `launch doctor`: a [`FULL_GAP_PROBE_S`] gap probe, [`FULL_SLEEPS`] sleeps, a floor
    /// of `floor_seconds` on `cpu`.
    pub fn full(floor_seconds: f64, cpu: usize) -> Self {
        Self {
            scope: Scope::Full,
            gap_seconds: FULL_GAP_PROBE_S,
            floor_seconds,
            sleeps: FULL_SLEEPS,
            cpu,
        }
    }

    /// Before a real-time run: [`QUICK_GAP_PROBE_S`], [`QUICK_SLEEPS`], [`QUICK_FLOOR_S`]
    /// on `cpu` (under half a second in all).
    pub fn quick(cpu: usize) -> Self {
        Self {
            scope: Scope::Quick,
            gap_seconds: QUICK_GAP_PROBE_S,
            floor_seconds: QUICK_FLOOR_S,
            sleeps: QUICK_SLEEPS,
            cpu,
        }
    }

    /// The static checks only.
    pub fn static_only() -> Self {
        Self {
            scope: Scope::StaticOnly,
            ..Self::quick(0)
        }
    }

    /// Checks the floor's length (`--seconds`) and the CPU (`--cpu`).
    pub fn validate(&self) -> Result<(), ArgError> {
        let s = self.floor_seconds;
        if !(s.is_finite() && s > 0.0 && s <= FLOOR_MAX_S) {
            return Err(ArgError::range(
                "--seconds",
                s,
                format!("(0, {FLOOR_MAX_S}]"),
            ));
        }
        let n = node_runtime::host::cpus_online();
        if self.cpu >= n {
            return Err(ArgError::range(
                "--cpu",
                self.cpu,
                format!("0..={} (this machine's CPUs)", n - 1),
            ));
        }
        Ok(())
    }
}

/// The CPU the doctor's floor runs on by default: 1, the plant's in the default
/// scenario (0 on a one-CPU machine).
pub fn default_cpu() -> usize {
    usize::from(node_runtime::host::cpus_online() > 1)
}

impl DoctorReport {
    /// Builds the report of `findings` and `probes`, deciding the verdict.
    pub fn of(scope: Scope, findings: Vec<Finding>, probes: Option<Probes>) -> Self {
        let (verdict, reasons) = decide(&findings);
        Self {
            machine: node_runtime::host::machine_line(),
            scope,
            verdict,
            reasons,
            findings,
            probes,
        }
    }

    /// The compact verdict for a summary.
    pub fn verdict(&self) -> DoctorVerdict {
        DoctorVerdict {
            verdict: self.verdict,
            scope: self.scope,
            reasons: self.reasons.clone(),
        }
    }

    /// Reads a report written by the doctor (`doctor.json`) and checks it: it parses,
    /// its verdict and reasons are those of its findings, its probes are there unless it
    /// is static only. The error says what is wrong.
    pub fn read(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read it: {e}"))?;
        let r: Self =
            serde_json::from_str(&text).map_err(|e| format!("not a doctor report: {e}"))?;
        let (verdict, reasons) = decide(&r.findings);
        if (verdict, &reasons) != (r.verdict, &r.reasons) {
            return Err(format!(
                "its verdict `{}` is not that of its findings (`{}`)",
                r.verdict.as_str(),
                verdict.as_str()
            ));
        }
        if r.probes.is_some() != (r.scope != Scope::StaticOnly) {
            return Err(format!(
                "scope `{}` but probes {}",
                r.scope.as_str(),
                if r.probes.is_some() {
                    "present"
                } else {
                    "absent"
                }
            ));
        }
        Ok(r)
    }
}

/// Runs the doctor: the static checks, then (unless static only) the gap probe on every
/// CPU, the sleeps and the floor on `opts.cpu`. I/O errors are a probe thread that could
/// not start; an unreadable `/proc` or `/sys` file is a finding, not an error.
pub fn run(opts: &DoctorOptions) -> std::io::Result<DoctorReport> {
    let mut findings = static_findings(&HostFiles::read(), &Permissions::probe());
    if opts.scope == Scope::StaticOnly {
        return Ok(DoctorReport::of(opts.scope, findings, None));
    }
    let gaps = probes::gap_probe(opts.gap_seconds)?;
    let (timer_sleep, past_target_sleep) = probes::sleep_probes(opts.cpu, opts.sleeps)?;
    let floor = probes::floor_probe(opts.cpu, opts.floor_seconds)?;
    let p = Probes {
        gaps,
        timer_sleep,
        past_target_sleep,
        floor,
    };
    findings.extend(probes::probe_findings(&p));
    Ok(DoctorReport::of(opts.scope, findings, Some(p)))
}

/// The verdict a node embeds in its summary: that of the doctor report at `path` (the
/// launcher's quick doctor; a file that does not read or check is an error naming
/// `flag`), or, without one, of the static checks run now (milliseconds).
pub fn node_verdict(flag: &str, path: Option<&Path>) -> Result<DoctorVerdict, ArgError> {
    match path {
        Some(p) => DoctorReport::read(p)
            .map(|r| r.verdict())
            .map_err(|e| ArgError::invalid(format!("{flag} {}", p.display()), e)),
        None => run(&DoctorOptions::static_only())
            .map(|r| r.verdict())
            .map_err(|e| ArgError::invalid(flag, format!("the static checks failed: {e}"))),
    }
}

#[cfg(test)]
mod tests;
