//! The report as text for a terminal: the run's line, the seek table, the PES of each
//! track-following stretch, the loop's timing, safety and host, the link, and where the
//! files are (with what failed).

use monitor::report::LoopTiming;
use node_runtime::stats::LatencyStats;

use super::{outages, CommandsBrief, RunReport};

fn us(ns: u64) -> String {
    format!("{:.1} µs", ns as f64 / 1e3)
}

fn tails(p: &Option<LatencyStats>) -> String {
    match p {
        Some(p) => format!(
            "p50 {}  p99 {}  p99.9 {}  max {}",
            us(p.p50_ns),
            us(p.p99_ns),
            us(p.p999_ns),
            us(p.max_ns)
        ),
        None => "none recorded".into(),
    }
}

/// The report as text for a terminal: the run's line, the seek table, the PES of each
/// track-following stretch, the loop's timing, safety and host, the link, and where the
/// files are (with what failed).
pub fn render_text(r: &RunReport) -> String {
    let mut s = format!(
        "scenario `{}`: {} {} run, {} control, seed {}, {} samples ({:.3} s), Ts {} µs, Td {} µs, instance `{}`\n",
        r.scenario,
        r.clock,
        r.transport,
        r.mode,
        r.seed,
        r.samples,
        r.samples as f64 * r.ts_s,
        r.ts_s * 1e6,
        r.td_s * 1e6,
        r.instance
    );
    if r.position.is_measured() {
        s.push_str(
            "positions: measured (no truth): the board wrote no truth; settling, overshoot and PES are of the measured position y_meas as the host saw it (PES = y_meas − yr); the PZT stroke, the watchdog trips and the crash stops are the board's alone\n",
        );
    }
    push_seeks(&mut s, r);
    push_track_following(&mut s, r);
    if let Some(t) = &r.timing {
        push_timing(&mut s, t, r.ts_s);
    }
    push_safety_and_host(&mut s, r);
    push_endings(&mut s, r);
    s
}

/// The seek table (none without seeks).
fn push_seeks(s: &mut String, r: &RunReport) {
    if !r.seeks.is_empty() {
        if r.position.is_measured() {
            s.push_str("\nseeks, measured (no truth):");
        }
        s.push_str("\nseek        at (s)   length (µm)   settling ±5 % (ms)   overshoot (%)   PZT stroke (µm)\n");
        for (i, k) in r.seeks.iter().enumerate() {
            s.push_str(&format!(
                "{:<10} {:>7.3} {:>13.3} {:>20} {:>15.1} {:>17}\n",
                format!("#{}", i + 1),
                k.at_sample as f64 * r.ts_s,
                k.length_um,
                k.settling_time_ms
                    .map_or("not settled".into(), |v| format!("{v:.3}")),
                k.overshoot_pct,
                k.pzt_stroke_um.map_or("-".into(), |v| format!("{v:.3}")),
            ));
        }
    }
}

/// The PES of each track-following stretch (and without its outages, if any).
fn push_track_following(s: &mut String, r: &RunReport) {
    for t in &r.track_following {
        s.push_str(&format!(
            "\ntrack following {:.3}–{:.3} s: PES 3σ {:.1} nm (σ {:.1} nm, mean {:.1} nm){}\n",
            t.from_sample as f64 * r.ts_s,
            t.to_sample as f64 * r.ts_s,
            t.three_sigma_nm,
            t.sigma_nm,
            t.mean_nm,
            if r.position.is_measured() {
                ", measured (no truth)"
            } else {
                ""
            }
        ));
        if t.outages > 0 {
            if let Some(u) = t.untouched_three_sigma_nm {
                let n = t.to_sample.saturating_sub(t.from_sample);
                s.push_str(&format!(
                    "  without its {} outages (each and the 1 ms after it, {:.1} % of the stretch): PES 3σ {:.1} nm\n",
                    t.outages,
                    100.0 * t.untouched_excluded_samples as f64 / n.max(1) as f64,
                    u
                ));
            }
        }
    }
}

/// The loop's timing: ticks, misses, outages and the latency tails.
fn push_timing(s: &mut String, t: &LoopTiming, ts_s: f64) {
    s.push_str(&format!(
        "\ntiming: {} ticks, {} answered, {} missed ({:.3} %), {} skipped by the servo; longest outage {} ticks ({:.3} ms)\n",
        t.ticks,
        t.answered,
        t.missed,
        t.miss_pct,
        t.skipped,
        t.longest_miss_run,
        t.longest_miss_run as f64 * ts_s * 1e3
    ));
    s.push_str(&outages::text(t));
    // The latency tails, one line each (the plant's lateness only where it was measured).
    let lateness = t
        .lateness
        .is_some()
        .then_some(("  plant tick lateness (wake − deadline):   ", &t.lateness));
    let tails_rows = [
        Some(("  round trip (sample → command at plant): ", &t.round_trip)),
        lateness,
        Some(("  servo wake-up (sample → servo has it):  ", &t.servo_wake)),
        Some((
            "  servo compute:                          ",
            &t.servo_compute,
        )),
        Some((
            "  command return (servo send → plant):    ",
            &t.command_return,
        )),
    ];
    for (label, p) in tails_rows.into_iter().flatten() {
        s.push_str(&format!("{label}{}\n", tails(p)));
    }
}

/// The safety line, the host's verdict, the nodes' real-time knobs and the link.
fn push_safety_and_host(s: &mut String, r: &RunReport) {
    let g = &r.safety;
    let writes = g.writes_inhibited_pct.map_or(String::new(), |p| {
        format!(", inhibited writes on {p:.1} % of the track following")
    });
    let end = wire::safe_state_name(g.final_safe_state.0).unwrap_or("?");
    match (g.watchdog_trips, g.crash_stops) {
        (Some(trips), Some(stops)) => s.push_str(&format!(
            "safety: {} after {} missed commands; {trips} watchdog trips, {stops} crash stops, ends in {end}; the servo refused {} samples, saw {} plant restarts{writes}\n",
            g.safe_output, g.trip_after_misses, g.samples_refused, g.plant_restarts,
        )),
        _ => s.push_str(&format!(
            "safety, from the board's status: in a safe state for {} ticks, ends in {end} (its faults: the link's line); the servo refused {} samples, saw {} plant restarts{writes}\n",
            g.safe_state_ticks, g.samples_refused, g.plant_restarts,
        )),
    }
    if let Some(line) = g.commands.as_ref().and_then(CommandsBrief::line) {
        s.push_str(&format!("  commands: {line}\n"));
    }
    if let Some(d) = &r.doctor {
        s.push_str(&format!("host: {}\n", d.line()));
    }
    if let Some(rt) = &r.rt {
        for node in ["plant", "servo"] {
            if let Some(v) = rt.get(node) {
                s.push_str(&format!("  rt {node}: {}\n", rt_line(v)));
            }
        }
    }
    if let Some(l) = &r.link {
        s.push_str(&link_lines(l));
    }
}

/// Where the run's files are, the monitor's cost, and what failed.
fn push_endings(s: &mut String, r: &RunReport) {
    if let Some(d) = &r.run_dir {
        s.push_str(&format!("\nrun directory: {d}\n"));
    }
    if let Some(m) = &r.monitor {
        s.push_str(&format!(
            "monitor: {} (lost {} messages; {:.1} % of a core)\n",
            m.dir, m.lost, m.cpu_pct
        ));
    }
    if let Some(how) = &r.servo_failed {
        s.push_str(&format!(
            "servo: FAILED ({how}); the plant ran on in its safe state (servo_exit = keep-running)\n"
        ));
    }
    if let Some(how) = &r.link_failed {
        s.push_str(&format!(
            "link: FAULTED ({how}); the bridge's error counter passed its limit, the board took its safe state; this report covers the run up to the fault\n"
        ));
    }
    if let Some(how) = &r.monitor_failed {
        s.push_str(&format!(
            "monitor: FAILED ({how}); the loop ran on without it, its record is missing or partial\n"
        ));
    }
}

/// The link of a `[bridge]` run, from the bridge's summary.
fn link_lines(l: &serde_json::Value) -> String {
    let n = |v: &serde_json::Value| v.as_u64().map_or("?".to_string(), |x| x.to_string());
    let us = |v: &serde_json::Value| {
        v.as_u64()
            .map_or("?".to_string(), |x| format!("{:.1} µs", x as f64 / 1e3))
    };
    let t = &l["link_test"];
    let c = &l["counts"];
    let rt = &t["round_trip_ns"];
    let faults = l["faults"].as_array().map_or_else(
        || "no board faults".to_string(),
        |f| match f.len() {
            0 => "no board faults".to_string(),
            count => format!(
                "{count} board fault{}: {}",
                if count == 1 { "" } else { "s" },
                f.iter()
                    .take(8)
                    .map(|x| {
                        let what = x["code"]
                            .as_u64()
                            .and_then(|c| u16::try_from(c).ok())
                            .map_or("unknown", dsa_protocol::messages::fault_name);
                        format!("{what} at tick {}", n(&x["tick"]))
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        },
    );
    format!(
        "link: bridge → board {}, D = {}: link test {} pings, {} lost, round trip p50 {} p99.9 {} max {}; {}\n  \
         samples {}, lost {}, stale {}; commands {} forwarded, {} after the host-side deadline; \
         the board held {} ticks; {} datagrams refused; {}; outcome {}\n",
        l["board"].as_str().unwrap_or("?"),
        n(&l["delay_periods"]),
        n(&t["sent"]),
        n(&t["lost"]),
        us(&rt["p50_ns"]),
        us(&rt["p999_ns"]),
        us(&rt["max_ns"]),
        t["verdict"].as_str().unwrap_or("no verdict"),
        n(&c["samples"]),
        n(&c["lost_samples"]),
        n(&c["stale_samples"]),
        n(&c["commands_forwarded"]),
        n(&c["commands_late"]),
        n(&c["board_held"]),
        n(&c["refused_datagrams"]),
        faults,
        l["outcome"].as_str().unwrap_or("?"),
    )
}

fn rt_line(v: &serde_json::Value) -> String {
    let knob = |k: &str| -> String {
        match v.get(k) {
            Some(serde_json::Value::Object(o)) => {
                let state = o.get("state").and_then(|s| s.as_str()).unwrap_or("?");
                match (state, o.get("detail").and_then(|d| d.as_str())) {
                    ("applied", Some(d)) => d.to_string(),
                    ("refused", Some(d)) => format!("REFUSED ({d})"),
                    ("not_requested", _) => "off".into(),
                    (s, _) => s.to_string(),
                }
            }
            Some(serde_json::Value::String(s)) => s.clone(),
            _ => "?".into(),
        }
    };
    let mut line = format!(
        "cpu={} mlock={} fifo={} slack={}",
        knob("cpu"),
        knob("lock_memory"),
        knob("priority"),
        knob("timer_slack")
    );
    if let Some(t) = v.get("rt_throttle").and_then(|t| t.as_str()) {
        line.push_str(&format!(" rt-throttle={t}"));
    }
    line
}
