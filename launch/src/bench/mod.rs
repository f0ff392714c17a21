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
//! no ratio is printed from it.

mod baselines;
mod cost;
mod render;

use std::sync::atomic::AtomicBool;

use monitor::report::{MonitorCost, Summary};
use node_runtime::rt::{apply, RtArgs};
use node_runtime::stats::{latency_histogram, LatencyStats};
use serde::Serialize;

use crate::report::read_monitor_summary;
use crate::run::LaunchOptions;
use crate::scenario::Scenario;

use baselines::{pingpong, validity};
use cost::monitor_cost;

pub use baselines::{echo_main, Validity, MIN_ANSWERED_FRACTION, STALL_NS};
pub use cost::{CostRun, MonitorCostReport};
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
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// What `launch bench` measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// CPU model, cores, kernel.
    pub machine: String,
    /// Td of the runs, µs.
    pub td_us: f64,
    /// Bare timer loop: wake-up minus deadline.
    pub floor_lateness: Option<LatencyStats>,
    /// Ticks of the bare loop.
    pub floor_ticks: u64,
    /// Ticks later than Td, % (the floor of the miss rate).
    pub floor_late_pct: f64,
    /// Ticks later than a whole period, %.
    pub floor_late_period_pct: f64,
    /// Raw iceoryx2 ping-pong round trip.
    pub raw_round_trip: Option<LatencyStats>,
    /// Pongs later than Td after the tick started, % (what a do-nothing servo misses).
    pub raw_late_pct: f64,
    /// Pings sent by the raw ping-pong.
    pub pingpong_sent: u64,
    /// Pings whose pong came back within 10 periods.
    pub pingpong_answered: u64,
    /// Whether the baselines can be trusted; the ratios are printed only then.
    pub validity: Validity,
    /// Our round trip.
    pub ours_round_trip: Option<LatencyStats>,
    /// Our deadline misses, %.
    pub ours_miss_pct: f64,
    /// Our ticks.
    pub ours_ticks: u64,
    /// The monitor's cost (`None` with `--monitor-pairs 0`).
    pub monitor_cost: Option<MonitorCostReport>,
}

fn histogram() -> hdrhistogram::Histogram<u64> {
    latency_histogram()
}

fn percentiles(h: &hdrhistogram::Histogram<u64>) -> Option<LatencyStats> {
    (!h.is_empty()).then(|| LatencyStats::of(h))
}

const TS_NS: u64 = 25_000;
/// The plant's default spin margin (`plant-node run --spin-margin-us`), ns.
const SPIN_MARGIN_NS: u64 = plant_node::node::DEFAULT_SPIN_MARGIN_US * 1_000;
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
    let scenario = Scenario::default_scenario()?;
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
    let f = node_runtime::pacer::floor(a.seconds, TS_NS, SPIN_MARGIN_NS, td_ns);

    eprintln!(
        "bench: raw iceoryx2 ping-pong, {} s, cpu {} ↔ cpu {} ...",
        a.pingpong_seconds, a.cpu_plant, a.cpu_servo
    );
    let pp = pingpong(a, td_ns, &exe)?;

    eprintln!(
        "bench: our loop (default scenario, real time), {} s ...",
        a.seconds
    );
    let (rep, _) = realtime_run(&scenario, a, a.seconds, false, "ours", &exe)?;
    let t = rep.timing.expect("an ipc run has timing");

    let monitor_cost = if a.monitor_pairs > 0 {
        Some(monitor_cost(&scenario, a, &exe)?)
    } else {
        None
    };
    Ok(BenchReport {
        machine: machine(),
        td_us: td_ns as f64 / 1e3,
        floor_lateness: percentiles(&f.lateness),
        floor_ticks: f.ticks,
        floor_late_pct: f.late_td_pct(),
        floor_late_period_pct: f.late_period_pct(),
        raw_round_trip: percentiles(&pp.round_trip),
        raw_late_pct: 100.0 * pp.late as f64 / pp.sent.max(1) as f64,
        pingpong_sent: pp.sent,
        pingpong_answered: pp.round_trip.len(),
        validity: validity(&f.lateness, f.ticks, &pp),
        ours_round_trip: t.round_trip,
        ours_miss_pct: t.miss_pct,
        ours_ticks: t.ticks,
        monitor_cost,
    })
}

/// A real-time run of the default scenario for `seconds`, pinned as the bench is, with
/// or without the monitor (placed and scheduled as the scenario says); its report and,
/// with the monitor, the monitor's summary.json.
fn realtime_run(
    scenario: &Scenario,
    a: &BenchArgs,
    seconds: f64,
    monitor: bool,
    tag: &str,
    exe: &std::path::Path,
) -> anyhow::Result<(crate::report::RunReport, Option<(Summary, MonitorCost)>)> {
    let mut f = scenario.file.clone();
    f.samples = (seconds * 1e9 / TS_NS as f64) as u64;
    f.instance = Some(format!("bench-{tag}-{}", std::process::id()));
    f.cpu.plant = Some(a.cpu_plant);
    f.cpu.servo = Some(a.cpu_servo);
    if monitor && f.cpu.monitor.is_none() {
        f.cpu.monitor = Some(a.cpu_plant);
    }
    f.monitor.enabled = monitor;
    f.track_following.retain(|t| t.to_sample <= f.samples);
    f.seek.retain(|s| s.at_sample < f.samples);
    f.output_dir = std::env::temp_dir();
    let s = Scenario::from_file(
        f,
        std::path::Path::new("(bench)"),
        std::path::Path::new("."),
    )?;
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
    let rep = result?;
    anyhow::ensure!(
        rep.monitor_failed.is_none(),
        "the monitor failed: {:?}",
        rep.monitor_failed
    );
    Ok((rep, summary.transpose().map_err(anyhow::Error::msg)?))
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
