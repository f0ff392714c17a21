//! The text report's outages: the longest ones with what the drive did, which side was
//! late and where its time went, the count by cause, and each node's time over the run.

use monitor::report::LoopTiming;

/// At most this many outages (the longest) are listed in the text report (all are in
/// `report.json`).
pub const OUTAGES_LISTED: usize = 10;

/// Which side was late over an outage, and where its time went, in words.
fn outage_why(o: &monitor::report::Outage) -> String {
    use monitor::report::LateSide;
    let late = match o.late_side {
        LateSide::Plant | LateSide::Both => {
            format!(
                "{} ({:.2} ms)",
                o.late_side.describe(),
                o.plant_late_max_us / 1e3
            )
        }
        LateSide::Servo => match o.servo_silent_us {
            Some(r) => format!("{} for {:.2} ms", o.late_side.describe(), r / 1e3),
            None => format!("{} again", o.late_side.describe()),
        },
        LateSide::Neither => o.late_side.describe().to_string(),
    };
    match &o.host {
        Some(h) => format!(
            "{late}: {} (in {:.1} ms: {:.2} ms run delay, {} preemptions)",
            h.cause.describe(),
            h.window_ms,
            h.run_delay_ms,
            h.involuntary
        ),
        None => late,
    }
}

/// The outages counted by cause (only where the host was sampled): one line.
fn outage_causes(outages: &[monitor::report::Outage]) -> String {
    use monitor::report::OutageCause;
    let causes = [
        OutageCause::Preempted,
        OutageCause::NotScheduled,
        OutageCause::Slept,
    ];
    let parts: Vec<String> = causes
        .iter()
        .filter_map(|&c| {
            let of: Vec<_> = outages
                .iter()
                .filter(|o| o.host.is_some_and(|h| h.cause == c))
                .collect();
            (!of.is_empty()).then(|| {
                format!(
                    "{} {} ({:.2} ms)",
                    of.len(),
                    c.describe(),
                    of.iter().map(|o| o.duration_ms).sum::<f64>()
                )
            })
        })
        .collect();
    if parts.is_empty() {
        return String::new();
    }
    let unsampled = outages.iter().filter(|o| o.host.is_none()).count();
    format!(
        "  the late node of each outage was {}{}\n",
        parts.join(", "),
        if unsampled > 0 {
            format!("; {unsampled} outside the host samples")
        } else {
            String::new()
        }
    )
}

/// The outage lines of the text report of a run's timing `t` (empty without outages and
/// host samples).
pub(super) fn text(t: &LoopTiming) -> String {
    let mut s = String::new();
    if !t.outages.is_empty() {
        // The longest ones, in time order; every one is in report.json.
        let mut longest: Vec<&monitor::report::Outage> = t.outages.iter().collect();
        longest.sort_by(|a, b| b.ticks.cmp(&a.ticks).then(a.from_seq.cmp(&b.from_seq)));
        longest.truncate(OUTAGES_LISTED);
        longest.sort_by_key(|o| o.from_seq);
        s.push_str(&format!(
            "  {} outages of {} ticks or more{}:\n",
            t.outages.len(),
            monitor::report::OUTAGE_MIN_TICKS,
            if t.outages.len() > OUTAGES_LISTED {
                format!(" (the {OUTAGES_LISTED} longest here, every one in report.json)")
            } else {
                String::new()
            }
        ));
        for o in longest {
            let safe = match o.safe_from_seq {
                Some(k) => format!(
                    "{} from its tick {}",
                    wire::safe_state_name(o.safe_state.0).unwrap_or("?"),
                    k - o.from_seq + 1
                ),
                None => "held the last command".into(),
            };
            s.push_str(&format!(
                "    at {:.4} s: {} ticks ({:.3} ms), {safe}, peak |PES| {:.3} µm; {}\n",
                o.at_s,
                o.ticks,
                o.duration_ms,
                o.peak_abs_pes_um,
                outage_why(o)
            ));
        }
        s.push_str(&outage_causes(&t.outages));
    }
    if let Some(h) = &t.host {
        let node = |n: &monitor::report::NodeTime| {
            format!(
                "{:.1} ms waiting for its CPU ({} preemptions), {:.1} ms lost{}",
                n.run_delay_ms,
                n.involuntary,
                n.lost_ms,
                if n.voluntary > 0 {
                    format!(" or asleep ({} sleeps)", n.voluntary)
                } else {
                    String::new()
                }
            )
        };
        s.push_str(&format!(
            "  host over {:.0} ms: servo {}; plant {}; steal {:.0} ms (/proc/stat, 10 ms ticks)\n",
            h.wall_ms,
            node(&h.servo),
            node(&h.plant),
            h.steal_ms
        ));
    }
    s
}
