//! `launch faults`: the fault-injection suite. Each case starts the real processes on an
//! instance of its own, injects its fault at a seeded random moment, and checks what the
//! survivors wrote and what is left on the machine ([`checks`]):
//!
//! - no process and no shared memory of the instance is left;
//! - ticks = answered + missed, in the plant's summary and its trace;
//! - the survivors' records (summaries, traces, the monitor's summary) are complete;
//! - the arm never passes the crash stops;
//! - the safe state is entered at the M-th missed command after the last one
//!   (`plant_node::protection::verify_trace`).
//!
//! The test suite (`tests/tests/it/faults.rs`) runs every case 20 times; `launch faults
//! --trials N` runs them longer.

pub mod cases;
pub mod checks;
pub mod ticks;

use std::path::PathBuf;

use rand::SeedableRng;
use serde::Serialize;

/// A fault the suite injects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum FaultCase {
    /// SIGKILL of the servo at a random moment of a real-time run.
    KillServo,
    /// SIGKILL of the plant at a random moment.
    KillPlant,
    /// SIGKILL of the monitor at a random moment.
    KillMonitor,
    /// SIGKILL of the launcher at a random moment.
    KillLauncher,
    /// SIGSTOP of the servo for 50 ms, then SIGCONT (`coast`).
    StopServo,
    /// The same with `safe_output = "hold"`, for comparison (no drift bound).
    StopServoHold,
    /// A lockstep plant killed under a running servo, and a new one started.
    RestartPlant,
    /// The servo killed under a plant that keeps running, and a new one started by hand
    /// (a hot restart).
    RestartServo,
    /// One non-finite measured position at a random tick.
    NonfiniteSample,
    /// A second `launch run` on a running instance.
    BusyInstance,
}

/// What a trial fails on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum FaultChecks {
    /// Every check (`launch faults`): also those whose verdict depends on how the host
    /// schedules the processes in wall-clock time: a 50 ms stop seen as one outage of
    /// about 2000 ticks and explained as the servo's, a coasting arm in free flight over
    /// it, a hot restart's take-over within two reconnect periods.
    #[default]
    Full,
    /// Only what any host gives, however busy (the gating test suite): the exit codes,
    /// nothing left behind, ticks = answered + missed, the records complete, the arm
    /// inside its stroke, the safe state at the M-th missed command. The other checks
    /// still run; what they found is kept in [`Facts::host_dependent`], not failed on.
    /// Their physics is asserted exactly in simulated time (`crates/lab/tests/it/faults_sim.rs`).
    AnyHost,
}

/// Every case, in the order the suite runs them.
pub const ALL_CASES: [FaultCase; 10] = [
    FaultCase::KillServo,
    FaultCase::KillPlant,
    FaultCase::KillMonitor,
    FaultCase::KillLauncher,
    FaultCase::StopServo,
    FaultCase::StopServoHold,
    FaultCase::RestartPlant,
    FaultCase::RestartServo,
    FaultCase::NonfiniteSample,
    FaultCase::BusyInstance,
];

impl FaultCase {
    /// The name, as the command line spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            FaultCase::KillServo => "kill-servo",
            FaultCase::KillPlant => "kill-plant",
            FaultCase::KillMonitor => "kill-monitor",
            FaultCase::KillLauncher => "kill-launcher",
            FaultCase::StopServo => "stop-servo",
            FaultCase::StopServoHold => "stop-servo-hold",
            FaultCase::RestartPlant => "restart-plant",
            FaultCase::RestartServo => "restart-servo",
            FaultCase::NonfiniteSample => "nonfinite-sample",
            FaultCase::BusyInstance => "busy-instance",
        }
    }
}

/// What one trial saw (the figures that apply to its case).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Facts {
    /// How the process that reports the run ended (`exit 12`, `signal 9`).
    pub exit: String,
    /// When the fault came, ms after the plant started (0: at a tick instead).
    pub injected_at_ms: u64,
    /// The tick of the fault, when it is one.
    pub injected_at_tick: Option<u64>,
    /// Ticks the plant ran.
    pub ticks: Option<u64>,
    /// Watchdog trips in the plant's trace.
    pub trips: Option<u64>,
    /// Ticks from the last answered tick to the safe state.
    pub detect_ticks: Option<u64>,
    /// The safe state the drive took (or ended in).
    pub safe_state: Option<String>,
    /// The longest outage, ticks.
    pub outage_ticks: Option<u64>,
    /// Its peak |PES|, µm.
    pub peak_pes_um: Option<f64>,
    /// The head's drift over it, µm.
    pub drift_um: Option<f64>,
    /// The free-flight bound of a coasting arm over it, µm.
    pub bound_um: Option<f64>,
    /// The coasting arm's velocity, µm/s (fitted over the outage).
    pub velocity_um_s: Option<f64>,
    /// Ticks from the new servo's first answer to the first command the drive applied.
    pub takeover_ticks: Option<u64>,
    /// Plant restarts the servo counted.
    pub restarts: Option<u64>,
    /// Samples the servo refused.
    pub refused: Option<u64>,
    /// Crash-stop impacts in the plant's trace.
    pub crash_stops: Option<u64>,
    /// busy-instance: what the running loop's monitor lost (CPU time taken by the refused
    /// process's start-up on a small machine; never a second run's records).
    pub monitor_lost: Option<u64>,
    /// kill-launcher: whether the dead launcher's resources were still there for the
    /// next start to remove (it must then say so).
    pub stale_cleaned: Option<bool>,
    /// [`FaultChecks::AnyHost`]: the host-dependent checks that did not hold (what a
    /// [`FaultChecks::Full`] run would have failed on), each saying why.
    pub host_dependent: Vec<String>,
}

/// One trial's result.
#[derive(Debug, Clone, Serialize)]
pub struct TrialResult {
    /// The case.
    pub case: FaultCase,
    /// The trial's number, from 0.
    pub trial: u32,
    /// What it saw, when every check passed.
    pub facts: Option<Facts>,
    /// The check that failed.
    pub failure: Option<String>,
}

/// What to run.
#[derive(Debug, Clone)]
pub struct FaultsOptions {
    /// The cases.
    pub cases: Vec<FaultCase>,
    /// Trials of each.
    pub trials: u32,
    /// Seed of every random moment and tick.
    pub seed: u64,
    /// The launcher's executable (every node too).
    pub exe: PathBuf,
    /// Where each trial's folder goes (`{out}/{case}/{trial}`).
    pub out: PathBuf,
    /// What a trial fails on.
    pub checks: FaultChecks,
}

/// Runs every trial of every case, calling `each` after each trial.
pub fn run_faults(opts: &FaultsOptions, mut each: impl FnMut(&TrialResult)) -> Vec<TrialResult> {
    let mut results = Vec::new();
    for (ci, &case) in opts.cases.iter().enumerate() {
        for trial in 0..opts.trials {
            let mut t = cases::Trial {
                case,
                exe: opts.exe.clone(),
                dir: opts.out.join(case.as_str()).join(trial.to_string()),
                instance: trial_instance(case, trial),
                checks: opts.checks,
                rng: rand_chacha::ChaCha8Rng::seed_from_u64(
                    opts.seed ^ ((ci as u64) << 40) ^ u64::from(trial),
                ),
            };
            let r = match cases::run(&mut t) {
                Ok(f) => TrialResult {
                    case,
                    trial,
                    facts: Some(f),
                    failure: None,
                },
                Err(e) => TrialResult {
                    case,
                    trial,
                    facts: None,
                    failure: Some(e),
                },
            };
            each(&r);
            results.push(r);
        }
    }
    results
}

/// An instance name of its own for a trial (this process's pid in it: two suites at
/// once never share one).
fn trial_instance(case: FaultCase, trial: u32) -> wire::Instance {
    let name = format!("faults-{}-{trial}-{}", case.as_str(), std::process::id());
    wire::Instance::new(&name).expect("a valid instance name")
}

/// What the loop does in each case, as the faults table of `docs/reference.md` says it.
pub fn what_happens(case: FaultCase) -> &'static str {
    match case {
        FaultCase::KillServo => "drive coasts at the 4th missed command; launcher stops the run, exit 12",
        FaultCase::KillPlant => "servo and monitor stopped with their records; launcher cleans the plant's resources, exit 11",
        FaultCase::KillMonitor => "loop runs to its end, report complete, exit 13",
        FaultCase::KillLauncher => "children get SIGTERM and end with their records; the next start cleans the launcher's resources",
        FaultCase::StopServo => "drive coasts (free flight) until the servo answers again; run ends normally",
        FaultCase::StopServoHold => "drive holds the last command for the whole stop (no protection)",
        FaultCase::RestartPlant => "servo sees the new run id, resynchronises, answers the new plant",
        FaultCase::RestartServo => "drive coasts; a servo started by hand takes the running loop over; exit 12",
        FaultCase::NonfiniteSample => "servo refuses it at its edge; every command stays finite",
        FaultCase::BusyInstance => "second launch refused before it starts anything; first run untouched",
    }
}

fn range<T: PartialOrd + Copy>(v: impl Iterator<Item = T>) -> Option<(T, T)> {
    v.fold(None, |acc, x| match acc {
        None => Some((x, x)),
        Some((lo, hi)) => Some((if x < lo { x } else { lo }, if x > hi { x } else { hi })),
    })
}

/// The results as a table: per case, trials passed, the detection time, the outage and
/// the drift seen, then every failure.
pub fn render_text(results: &[TrialResult]) -> String {
    let mut s = String::from(
        "case              passed  detect (ticks)  take-over (ticks)  outage (ticks)  peak |PES| (µm)       drift (µm)  crash stops  what the loop did\n",
    );
    let mut cases: Vec<FaultCase> = results.iter().map(|r| r.case).collect();
    cases.dedup();
    for case in cases {
        let rs: Vec<&TrialResult> = results.iter().filter(|r| r.case == case).collect();
        let ok: Vec<&Facts> = rs.iter().filter_map(|r| r.facts.as_ref()).collect();
        let span_u = |f: &dyn Fn(&Facts) -> Option<u64>| {
            range(ok.iter().filter_map(|x| f(x))).map_or("-".into(), |(a, b)| {
                if a == b {
                    a.to_string()
                } else {
                    format!("{a}–{b}")
                }
            })
        };
        let span_f = |f: &dyn Fn(&Facts) -> Option<f64>| {
            range(ok.iter().filter_map(|x| f(x)))
                .map_or("-".into(), |(a, b)| format!("{a:.3}–{b:.3}"))
        };
        s.push_str(&format!(
            "{:<17} {:>3}/{:<3} {:>14}  {:>17}  {:>14}  {:>15}  {:>15}  {:>11}  {}\n",
            case.as_str(),
            ok.len(),
            rs.len(),
            span_u(&|f| f.detect_ticks),
            span_u(&|f| f.takeover_ticks),
            span_u(&|f| f.outage_ticks),
            span_f(&|f| f.peak_pes_um),
            span_f(&|f| f.drift_um),
            span_u(&|f| f.crash_stops),
            what_happens(case),
        ));
    }
    for r in results {
        if let Some(e) = &r.failure {
            s.push_str(&format!("FAILED {} #{}: {e}\n", r.case.as_str(), r.trial));
        }
        for e in r.facts.iter().flat_map(|f| &f.host_dependent) {
            s.push_str(&format!(
                "host-dependent, not failed on {} #{}: {e}\n",
                r.case.as_str(),
                r.trial
            ));
        }
    }
    s
}

/// `launch faults`: the fault-injection suite.
#[derive(clap::Args, Debug, Clone)]
pub struct FaultsArgs {
    /// A case to run (repeat for several; default: every case).
    #[arg(long = "case", value_enum)]
    pub cases: Vec<FaultCase>,
    /// Trials of each case (1..=10000).
    #[arg(long, default_value_t = 20)]
    pub trials: u32,
    /// Seed of the random moments and ticks.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Where the trials' folders go (default: runs/faults-<UTC time>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print every trial as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// What a trial fails on: `full` (every check), or `any-host` (only what any host
    /// gives, however busy; the others are reported).
    #[arg(long, value_enum, default_value_t = FaultChecks::Full)]
    pub checks: FaultChecks,
}

/// Runs `launch faults`; an error when a trial failed (the table says which, and why).
pub fn main(a: &FaultsArgs) -> anyhow::Result<()> {
    if !(1..=10_000).contains(&a.trials) {
        anyhow::bail!("--trials {} is outside 1..=10000", a.trials);
    }
    let out = match &a.out {
        Some(d) => d.clone(),
        None => PathBuf::from("runs").join(format!("faults-{}", crate::run::utc_stamp())),
    };
    let opts = FaultsOptions {
        cases: if a.cases.is_empty() {
            ALL_CASES.to_vec()
        } else {
            a.cases.clone()
        },
        trials: a.trials,
        seed: a.seed,
        exe: std::env::current_exe()?,
        out: out.clone(),
        checks: a.checks,
    };
    let results = run_faults(&opts, |r| {
        eprintln!(
            "launch faults: {} #{}: {}",
            r.case.as_str(),
            r.trial,
            r.failure.as_deref().unwrap_or("ok")
        );
    });
    if a.json {
        println!("{}", serde_json::to_string_pretty(&results)?);
    } else {
        print!("{}", render_text(&results));
        println!("trials' folders: {}", out.display());
    }
    let failed = results.iter().filter(|r| r.failure.is_some()).count();
    if failed > 0 {
        anyhow::bail!("{failed} of {} trials failed", results.len());
    }
    Ok(())
}
