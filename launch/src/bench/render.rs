//! The bench's table.

use node_runtime::stats::LatencyStats;

use super::cost::MonitorCostReport;
use super::BenchReport;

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
