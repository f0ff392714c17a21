//! The bench's table.

use super::cost::{MonitorCostReport, GOAL_LATENESS_RATIO, GOAL_RATIO};
use super::{BenchReport, Ratios, RoundTripLegs, Tails};

fn us(ns: u64) -> String {
    format!("{:.2}", ns as f64 / 1e3)
}

fn row(name: &str, p: &Option<Tails>) -> String {
    match p {
        Some(p) => format!(
            "{name:<34} {:>9} {:>9} {:>9} {:>9} {:>10}\n",
            us(p.p50),
            us(p.p99),
            us(p.p999),
            us(p.max),
            p.count
        ),
        None => format!("{name:<34} (nothing recorded)\n"),
    }
}

fn leg(name: &str, raw: &Option<Tails>, ours: &Option<Tails>) -> String {
    let f = |t: &Option<Tails>, p: fn(&Tails) -> u64| t.as_ref().map_or("-".into(), |t| us(p(t)));
    format!(
        "  {name:<34} {:>8} {:>9} {:>9} {:>9}\n",
        f(raw, |t| t.p50),
        f(raw, |t| t.p99),
        f(ours, |t| t.p50),
        f(ours, |t| t.p99)
    )
}

/// The table.
pub fn render(r: &BenchReport) -> String {
    let mut s = format!(
        "machine: {}\nTd = {} µs, Ts = 25 µs, controller {}\n\n",
        r.machine, r.td_us, r.controller
    );
    s.push_str(&format!(
        "{:<34} {:>9} {:>9} {:>9} {:>9} {:>10}\n",
        "latency (µs)", "p50", "p99", "p99.9", "max", "count"
    ));
    s.push_str(&row("timer floor: wake − deadline", &r.floor.lateness_ns));
    s.push_str(&row(
        "raw iceoryx2 ping-pong round trip",
        &r.pingpong.round_trip_ns,
    ));
    match &r.ours {
        Some(o) => s.push_str(&row("our loop round trip", &o.round_trip_ns)),
        None => s.push_str(&format!(
            "{:<34} (invalid: see below)\n",
            "our loop round trip"
        )),
    }
    let no_legs = RoundTripLegs {
        out: None,
        turn: None,
        back: None,
    };
    let ours_legs = r.ours.as_ref().map_or(&no_legs, |o| &o.legs);
    s.push_str(&format!(
        "\nround trip by leg (µs)              raw p50   raw p99  ours p50  ours p99\n{}{}{}",
        leg(
            "out: published → other side has it",
            &r.pingpong.legs.out,
            &ours_legs.out
        ),
        leg(
            "turn: has it → stamp before send",
            &r.pingpong.legs.turn,
            &ours_legs.turn
        ),
        leg(
            "back: → answer seen",
            &r.pingpong.legs.back,
            &ours_legs.back
        ),
    ));
    s.push_str(&format!(
        "raw ping-pong: {} of {} pings answered\n",
        r.pingpong.answered, r.pingpong.sent
    ));
    let times = |x: Option<f64>| x.map_or("-".into(), |x| format!("{x:.2}×"));
    match &r.ratios {
        Some(q) => s.push_str(&format!(
            "\nours / raw: p50 {}, p99 {}  (goal ≤ 1.3×)\n",
            times(q.p50),
            times(q.p99)
        )),
        None => {
            s.push_str("\nINVALID (a baseline or our run): no ratio is printed\n");
            for why in &r.invalid_reasons {
                s.push_str(&format!("  - {why}\n"));
            }
        }
    }
    let ours_misses = r.ours.as_ref().map_or("invalid".into(), |o| {
        format!("{:.4}  ({} ticks)", o.miss_pct, o.ticks)
    });
    s.push_str(&format!(
        "\nlate / missed ticks (%)\n  timer floor, late by > Td:        {:.4}  ({:.4} late by > a period; {} ticks)\n  raw ping-pong, pong later than Td: {:.4}\n  our loop, deadline misses:         {ours_misses}\n",
        r.floor.late_pct,
        r.floor.late_period_pct,
        r.floor.ticks,
        r.pingpong.late_pct,
    ));
    let miss_ratio = match (&r.ratios, &r.ours) {
        (None, _) | (_, None) => "- (invalid)".into(),
        (
            Some(Ratios {
                misses: Some(m), ..
            }),
            _,
        ) => format!("{m:.2}×"),
        (Some(_), Some(o)) if o.miss_pct == 0.0 => "both zero".into(),
        (Some(_), Some(_)) => "floor is zero".into(),
    };
    s.push_str(&format!("  ours / floor: {miss_ratio}  (goal ≤ 1.5×)\n"));
    if let Some(c) = &r.monitor_cost {
        s.push_str(&render_cost(c));
    }
    s
}

pub(super) fn render_cost(c: &MonitorCostReport) -> String {
    let trusted = c.runs.len() / 2;
    let mut s = format!(
        "\nthe monitor's cost ({trusted} of {} interleaved pairs of runs trusted; monitor {})\n",
        c.pairs, c.placement
    );
    s.push_str(&format!(
        "  {:<26} {:>12} {:>12} {:>8}\n",
        "", "without", "with", "ratio"
    ));
    let times = |x: Option<f64>| x.map_or("-".into(), |x| format!("{x:.2}×"));
    let pct = |x: Option<f64>| x.map_or("-".into(), |x| format!("{x:.4}"));
    let micros = |x: Option<u64>| x.map_or("-".into(), us);
    s.push_str(&format!(
        "  {:<26} {:>12} {:>12} {:>8}  (goal ≤ {GOAL_RATIO}×)\n",
        "misses, pooled (%)",
        pct(c.miss_pct_without),
        pct(c.miss_pct_with),
        times(c.ratios.misses)
    ));
    s.push_str(&format!(
        "  {:<26} {:>12} {:>12} {:>8}  (goal ≤ {GOAL_RATIO}×)\n",
        "round trip p99, median (µs)",
        micros(c.round_trip_p99_ns_without),
        micros(c.round_trip_p99_ns_with),
        times(c.ratios.round_trip_p99)
    ));
    s.push_str(&format!(
        "  {:<26} {:>12} {:>12} {:>8}  (goal ≤ {GOAL_LATENESS_RATIO}×)\n",
        "tick lateness p99, median (µs)",
        micros(c.lateness_p99_ns_without),
        micros(c.lateness_p99_ns_with),
        times(c.ratios.lateness_p99)
    ));
    s.push_str(&format!(
        "  monitor: {} % of a core, lost {} messages (goal: 0); goals {}\n",
        c.monitor_cpu_pct.map_or("-".into(), |x| format!("{x:.2}")),
        c.monitor_lost,
        if c.goals_met { "met" } else { "NOT met" }
    ));
    for why in &c.invalid_reasons {
        s.push_str(&format!("  INVALID: {why}\n"));
    }
    s.push_str("  per run (misses %, round-trip p99 µs):");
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
