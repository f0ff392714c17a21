//! `launch bench`: the loop's cost beside what the machine and the transport give for
//! free, measured in one run on the same cores.
//!
//! Three measurements, in this order, each pinned like a run (`--cpu-plant`,
//! `--cpu-servo`):
//! 1. **Timer floor** (what cyclictest would see): a bare 40 kHz loop on the plant's CPU
//!    that sleeps until 50 µs before each deadline and spins to it, with no IPC. A tick
//!    is *late* when it wakes more than Td after its deadline: even an infinitely fast
//!    servo could not have its command applied in time.
//! 2. **Raw iceoryx2 ping-pong** between two processes: the same messages as the loop
//!    (`PositionSample` out, `Command` back), paced at 40 kHz the same way, answered by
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
//! the monitor.

use std::path::PathBuf;
use std::process::{Command as Process, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::PortFactory;
use monitor::report::{MonitorCost, Summary};
use node_runtime::clock::monotonic_ns;
use node_runtime::rt::{apply, RtArgs};
use node_runtime::stats::{latency_histogram, LatencyStats};
use node_runtime::TickPacer;
use serde::Serialize;
use wire::services::{create_node, open_pubsub};
use wire::{Command, Instance, PositionSample};

use crate::report::read_monitor_summary;
use crate::run::LaunchOptions;
use crate::scenario::Scenario;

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

/// One real-time run of the monitor's cost measurement.
#[derive(Debug, Clone, Serialize)]
pub struct CostRun {
    /// Whether the monitor ran beside the nodes.
    pub monitor: bool,
    /// Ticks.
    pub ticks: u64,
    /// Deadline misses.
    pub missed: u64,
    /// Round trip, sample published → command at the plant.
    pub round_trip: Option<LatencyStats>,
    /// Tick lateness, plant wake-up − deadline.
    pub lateness: Option<LatencyStats>,
    /// The monitor's CPU use, % of one core over its run (with the monitor).
    pub monitor_cpu_pct: Option<f64>,
    /// Messages the monitor lost (with the monitor).
    pub monitor_lost: Option<u64>,
    /// The monitor's wake-ups (with the monitor).
    pub monitor_wakeups: Option<u64>,
    /// The monitor's longest drain, µs (with the monitor).
    pub monitor_max_drain_us: Option<f64>,
}

/// The monitor's cost: both sides summed up.
#[derive(Debug, Clone, Serialize)]
pub struct MonitorCostReport {
    /// The monitor's scheduling and placement, as the default scenario sets them.
    pub placement: String,
    /// Every run, in the order they ran.
    pub runs: Vec<CostRun>,
    /// Pooled miss rate without the monitor, %.
    pub miss_pct_without: f64,
    /// Pooled miss rate with the monitor, %.
    pub miss_pct_with: f64,
    /// Median of the runs' round-trip p99 without the monitor, ns.
    pub round_trip_p99_ns_without: u64,
    /// Median of the runs' round-trip p99 with the monitor, ns.
    pub round_trip_p99_ns_with: u64,
    /// Median of the runs' tick-lateness p99 without the monitor, ns.
    pub lateness_p99_ns_without: u64,
    /// Median of the runs' tick-lateness p99 with the monitor, ns.
    pub lateness_p99_ns_with: u64,
    /// Mean CPU use of the monitor, % of one core.
    pub monitor_cpu_pct: f64,
    /// Messages the monitor lost, all runs.
    pub monitor_lost: u64,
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

/// A tick later than this is a stall of the machine, not a latency: a baseline that saw
/// one cannot be compared with a run that did not (400 periods).
pub const STALL_NS: u64 = 10_000_000;
/// Fewest pings a valid ping-pong baseline answers, as a fraction of those sent.
pub const MIN_ANSWERED_FRACTION: f64 = 0.99;

/// The timer floor: the plant's own pacer ([`TickPacer`], same spin margin), with no
/// IPC. Returns the lateness histogram, ticks, ticks late by > Td, by > a period.
fn floor(seconds: f64, td_ns: u64) -> (hdrhistogram::Histogram<u64>, u64, u64, u64) {
    let mut h = histogram();
    let n = (seconds * 1e9 / TS_NS as f64) as u64;
    let (mut late, mut late_period) = (0, 0);
    let mut pacer = TickPacer::starting_in(TS_NS, SPIN_MARGIN_NS, START_DELAY_NS);
    for k in 0..n {
        let t = pacer.wait(k);
        let lateness = t.wake_ns - t.deadline_ns;
        h.saturating_record(lateness.max(1));
        late += u64::from(lateness > td_ns);
        late_period += u64::from(lateness > TS_NS);
    }
    (h, n, late, late_period)
}

/// The pong side of the raw ping-pong: answers every ping at once, busy-polling.
pub fn echo_main(args: &[std::ffi::OsString]) -> std::process::ExitCode {
    let inst = args
        .get(1)
        .and_then(|a| a.to_str())
        .and_then(|a| Instance::new(a).ok());
    let cpu = args
        .get(2)
        .and_then(|a| a.to_str())
        .and_then(|a| a.parse().ok());
    let Some(inst) = inst else {
        eprintln!("iox-echo: usage: iox-echo INSTANCE [CPU]");
        return std::process::ExitCode::from(2);
    };
    apply(&RtArgs {
        cpu,
        ..Default::default()
    });
    let stop = match node_runtime::rt::stop_flag() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("iox-echo: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let r = (|| -> Result<(), wire::WireError> {
        let node = create_node("echo", &inst)?;
        let pings = open_pubsub::<PositionSample>(&node, &inst)?;
        let pongs = open_pubsub::<Command>(&node, &inst)?;
        let sub = pings
            .subscriber_builder()
            .buffer_size(wire::services::LOOP_BUFFER)
            .create()
            .map_err(|e| wire::services::port_error(&inst, wire::Topic::Sample, "subscriber", e))?;
        let publ = pongs
            .publisher_builder()
            .create()
            .map_err(|e| wire::services::port_error(&inst, wire::Topic::Command, "publisher", e))?;
        let mut idle: u64 = 0;
        while !stop.load(Ordering::Relaxed) {
            match sub.receive() {
                Ok(Some(s)) => {
                    idle = 0;
                    let seq = s.seq;
                    let last = s.flags & wire::FLAG_LAST != 0;
                    drop(s);
                    let _ = publ.send_copy(Command {
                        seq,
                        sent_ns: monotonic_ns(),
                        ..Default::default()
                    });
                    if last {
                        break;
                    }
                }
                _ => {
                    idle += 1;
                    if idle > 200_000_000 {
                        break;
                    }
                    core::hint::spin_loop();
                }
            }
        }
        Ok(())
    })();
    match r {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("iox-echo: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn pingpong(a: &BenchArgs, td_ns: u64, exe: &PathBuf) -> anyhow::Result<PingPong> {
    let inst = Instance::new(&format!("bench-raw-{}", std::process::id()))?;
    let node = create_node("ping", &inst)?;
    let pings = open_pubsub::<PositionSample>(&node, &inst)?;
    let pongs = open_pubsub::<Command>(&node, &inst)?;
    let sub = pongs
        .subscriber_builder()
        .buffer_size(wire::services::LOOP_BUFFER)
        .create()
        .map_err(|e| anyhow::anyhow!("pong subscriber: {e:?}"))?;
    let publ = pings
        .publisher_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("ping publisher: {e:?}"))?;
    let mut child = Process::new(exe)
        .arg("iox-echo")
        .arg(inst.as_str())
        .arg(a.cpu_servo.to_string())
        .stdin(Stdio::null())
        .spawn()?;
    let t_ready = monotonic_ns();
    while pongs.dynamic_config().number_of_publishers() == 0 {
        if monotonic_ns() - t_ready > 20_000_000_000 {
            let _ = child.kill();
            let _ = child.wait();
            anyhow::bail!("the echo process did not come up");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let _ = publ.update_connections();
    let _ = sub.update_connections();
    let mut h = histogram();
    let n = (a.pingpong_seconds * 1e9 / TS_NS as f64) as u64;
    let mut late = 0;
    let mut stall_ns = 0;
    let mut pacer = TickPacer::starting_in(TS_NS, SPIN_MARGIN_NS, START_DELAY_NS);
    for k in 0..n {
        let tick = pacer.wait(k);
        let deadline = tick.deadline_ns;
        stall_ns = stall_ns.max(tick.wake_ns - deadline);
        let published = monotonic_ns();
        let _ = publ.send_copy(PositionSample {
            seq: k,
            published_ns: published,
            flags: if k + 1 == n { wire::FLAG_LAST } else { 0 },
            ..Default::default()
        });
        let sent = monotonic_ns();
        let give_up = deadline + 10 * TS_NS;
        loop {
            if let Ok(Some(c)) = sub.receive() {
                if c.seq == k {
                    let arrival = monotonic_ns();
                    h.saturating_record((arrival - published).max(1));
                    // The loop's rule: Td from the send of the ping (or from the
                    // deadline, were the send early).
                    late += u64::from(arrival > deadline.max(sent) + td_ns);
                    break;
                }
                continue;
            }
            if monotonic_ns() > give_up {
                late += 1;
                break;
            }
            core::hint::spin_loop();
        }
    }
    let _ = child.wait();
    Ok(PingPong {
        round_trip: h,
        sent: n,
        late,
        max_lateness_ns: stall_ns,
    })
}

/// What the raw ping-pong measured.
struct PingPong {
    round_trip: hdrhistogram::Histogram<u64>,
    sent: u64,
    late: u64,
    max_lateness_ns: u64,
}

/// Whether the baselines can be compared with our loop.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Validity {
    /// True when every baseline can be trusted.
    pub valid: bool,
    /// Why not, one line each (empty when valid).
    pub reasons: Vec<String>,
}

/// A baseline cannot be trusted when the machine stalled under it (a tick more than
/// [`STALL_NS`] late: one such stall makes a fifth of a 10 s floor late, as a run of
/// this bench once showed) or when the ping-pong answered fewer than
/// [`MIN_ANSWERED_FRACTION`] of its pings (its percentiles then describe the few that
/// came back, not the transport).
fn validity(floor: &hdrhistogram::Histogram<u64>, floor_ticks: u64, pp: &PingPong) -> Validity {
    let mut reasons = Vec::new();
    if floor_ticks == 0 || floor.is_empty() {
        reasons.push("the timer floor recorded no tick".to_string());
    } else if floor.max() > STALL_NS {
        reasons.push(format!(
            "the machine stalled during the timer floor: one tick woke {:.1} ms late (more than {} ms)",
            floor.max() as f64 / 1e6,
            STALL_NS / 1_000_000
        ));
    }
    if pp.max_lateness_ns > STALL_NS {
        reasons.push(format!(
            "the machine stalled during the raw ping-pong: one ping went out {:.1} ms late",
            pp.max_lateness_ns as f64 / 1e6
        ));
    }
    let answered = pp.round_trip.len();
    if (answered as f64) < MIN_ANSWERED_FRACTION * pp.sent as f64 {
        reasons.push(format!(
            "the raw ping-pong answered {answered} of {} pings ({:.2} %, fewer than {:.0} %)",
            pp.sent,
            100.0 * answered as f64 / pp.sent.max(1) as f64,
            100.0 * MIN_ANSWERED_FRACTION
        ));
    }
    Validity {
        valid: reasons.is_empty(),
        reasons,
    }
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
    let (fh, fticks, flate, flate_period) = floor(a.seconds, td_ns);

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
        floor_lateness: percentiles(&fh),
        floor_ticks: fticks,
        floor_late_pct: 100.0 * flate as f64 / fticks.max(1) as f64,
        floor_late_period_pct: 100.0 * flate_period as f64 / fticks.max(1) as f64,
        raw_round_trip: percentiles(&pp.round_trip),
        raw_late_pct: 100.0 * pp.late as f64 / pp.sent.max(1) as f64,
        pingpong_sent: pp.sent,
        pingpong_answered: pp.round_trip.len(),
        validity: validity(&fh, fticks, &pp),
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

fn median(mut v: Vec<u64>) -> u64 {
    v.sort_unstable();
    match v.len() {
        0 => 0,
        n if n % 2 == 1 => v[n / 2],
        n => (v[n / 2 - 1] + v[n / 2]) / 2,
    }
}

/// Interleaved pairs of runs without and with the monitor.
fn monitor_cost(
    scenario: &Scenario,
    a: &BenchArgs,
    exe: &std::path::Path,
) -> anyhow::Result<MonitorCostReport> {
    anyhow::ensure!(
        a.monitor_seconds > 0.0 && a.monitor_seconds <= 600.0,
        "--monitor-seconds {} is outside (0, 600]",
        a.monitor_seconds
    );
    let m = &scenario.file.monitor;
    let placement = format!(
        "SCHED_{} nice {}, cpu {}, drain every {} ms",
        m.sched.as_str().to_uppercase(),
        m.nice,
        scenario.file.cpu.monitor.unwrap_or(a.cpu_plant),
        m.drain_interval_ms
    );
    let mut runs = Vec::new();
    for pair in 0..a.monitor_pairs {
        for monitor in [false, true] {
            eprintln!(
                "bench: monitor cost, pair {}/{}, {} the monitor, {} s ...",
                pair + 1,
                a.monitor_pairs,
                if monitor { "with" } else { "without" },
                a.monitor_seconds
            );
            let tag = format!("cost{pair}{}", if monitor { "m" } else { "n" });
            let (rep, summary) = realtime_run(scenario, a, a.monitor_seconds, monitor, &tag, exe)?;
            let t = rep.timing.expect("an ipc run has timing");
            let mon = summary.as_ref().map(|(_, cost)| cost);
            runs.push(CostRun {
                monitor,
                ticks: t.ticks,
                missed: t.missed,
                round_trip: t.round_trip,
                lateness: t.lateness,
                monitor_cpu_pct: mon.map(|m| m.cpu_pct),
                monitor_lost: summary.as_ref().map(|(s, _)| s.monitor_lost_total),
                monitor_wakeups: mon.map(|m| m.wakeups),
                monitor_max_drain_us: mon.map(|m| m.max_drain_us),
            });
        }
    }
    let side = |with: bool| runs.iter().filter(move |r| r.monitor == with);
    let pooled = |with: bool| {
        let (m, t) = side(with).fold((0, 0), |(m, t), r| (m + r.missed, t + r.ticks));
        100.0 * m as f64 / t.max(1) as f64
    };
    let p99 = |with: bool, f: fn(&CostRun) -> Option<LatencyStats>| {
        median(side(with).filter_map(|r| f(r).map(|p| p.p99_ns)).collect())
    };
    let with: Vec<&CostRun> = side(true).collect();
    Ok(MonitorCostReport {
        placement,
        miss_pct_without: pooled(false),
        miss_pct_with: pooled(true),
        round_trip_p99_ns_without: p99(false, |r| r.round_trip),
        round_trip_p99_ns_with: p99(true, |r| r.round_trip),
        lateness_p99_ns_without: p99(false, |r| r.lateness),
        lateness_p99_ns_with: p99(true, |r| r.lateness),
        monitor_cpu_pct: with.iter().filter_map(|r| r.monitor_cpu_pct).sum::<f64>()
            / with.len().max(1) as f64,
        monitor_lost: with.iter().filter_map(|r| r.monitor_lost).sum(),
        runs,
    })
}

fn us(ns: u64) -> String {
    format!("{:.2}", ns as f64 / 1e3)
}

fn row(name: &str, p: &Option<LatencyStats>) -> String {
    match p {
        Some(p) => format!(
            "{name:<34} {:>9} {:>9} {:>9} {:>9} {:>10}\n",
            us(p.p50_ns),
            us(p.p99_ns),
            us(p.p999_ns),
            us(p.max_ns),
            p.count
        ),
        None => format!("{name:<34} (nothing recorded)\n"),
    }
}

fn ratio(a: Option<u64>, b: Option<u64>) -> String {
    match (a, b) {
        (Some(a), Some(b)) if b > 0 => format!("{:.2}×", a as f64 / b as f64),
        _ => "-".into(),
    }
}

/// The table.
pub fn render(r: &BenchReport) -> String {
    let mut s = format!(
        "machine: {}\nTd = {} µs, Ts = 25 µs\n\n",
        r.machine, r.td_us
    );
    s.push_str(&format!(
        "{:<34} {:>9} {:>9} {:>9} {:>9} {:>10}\n",
        "latency (µs)", "p50", "p99", "p99.9", "max", "count"
    ));
    s.push_str(&row("timer floor: wake − deadline", &r.floor_lateness));
    s.push_str(&row("raw iceoryx2 ping-pong round trip", &r.raw_round_trip));
    s.push_str(&row("our loop round trip", &r.ours_round_trip));
    let (o, w) = (r.ours_round_trip, r.raw_round_trip);
    s.push_str(&format!(
        "raw ping-pong: {} of {} pings answered\n",
        r.pingpong_answered, r.pingpong_sent
    ));
    if r.validity.valid {
        s.push_str(&format!(
            "\nours / raw: p50 {}, p99 {}  (goal ≤ 1.3×)\n",
            ratio(o.map(|p| p.p50_ns), w.map(|p| p.p50_ns)),
            ratio(o.map(|p| p.p99_ns), w.map(|p| p.p99_ns)),
        ));
    } else {
        s.push_str("\nBASELINES INVALID: no ratio is printed\n");
        for why in &r.validity.reasons {
            s.push_str(&format!("  - {why}\n"));
        }
    }
    s.push_str(&format!(
        "\nlate / missed ticks (%)\n  timer floor, late by > Td:        {:.4}  ({:.4} late by > a period; {} ticks)\n  raw ping-pong, pong later than Td: {:.4}\n  our loop, deadline misses:         {:.4}  ({} ticks)\n",
        r.floor_late_pct, r.floor_late_period_pct, r.floor_ticks, r.raw_late_pct, r.ours_miss_pct, r.ours_ticks
    ));
    let miss_ratio = if !r.validity.valid {
        "- (baselines invalid)".into()
    } else if r.floor_late_pct > 0.0 {
        format!("{:.2}×", r.ours_miss_pct / r.floor_late_pct)
    } else if r.ours_miss_pct == 0.0 {
        "both zero".into()
    } else {
        "floor is zero".into()
    };
    s.push_str(&format!("  ours / floor: {miss_ratio}  (goal ≤ 1.5×)\n"));
    if let Some(c) = &r.monitor_cost {
        s.push_str(&render_cost(c));
    }
    s
}

fn render_cost(c: &MonitorCostReport) -> String {
    let pairs = c.runs.len() / 2;
    let mut s = format!(
        "\nthe monitor's cost ({pairs} interleaved pairs of runs; monitor {})\n",
        c.placement
    );
    s.push_str(&format!(
        "  {:<26} {:>12} {:>12} {:>8}\n",
        "", "without", "with", "ratio"
    ));
    let ratio_f = |a: f64, b: f64| {
        if b > 0.0 {
            format!("{:.2}×", a / b)
        } else if a == 0.0 {
            "both 0".into()
        } else {
            "-".into()
        }
    };
    s.push_str(&format!(
        "  {:<26} {:>12.4} {:>12.4} {:>8}  (goal ≤ 1.2×)\n",
        "misses, pooled (%)",
        c.miss_pct_without,
        c.miss_pct_with,
        ratio_f(c.miss_pct_with, c.miss_pct_without)
    ));
    s.push_str(&format!(
        "  {:<26} {:>12} {:>12} {:>8}  (goal ≤ 1.2×)\n",
        "round trip p99, median (µs)",
        us(c.round_trip_p99_ns_without),
        us(c.round_trip_p99_ns_with),
        ratio(
            Some(c.round_trip_p99_ns_with),
            Some(c.round_trip_p99_ns_without)
        )
    ));
    s.push_str(&format!(
        "  {:<26} {:>12} {:>12} {:>8}\n",
        "tick lateness p99, median (µs)",
        us(c.lateness_p99_ns_without),
        us(c.lateness_p99_ns_with),
        ratio(
            Some(c.lateness_p99_ns_with),
            Some(c.lateness_p99_ns_without)
        )
    ));
    s.push_str(&format!(
        "  monitor: {:.2} % of a core, lost {} messages (goal: 0)\n  per run (misses %, round-trip p99 µs):",
        c.monitor_cpu_pct, c.monitor_lost
    ));
    for r in &c.runs {
        s.push_str(&format!(
            " {}{:.2}/{}",
            if r.monitor { "+" } else { "-" },
            100.0 * r.missed as f64 / r.ticks.max(1) as f64,
            r.round_trip.map_or("-".into(), |p| us(p.p99_ns))
        ));
    }
    s.push('\n');
    s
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

    fn pingpong_with(answered: u64, sent: u64, worst_ns: u64) -> PingPong {
        let mut h = histogram();
        for _ in 0..answered {
            h.saturating_record(3_000);
        }
        PingPong {
            round_trip: h,
            sent,
            late: sent - answered,
            max_lateness_ns: worst_ns,
        }
    }

    fn floor_with(worst_ns: u64) -> hdrhistogram::Histogram<u64> {
        let mut h = histogram();
        for _ in 0..1000 {
            h.saturating_record(200);
        }
        h.saturating_record(worst_ns);
        h
    }

    #[test]
    fn clean_baselines_are_valid() {
        let v = validity(
            &floor_with(40_000),
            1001,
            &pingpong_with(199_000, 200_000, 40_000),
        );
        assert_eq!(
            v,
            Validity {
                valid: true,
                reasons: vec![]
            }
        );
    }

    #[test]
    fn a_ping_pong_that_answered_too_few_pings_is_invalid_and_says_how_many() {
        // The figure the issue saw on a host where a past-target clock_nanosleep costs a
        // period: 1,825 answers of 200,000.
        let v = validity(
            &floor_with(40_000),
            1001,
            &pingpong_with(1_825, 200_000, 40_000),
        );
        assert!(!v.valid);
        assert_eq!(
            v.reasons,
            vec!["the raw ping-pong answered 1825 of 200000 pings (0.91 %, fewer than 99 %)"]
        );
    }

    #[test]
    fn a_stall_under_a_baseline_makes_it_invalid() {
        let v = validity(
            &floor_with(100_000_000),
            1001,
            &pingpong_with(200_000, 200_000, 0),
        );
        assert!(!v.valid);
        assert!(
            v.reasons[0].starts_with(
                "the machine stalled during the timer floor: one tick woke 100.0 ms late"
            ),
            "{:?}",
            v.reasons
        );
        let v = validity(
            &floor_with(0),
            1001,
            &pingpong_with(200_000, 200_000, 12_000_000),
        );
        assert!(
            v.reasons[0].contains("during the raw ping-pong"),
            "{:?}",
            v.reasons
        );
    }
}
