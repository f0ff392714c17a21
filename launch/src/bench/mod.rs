//! `launch bench`: the loop's cost beside what the machine and the transport give for
//! free, measured in one run on the same cores.
//!
//! Three measurements, in this order, each pinned like a run (`--cpu-plant`,
//! `--cpu-servo`):
//! 1. **Timer floor** (what cyclictest would see): the plant's own pacer
//!    (`node_runtime::TickPacer`, the plant's spin margin) on the plant's CPU, with no
//!    IPC, so the floor measures exactly the loop's own waiting. A tick is *late* when it
//!    wakes more than Td after its deadline: even an infinitely fast servo could not have
//!    its command applied in time.
//! 2. **Raw iceoryx2 ping-pong** between two processes: the same messages as the loop
//!    (`PositionSample` out, `Command` back), paced by the same pacer, answered by
//!    a process that busy-polls and does nothing else. Round trip = pong seen − ping
//!    published; a pong is late when it comes more than Td after the ping was sent (the
//!    plant's miss rule).
//! 3. **Our loop**: a real-time run of the default scenario (plant-node, servo-node over
//!    iceoryx2; the paper's Td = 10 µs), its round trip (sample published → command at
//!    the plant) and its deadline-miss rate.
//!
//! 4. **The monitor's cost**: `--monitor-pairs` pairs of real-time runs of the default
//!    scenario, each pair one run without the monitor and one with it (as the default
//!    scenario places it), interleaved so that a slow spell of the machine hits both
//!    sides alike. Per side: the pooled miss rate (all misses over all ticks), the
//!    median of the runs' round-trip p99 and of their tick-lateness p99; for the
//!    monitor, its CPU use and its own loss. The goal is ≤ 1.2× on round-trip p99 and on
//!    misses, and no loss.
//!
//! It prints p50, p99, p99.9, max and the ratios ours/raw, ours/floor and with/without
//! the monitor, but only ratios it can trust: a baseline under which the machine stalled
//! (a tick more than [`STALL_NS`] late) or a ping-pong that answered fewer than
//! [`MIN_ANSWERED_FRACTION`] of its pings is reported as invalid, with the reason, and
//! no ratio is printed from it. So is a real-time run that a starved host let coast
//! into a crash stop (the launcher's "the loop lost the head", exit 16 of a plain run,
//! `judge_run`): the bench still ends with its table and exit 0, as it worked.
//!
//! A little over 600 lines: about 500 that run the three measurements in order and judge
//! each baseline, and 100 of unit tests of that judgement; the measurements' own code
//! is in the submodules.

mod baselines;
mod cost;
mod render;

use std::path::Path;
use std::sync::atomic::AtomicBool;

use monitor::report::{MonitorCost, Summary};
use node_runtime::rt::{apply, RtArgs};
use node_runtime::stats::{latency_histogram, LatencyStats};
use serde::Serialize;

use crate::report::{read_monitor_summary, RunReport};
use crate::run::{LaunchOptions, RunError};
use crate::scenario::Scenario;

use baselines::{pingpong, validity};
use cost::monitor_cost;

pub use baselines::{echo_main, Validity, MIN_ANSWERED_FRACTION, STALL_NS};
pub use cost::{CostRun, MonitorCostReport, GOAL_LATENESS_RATIO, GOAL_RATIO};
pub use render::render;

/// `launch bench` options.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Length of the timer-floor measurement and of our real-time run, s.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Length of the raw ping-pong measurement, s.
    #[arg(long, default_value_t = 5.0)]
    pub pingpong_seconds: f64,
    /// CPU of the plant side (the floor loop and the ping side too).
    #[arg(long, default_value_t = 1)]
    pub cpu_plant: usize,
    /// CPU of the servo side (the pong side too).
    #[arg(long, default_value_t = 0)]
    pub cpu_servo: usize,
    /// Pairs of runs (without, with the monitor) for the monitor's cost; 0 skips it.
    #[arg(long, default_value_t = 4)]
    pub monitor_pairs: u32,
    /// Length of each run of the monitor's cost, s.
    #[arg(long, default_value_t = 4.0)]
    pub monitor_seconds: f64,
    /// The monitor's drain interval in the cost runs, ms (default: the default
    /// scenario's); checked as a scenario's `monitor.drain_interval_ms` is.
    #[arg(long, value_name = "MS")]
    pub monitor_drain_ms: Option<u32>,
    /// The servo's controller: a built-in name (paper, tuned, adaptive, ...) or a file;
    /// default: the default scenario's (adaptive). `--controller paper` measures the loop
    /// around the paper's law, 0.06 µs a step, against the adaptive one's 0.17–0.49 µs.
    #[arg(long, value_name = "NAME|FILE")]
    pub controller: Option<node_runtime::config_file::Source>,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// What `launch bench` measured. Its JSON (`--json`) is the interface scripts rely on:
/// `floor.late_pct`, `pingpong.round_trip_ns.p99`, `loop.miss_pct`, `ratios.p50`,
/// `valid`… (a key is never renamed without a note in `CHANGELOG.md`).
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// CPU model, cores, kernel.
    pub machine: String,
    /// Td of the runs, µs.
    pub td_us: f64,
    /// The servo's controller (its built-in name or its file).
    pub controller: String,
    /// Whether the baselines and our run can be trusted; the ratios are given only then.
    pub valid: bool,
    /// Why not, one line each (empty when valid).
    pub invalid_reasons: Vec<String>,
    /// The timer floor: the plant's own pacer with no IPC.
    pub floor: FloorFigures,
    /// The raw iceoryx2 ping-pong.
    pub pingpong: PingPongFigures,
    /// Our loop: a real-time run of the default scenario (`None` when the run cannot be
    /// trusted: `invalid_reasons` says why).
    #[serde(rename = "loop")]
    pub ours: Option<LoopFigures>,
    /// Ours over the baselines (`None` when a baseline is invalid).
    pub ratios: Option<Ratios>,
    /// The monitor's cost (`None` with `--monitor-pairs 0`).
    pub monitor_cost: Option<MonitorCostReport>,
}

/// Percentiles of a latency, ns, under short keys (`round_trip_ns.p50`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tails {
    /// Values recorded.
    pub count: u64,
    /// Median.
    pub p50: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// Largest.
    pub max: u64,
    /// Mean.
    pub mean: f64,
}

impl From<LatencyStats> for Tails {
    fn from(s: LatencyStats) -> Self {
        Self {
            count: s.count,
            p50: s.p50_ns,
            p99: s.p99_ns,
            p999: s.p999_ns,
            max: s.max_ns,
            mean: s.mean_ns,
        }
    }
}

/// The timer floor's figures.
#[derive(Debug, Clone, Serialize)]
pub struct FloorFigures {
    /// Ticks of the bare loop.
    pub ticks: u64,
    /// Ticks later than Td, % (the floor of the miss rate).
    pub late_pct: f64,
    /// Ticks later than a whole period, %.
    pub late_period_pct: f64,
    /// Wake-up minus deadline, ns.
    pub lateness_ns: Option<Tails>,
}

/// The raw ping-pong's figures.
#[derive(Debug, Clone, Serialize)]
pub struct PingPongFigures {
    /// Pings sent.
    pub sent: u64,
    /// Pings whose pong came back within 10 periods.
    pub answered: u64,
    /// Pongs later than Td after the ping, % of those sent (what a do-nothing servo
    /// misses).
    pub late_pct: f64,
    /// Ping published → pong seen, ns.
    pub round_trip_ns: Option<Tails>,
    /// The round trip's legs, ns.
    pub legs: RoundTripLegs,
}

/// A round trip split into its three legs, ns: sample published → the answering side
/// has it (`out`: the plant's send, the crossing, the servo's poll), → its stamp before
/// it sends the answer (`turn`: the servo's work; the echo's nothing), → the plant has
/// the answer (`back`: the answer's loan and send, the crossing, the plant's poll).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RoundTripLegs {
    /// Published → the other side has it.
    pub out: Option<Tails>,
    /// Has it → its stamp before the answer's send.
    pub turn: Option<Tails>,
    /// That stamp → the answer seen.
    pub back: Option<Tails>,
}

/// Our loop's figures.
#[derive(Debug, Clone, Serialize)]
pub struct LoopFigures {
    /// Ticks.
    pub ticks: u64,
    /// Deadline misses, %.
    pub miss_pct: f64,
    /// Sample published → command at the plant, ns.
    pub round_trip_ns: Option<Tails>,
    /// The round trip's legs, ns.
    pub legs: RoundTripLegs,
}

impl LoopFigures {
    /// The figures of a real-time run's report.
    fn of(rep: &RunReport) -> Self {
        let t = rep.timing.as_ref().expect("an ipc run has timing");
        Self {
            ticks: t.ticks,
            miss_pct: t.miss_pct,
            round_trip_ns: t.round_trip.map(Tails::from),
            legs: RoundTripLegs {
                out: t.servo_wake.map(Tails::from),
                turn: t.servo_compute.map(Tails::from),
                back: t.command_return.map(Tails::from),
            },
        }
    }
}

/// Ours over the baselines.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Ratios {
    /// Round trip p50, ours / raw ping-pong (goal ≤ 1.3).
    pub p50: Option<f64>,
    /// Round trip p99, ours / raw ping-pong (goal ≤ 1.3).
    pub p99: Option<f64>,
    /// Misses, ours / the floor's late ticks (goal ≤ 1.5; `None` when the floor had
    /// none).
    pub misses: Option<f64>,
}

impl Ratios {
    fn of(ours: &LoopFigures, raw: &PingPongFigures, floor: &FloorFigures) -> Self {
        let (o, w) = (ours.round_trip_ns, raw.round_trip_ns);
        let r = |f: fn(&Tails) -> u64| match (o, w) {
            (Some(o), Some(w)) => cost::cost_ratio(f(&o) as f64, f(&w) as f64),
            _ => None,
        };
        Self {
            p50: r(|t| t.p50),
            p99: r(|t| t.p99),
            misses: (floor.late_pct > 0.0).then(|| ours.miss_pct / floor.late_pct),
        }
    }
}

fn histogram() -> hdrhistogram::Histogram<u64> {
    latency_histogram()
}

fn percentiles(h: &hdrhistogram::Histogram<u64>) -> Option<LatencyStats> {
    (!h.is_empty()).then(|| LatencyStats::of(h))
}

const TS_NS: u64 = 25_000;

/// How the plant of the default scenario waits between ticks (`[realtime]
/// spin_margin_us`, `yield_margin_us`): the floor and the ping side pace as it does.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pacing {
    pub(super) spin_margin_ns: u64,
    pub(super) yield_margin_ns: Option<u64>,
}

impl Pacing {
    fn of(s: &Scenario) -> Self {
        Self {
            spin_margin_ns: u64::from(s.file.realtime.spin_margin_us) * 1_000,
            yield_margin_ns: s
                .file
                .realtime
                .yield_margin_us
                .map(|u| u64::from(u) * 1_000),
        }
    }

    /// A pacer of tick 0 at [`START_DELAY_NS`] from now.
    pub(super) fn pacer(&self) -> node_runtime::pacer::TickPacer {
        node_runtime::pacer::TickPacer::starting_in(TS_NS, self.spin_margin_ns, START_DELAY_NS)
            .yielding(self.yield_margin_ns)
    }
}
/// The plant's delay before its first tick, ns.
const START_DELAY_NS: u64 = plant_node::node::START_DELAY_NS;

/// The machine, in one line.
pub fn machine() -> String {
    node_runtime::host::machine_line()
}

/// Runs the three measurements and prints the table.
pub fn run_bench(a: &BenchArgs) -> anyhow::Result<BenchReport> {
    anyhow::ensure!(
        a.seconds > 0.0 && a.seconds <= 600.0,
        "--seconds {} is outside (0, 600]",
        a.seconds
    );
    anyhow::ensure!(
        a.pingpong_seconds > 0.0 && a.pingpong_seconds <= 600.0,
        "--pingpong-seconds {} is outside (0, 600]",
        a.pingpong_seconds
    );
    let exe = std::env::current_exe()?;
    let mut scenario = Scenario::default_scenario()?;
    if let Some(c) = &a.controller {
        // A file named on the command line is relative to the working directory.
        let mut file = scenario.file.clone();
        file.controller = c.to_string();
        scenario = Scenario::from_file(file, Path::new("--controller"), Path::new(""))?;
    }
    // Every run's scenario is checked before the first measurement.
    bench_scenario(&scenario, a, a.monitor_seconds, true, "check")?;
    let td_ns = (scenario.drive.timing.td_s * 1e9).round() as u64;

    eprintln!(
        "bench: timer floor, {} s on cpu {} ...",
        a.seconds, a.cpu_plant
    );
    let me = apply(&RtArgs {
        cpu: Some(a.cpu_plant),
        ..Default::default()
    });
    me.warn("bench");
    let pacing = Pacing::of(&scenario);
    let f = node_runtime::pacer::floor(
        a.seconds,
        TS_NS,
        pacing.spin_margin_ns,
        pacing.yield_margin_ns,
        td_ns,
    );

    eprintln!(
        "bench: raw iceoryx2 ping-pong, {} s, cpu {} ↔ cpu {} ...",
        a.pingpong_seconds, a.cpu_plant, a.cpu_servo
    );
    let pp = pingpong(a, td_ns, pacing, &exe)?;

    eprintln!(
        "bench: our loop (default scenario, real time), {} s ...",
        a.seconds
    );
    let ours = realtime_run(&scenario, a, a.seconds, false, "ours", &exe)?
        .map(|(rep, _)| LoopFigures::of(&rep));

    let monitor_cost = if a.monitor_pairs > 0 {
        Some(monitor_cost(&scenario, a, &exe)?)
    } else {
        None
    };
    let mut report = assemble(machine(), td_ns, &f, &pp, ours, monitor_cost);
    report.controller = scenario.controller_source.to_string();
    Ok(report)
}

/// The report of what was measured, with ratios only where every baseline and our run
/// can be trusted: a baseline that cannot ([`validity`]) or a run of ours that cannot
/// (`Err`, its reason from [`judge_run`]) makes the report invalid, with each reason.
fn assemble(
    machine: String,
    td_ns: u64,
    f: &node_runtime::pacer::Floor,
    pp: &baselines::PingPong,
    ours: Result<LoopFigures, String>,
    monitor_cost: Option<MonitorCostReport>,
) -> BenchReport {
    let mut v = validity(&f.lateness, f.ticks, pp);
    let ours = match ours {
        Ok(o) => Some(o),
        Err(why) => {
            v.reasons.push(format!("our loop's run {why}"));
            v.valid = false;
            None
        }
    };
    let floor = FloorFigures {
        ticks: f.ticks,
        late_pct: f.late_td_pct(),
        late_period_pct: f.late_period_pct(),
        lateness_ns: percentiles(&f.lateness).map(Tails::from),
    };
    let pingpong = PingPongFigures {
        sent: pp.sent,
        answered: pp.round_trip.len(),
        late_pct: 100.0 * pp.late as f64 / pp.sent.max(1) as f64,
        round_trip_ns: percentiles(&pp.round_trip).map(Tails::from),
        legs: RoundTripLegs {
            out: percentiles(&pp.legs.out).map(Tails::from),
            turn: percentiles(&pp.legs.turn).map(Tails::from),
            back: percentiles(&pp.legs.back).map(Tails::from),
        },
    };
    BenchReport {
        machine,
        td_us: td_ns as f64 / 1e3,
        controller: String::new(),
        valid: v.valid,
        ratios: ours
            .as_ref()
            .filter(|_| v.valid)
            .map(|o| Ratios::of(o, &pingpong, &floor)),
        invalid_reasons: v.reasons,
        floor,
        pingpong,
        ours,
        monitor_cost,
    }
}

/// The default scenario as the bench runs it: `seconds` long, pinned as the bench is,
/// with or without the monitor (placed and scheduled as the scenario says, drained as
/// `--monitor-drain-ms` says), checked as any scenario is.
fn bench_scenario(
    scenario: &Scenario,
    a: &BenchArgs,
    seconds: f64,
    monitor: bool,
    tag: &str,
) -> anyhow::Result<Scenario> {
    let mut f = scenario.file.clone();
    f.samples = (seconds * 1e9 / TS_NS as f64) as u64;
    f.instance = Some(format!("bench-{tag}-{}", std::process::id()));
    f.cpu.plant = Some(a.cpu_plant);
    f.cpu.servo = Some(a.cpu_servo);
    if monitor && f.cpu.monitor.is_none() {
        f.cpu.monitor = Some(a.cpu_plant);
    }
    f.monitor.enabled = monitor;
    if let Some(ms) = a.monitor_drain_ms {
        f.monitor.drain_interval_ms = ms;
    }
    f.track_following.retain(|t| t.to_sample <= f.samples);
    f.seek.retain(|s| s.at_sample < f.samples);
    f.output_dir = std::env::temp_dir();
    Ok(Scenario::from_file(
        f,
        std::path::Path::new("(bench)"),
        std::path::Path::new("."),
    )?)
}

/// A real-time run's report and, with the monitor, the monitor's summary.json.
type RunFigures = (RunReport, Option<(Summary, MonitorCost)>);

/// Whether one of the bench's real-time runs can be trusted: a run that ended with its
/// report can; one whose arm hit a crash stop (or whose loop diverged) cannot, and the
/// reason says so: on the default scenario, which a quiet host holds, that is a host
/// that starved the loop (the servo's commands late for so long that the arm coasted
/// into the stop), not a failure of the bench. Any other error is the bench's own.
pub(super) fn judge_run<T>(result: Result<T, RunError>) -> Result<Result<T, String>, RunError> {
    match result {
        Ok(r) => Ok(Ok(r)),
        Err(RunError::Diverged { what, .. }) => Ok(Err(format!(
            "cannot be trusted: {what} (a host that starves the loop lets the arm coast into a stop)"
        ))),
        Err(e) => Err(e),
    }
}

/// A real-time run of the default scenario for `seconds`, pinned as the bench is, with
/// or without the monitor (placed and scheduled as the scenario says): its figures, or
/// why they cannot be trusted ([`judge_run`]). Its run directory is removed.
fn realtime_run(
    scenario: &Scenario,
    a: &BenchArgs,
    seconds: f64,
    monitor: bool,
    tag: &str,
    exe: &std::path::Path,
) -> anyhow::Result<Result<RunFigures, String>> {
    let s = bench_scenario(scenario, a, seconds, monitor, tag)?;
    let stop = AtomicBool::new(false);
    let dir = std::env::temp_dir().join(format!("launch-bench-{tag}-{}", std::process::id()));
    let result = crate::run::run(
        &s,
        &LaunchOptions {
            run_dir: Some(dir.clone()),
            node_exe: Some(exe.to_path_buf()),
        },
        &stop,
    );
    let summary = monitor.then(|| read_monitor_summary(&dir.join("monitor")));
    let _ = std::fs::remove_dir_all(&dir);
    let rep = match judge_run(result)? {
        Ok(rep) => rep,
        Err(why) => return Ok(Err(why)),
    };
    anyhow::ensure!(
        rep.monitor_failed.is_none(),
        "the monitor failed: {:?}",
        rep.monitor_failed
    );
    Ok(Ok((rep, summary.transpose().map_err(anyhow::Error::msg)?)))
}

/// `launch bench`.
pub fn run(a: &BenchArgs) -> anyhow::Result<()> {
    let r = run_bench(a)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{}", render(&r));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use baselines::{Legs, PingPong};
    use node_runtime::pacer::Floor;

    /// What the launcher's run says of a run whose arm hit a crash stop.
    fn lost_the_head() -> RunError {
        RunError::Diverged {
            what: "the loop lost the head: the arm hit a crash stop at sample 4711 (t = 117.775 ms, yV = 31000.000 µm; 3 impacts in the run)".into(),
            traces: std::path::PathBuf::from("/tmp/launch-bench-ours-1"),
        }
    }

    fn clean_floor() -> Floor {
        let mut lateness = histogram();
        for _ in 0..1000 {
            lateness.saturating_record(1_200);
        }
        Floor {
            lateness,
            ticks: 1000,
            late_td: 0,
            late_period: 0,
        }
    }

    fn clean_pingpong() -> PingPong {
        let mut round_trip = histogram();
        // Values below 2048 ns, which the histogram keeps exactly.
        for _ in 0..1000 {
            round_trip.saturating_record(1_000);
        }
        PingPong {
            legs: Legs {
                out: histogram(),
                turn: histogram(),
                back: histogram(),
            },
            round_trip,
            sent: 1000,
            late: 0,
            max_lateness_ns: 2_000,
        }
    }

    fn our_figures() -> LoopFigures {
        let mut h = histogram();
        for _ in 0..1000 {
            h.saturating_record(1_500);
        }
        LoopFigures {
            ticks: 1000,
            miss_pct: 0.1,
            round_trip_ns: percentiles(&h).map(Tails::from),
            legs: RoundTripLegs {
                out: None,
                turn: None,
                back: None,
            },
        }
    }

    #[test]
    fn a_run_that_hit_a_crash_stop_is_an_untrusted_run_with_its_reason_and_other_errors_stay_errors(
    ) {
        let why = judge_run::<()>(Err(lost_the_head())).unwrap().unwrap_err();
        assert!(
            why.contains("the loop lost the head: the arm hit a crash stop at sample 4711"),
            "{why}"
        );
        // The bench removes its run directories: the reason does not send anyone there.
        assert!(!why.contains("/tmp/launch-bench-ours-1"), "{why}");
        assert_eq!(judge_run(Ok(7)).unwrap(), Ok(7));
        let e = judge_run::<()>(Err(RunError::Setup("no shared memory".into()))).unwrap_err();
        assert!(matches!(e, RunError::Setup(_)), "{e}");
    }

    #[test]
    fn an_untrusted_run_of_ours_makes_the_report_invalid_with_its_reason_and_no_ratio() {
        let (floor, pp) = (clean_floor(), clean_pingpong());
        let good = assemble("m".into(), 10_000, &floor, &pp, Ok(our_figures()), None);
        assert!(good.valid, "{:?}", good.invalid_reasons);
        assert_eq!(good.ratios.unwrap().p50, Some(1.5));

        let why = judge_run::<()>(Err(lost_the_head())).unwrap().unwrap_err();
        let bad = assemble("m".into(), 10_000, &floor, &pp, Err(why.clone()), None);
        assert!(!bad.valid);
        assert_eq!(bad.ratios, None);
        assert!(bad.ours.is_none());
        assert_eq!(bad.invalid_reasons, vec![format!("our loop's run {why}")]);
        // The baselines are still there to read.
        assert_eq!(bad.pingpong.answered, 1000);
        let json = serde_json::to_value(&bad).unwrap();
        assert!(json["loop"].is_null() && json["ratios"].is_null(), "{json}");
        assert_eq!(json["valid"], false);

        let table = render(&bad);
        assert!(table.contains("our loop round trip"), "{table}");
        assert!(table.contains("(invalid: see below)"), "{table}");
        assert!(
            table.contains(&format!("  - our loop's run {why}")),
            "{table}"
        );
        assert!(!table.contains("ours / raw:"), "{table}");
        assert!(table.contains("ours / floor: - (invalid)"), "{table}");
    }
}
