//! The monitor's cost: interleaved pairs of real-time runs without and with it.

use node_runtime::stats::LatencyStats;
use serde::Serialize;

use super::{realtime_run, BenchArgs};
use crate::scenario::Scenario;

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
    /// With over without the monitor.
    pub ratios: CostRatios,
    /// Whether every goal is met: misses and round-trip p99 ≤ [`GOAL_RATIO`], tick
    /// lateness p99 ≤ [`GOAL_LATENESS_RATIO`], no message lost.
    pub goals_met: bool,
}

/// With over without the monitor (`None`: the side without had 0, the one with did
/// not; both 0 is a ratio of 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CostRatios {
    /// Pooled misses.
    pub misses: Option<f64>,
    /// Median round-trip p99.
    pub round_trip_p99: Option<f64>,
    /// Median tick-lateness p99.
    pub lateness_p99: Option<f64>,
}

/// The goal on the monitor's cost in misses and round-trip p99: at most this ratio.
pub const GOAL_RATIO: f64 = 1.2;
/// The goal on the monitor's cost in the plant's tick-lateness p99.
pub const GOAL_LATENESS_RATIO: f64 = 2.0;

/// `a / b`; 1 when both are 0, `None` when only `b` is (the one ratio of the bench:
/// ours over a baseline, with over without the monitor).
pub(super) fn cost_ratio(a: f64, b: f64) -> Option<f64> {
    if b > 0.0 {
        Some(a / b)
    } else if a == 0.0 {
        Some(1.0)
    } else {
        None
    }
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
pub(super) fn monitor_cost(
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
        a.monitor_drain_ms.unwrap_or(m.drain_interval_ms)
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
    let (rt0, rt1) = (p99(false, |r| r.round_trip), p99(true, |r| r.round_trip));
    let (la0, la1) = (p99(false, |r| r.lateness), p99(true, |r| r.lateness));
    let ratios = CostRatios {
        misses: cost_ratio(pooled(true), pooled(false)),
        round_trip_p99: cost_ratio(rt1 as f64, rt0 as f64),
        lateness_p99: cost_ratio(la1 as f64, la0 as f64),
    };
    let monitor_lost = with.iter().filter_map(|r| r.monitor_lost).sum();
    let within = |r: Option<f64>, goal: f64| r.is_some_and(|r| r <= goal);
    Ok(MonitorCostReport {
        placement,
        miss_pct_without: pooled(false),
        miss_pct_with: pooled(true),
        round_trip_p99_ns_without: rt0,
        round_trip_p99_ns_with: rt1,
        lateness_p99_ns_without: la0,
        lateness_p99_ns_with: la1,
        monitor_cpu_pct: with.iter().filter_map(|r| r.monitor_cpu_pct).sum::<f64>()
            / with.len().max(1) as f64,
        monitor_lost,
        goals_met: within(ratios.misses, GOAL_RATIO)
            && within(ratios.round_trip_p99, GOAL_RATIO)
            && within(ratios.lateness_p99, GOAL_LATENESS_RATIO)
            && monitor_lost == 0,
        ratios,
        runs,
    })
}
