//! The monitor's cost: interleaved pairs of real-time runs without and with it. A pair
//! one of whose runs cannot be trusted (a starved host coasted its arm into a crash
//! stop, [`judge_run`](super::judge_run)) is left out of the figures and said why; the
//! goals are met only when every pair could be trusted.

use monitor::report::{MonitorCost, Summary};
use node_runtime::stats::LatencyStats;
use serde::Serialize;

use super::{realtime_run, BenchArgs};
use crate::report::RunReport;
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
    /// Pairs of runs asked for.
    pub pairs: u32,
    /// The runs of the pairs that could be trusted, in the order they ran; the figures
    /// below are theirs.
    pub runs: Vec<CostRun>,
    /// Why the other pairs could not be trusted, one line each (empty when all could).
    pub invalid_reasons: Vec<String>,
    /// Pooled miss rate without the monitor, % (`None`: no pair could be trusted; so
    /// for every figure below).
    pub miss_pct_without: Option<f64>,
    /// Pooled miss rate with the monitor, %.
    pub miss_pct_with: Option<f64>,
    /// Median of the runs' round-trip p99 without the monitor, ns.
    pub round_trip_p99_ns_without: Option<u64>,
    /// Median of the runs' round-trip p99 with the monitor, ns.
    pub round_trip_p99_ns_with: Option<u64>,
    /// Median of the runs' tick-lateness p99 without the monitor, ns.
    pub lateness_p99_ns_without: Option<u64>,
    /// Median of the runs' tick-lateness p99 with the monitor, ns.
    pub lateness_p99_ns_with: Option<u64>,
    /// Mean CPU use of the monitor, % of one core.
    pub monitor_cpu_pct: Option<f64>,
    /// Messages the monitor lost, all trusted runs.
    pub monitor_lost: u64,
    /// With over without the monitor (every ratio `None` when no pair could be trusted).
    pub ratios: CostRatios,
    /// Whether every goal is met: every pair trusted, misses and round-trip p99 ≤
    /// [`GOAL_RATIO`], tick lateness p99 ≤ [`GOAL_LATENESS_RATIO`], no message lost.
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

/// The median (`None` of nothing).
fn median(mut v: Vec<u64>) -> Option<u64> {
    v.sort_unstable();
    match v.len() {
        0 => None,
        n if n % 2 == 1 => Some(v[n / 2]),
        n => Some((v[n / 2 - 1] + v[n / 2]) / 2),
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
    let mut invalid_reasons = Vec::new();
    for pair in 0..a.monitor_pairs {
        let mut both = Vec::new();
        for monitor in [false, true] {
            eprintln!(
                "bench: monitor cost, pair {}/{}, {} the monitor, {} s ...",
                pair + 1,
                a.monitor_pairs,
                if monitor { "with" } else { "without" },
                a.monitor_seconds
            );
            let tag = format!("cost{pair}{}", if monitor { "m" } else { "n" });
            match realtime_run(scenario, a, a.monitor_seconds, monitor, &tag, exe)? {
                Ok((rep, summary)) => both.push(CostRun::of(monitor, &rep, summary.as_ref())),
                Err(why) => invalid_reasons.push(format!(
                    "pair {}, the run {} the monitor, {why}; the pair is left out",
                    pair + 1,
                    if monitor { "with" } else { "without" }
                )),
            }
        }
        if both.len() == 2 {
            runs.append(&mut both);
        }
    }
    Ok(summarize(placement, a.monitor_pairs, runs, invalid_reasons))
}

impl CostRun {
    /// The figures of one run's report (and, with the monitor, of its summary).
    fn of(monitor: bool, rep: &RunReport, summary: Option<&(Summary, MonitorCost)>) -> Self {
        let t = rep.timing.as_ref().expect("an ipc run has timing");
        let mon = summary.map(|(_, cost)| cost);
        Self {
            monitor,
            ticks: t.ticks,
            missed: t.missed,
            round_trip: t.round_trip,
            lateness: t.lateness,
            monitor_cpu_pct: mon.map(|m| m.cpu_pct),
            monitor_lost: summary.map(|(s, _)| s.monitor_lost_total),
            monitor_wakeups: mon.map(|m| m.wakeups),
            monitor_max_drain_us: mon.map(|m| m.max_drain_us),
        }
    }
}

/// Both sides of the trusted pairs summed up, beside the goals.
fn summarize(
    placement: String,
    pairs: u32,
    runs: Vec<CostRun>,
    invalid_reasons: Vec<String>,
) -> MonitorCostReport {
    let side = |with: bool| runs.iter().filter(move |r| r.monitor == with);
    let trusted = !runs.is_empty();
    let pooled = |with: bool| {
        let (m, t) = side(with).fold((0, 0), |(m, t), r| (m + r.missed, t + r.ticks));
        trusted.then(|| 100.0 * m as f64 / t.max(1) as f64)
    };
    let p99 = |with: bool, f: fn(&CostRun) -> Option<LatencyStats>| {
        median(side(with).filter_map(|r| f(r).map(|p| p.p99_ns)).collect())
    };
    let with: Vec<&CostRun> = side(true).collect();
    let (rt0, rt1) = (p99(false, |r| r.round_trip), p99(true, |r| r.round_trip));
    let (la0, la1) = (p99(false, |r| r.lateness), p99(true, |r| r.lateness));
    let ratio = |a: Option<f64>, b: Option<f64>| cost_ratio(a?, b?);
    let ns = |x: Option<u64>| x.map(|x| x as f64);
    let ratios = CostRatios {
        misses: ratio(pooled(true), pooled(false)),
        round_trip_p99: ratio(ns(rt1), ns(rt0)),
        lateness_p99: ratio(ns(la1), ns(la0)),
    };
    let monitor_lost = with.iter().filter_map(|r| r.monitor_lost).sum();
    let within = |r: Option<f64>, goal: f64| r.is_some_and(|r| r <= goal);
    let cpu: Vec<f64> = with.iter().filter_map(|r| r.monitor_cpu_pct).collect();
    MonitorCostReport {
        placement,
        pairs,
        miss_pct_without: pooled(false),
        miss_pct_with: pooled(true),
        round_trip_p99_ns_without: rt0,
        round_trip_p99_ns_with: rt1,
        lateness_p99_ns_without: la0,
        lateness_p99_ns_with: la1,
        monitor_cpu_pct: (!cpu.is_empty()).then(|| cpu.iter().sum::<f64>() / cpu.len() as f64),
        monitor_lost,
        goals_met: invalid_reasons.is_empty()
            && within(ratios.misses, GOAL_RATIO)
            && within(ratios.round_trip_p99, GOAL_RATIO)
            && within(ratios.lateness_p99, GOAL_LATENESS_RATIO)
            && monitor_lost == 0,
        ratios,
        runs,
        invalid_reasons,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(monitor: bool, missed: u64, p99_ns: u64) -> CostRun {
        let stats = LatencyStats {
            count: 1000,
            p50_ns: p99_ns / 2,
            p99_ns,
            p999_ns: p99_ns,
            max_ns: p99_ns,
            mean_ns: p99_ns as f64 / 2.0,
        };
        CostRun {
            monitor,
            ticks: 1000,
            missed,
            round_trip: Some(stats),
            lateness: Some(stats),
            monitor_cpu_pct: monitor.then_some(2.0),
            monitor_lost: monitor.then_some(0),
            monitor_wakeups: monitor.then_some(100),
            monitor_max_drain_us: monitor.then_some(50.0),
        }
    }

    #[test]
    fn the_trusted_pairs_give_the_figures_and_an_untrusted_one_says_why_and_fails_the_goals() {
        let all = summarize(
            "p".into(),
            2,
            vec![
                run(false, 1, 4_000),
                run(true, 1, 4_000),
                run(false, 1, 4_000),
                run(true, 1, 4_000),
            ],
            vec![],
        );
        assert!(all.goals_met);
        assert_eq!(all.ratios.round_trip_p99, Some(1.0));

        // The second pair lost a run: only the first pair's figures, and no goal met.
        let why = "pair 2, the run with the monitor, cannot be trusted: the loop lost the head";
        let one = summarize(
            "p".into(),
            2,
            vec![run(false, 1, 4_000), run(true, 2, 6_000)],
            vec![why.into()],
        );
        assert_eq!(one.miss_pct_with, Some(0.2));
        assert_eq!(one.round_trip_p99_ns_with, Some(6_000));
        assert_eq!(one.ratios.misses, Some(2.0));
        assert!(!one.goals_met);
        assert!(crate::bench::render::render_cost(&one).contains(&format!("INVALID: {why}")));

        // No pair trusted: no figure and no ratio, rather than zeros.
        let none = summarize("p".into(), 1, vec![], vec![why.into()]);
        assert_eq!(none.miss_pct_without, None);
        assert_eq!(none.round_trip_p99_ns_with, None);
        assert_eq!(none.monitor_cpu_pct, None);
        assert_eq!(
            none.ratios,
            CostRatios {
                misses: None,
                round_trip_p99: None,
                lateness_p99: None
            }
        );
        assert!(!none.goals_met);
    }
}
