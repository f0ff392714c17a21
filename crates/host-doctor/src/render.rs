//! The doctor's report as text: the machine, the verdict in one loud line, the findings
//! as a table (name, observed, fix), then the probes' figures.

use node_runtime::fmt::fmt_ns;
use node_runtime::stats::LatencyStats;

use super::probes::{CauseTotals, Probes, SLEEP_AHEAD_NS};
use super::{DoctorReport, Severity, Verdict};

/// Width of the observed and fix columns, characters.
const COLUMN: usize = 46;

/// `text` in lines of at most `width` characters, broken at spaces (a longer word
/// stands alone on its line).
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split(' ').filter(|w| !w.is_empty()) {
        let len = line.chars().count();
        if len > 0 && len + 1 + word.chars().count() > width {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() || lines.is_empty() {
        lines.push(line);
    }
    lines
}

fn pad(s: &str, width: usize) -> String {
    let n = s.chars().count();
    format!("{s}{}", " ".repeat(width.saturating_sub(n)))
}

/// The verdict in one loud line, with the findings that decided it.
pub fn verdict_line(r: &DoctorReport) -> String {
    let loud = match r.verdict {
        Verdict::CanHold => "CAN HOLD 40 kHz",
        Verdict::Marginal => "MARGINAL",
        Verdict::CannotHold => "CANNOT HOLD 40 kHz",
    };
    // The findings of the worst severity, as `decide` took them.
    let worst = r.findings.iter().map(|f| f.severity).max();
    let names: Vec<&str> = r
        .findings
        .iter()
        .filter(|f| f.severity != Severity::Ok && Some(f.severity) == worst)
        .map(|f| f.name.as_str())
        .collect();
    if names.is_empty() {
        format!("==== {loud} ==== ({})", r.scope.as_str())
    } else {
        format!(
            "==== {loud} ==== ({}; decided by {})",
            r.scope.as_str(),
            names.join(", ")
        )
    }
}

fn tails(s: &LatencyStats) -> String {
    format!(
        "p50 {}  p99 {}  p99.9 {}  max {}",
        fmt_ns(s.p50_ns),
        fmt_ns(s.p99_ns),
        fmt_ns(s.p999_ns),
        fmt_ns(s.max_ns)
    )
}

fn cause(t: &CauseTotals) -> String {
    if t.gaps == 0 && t.total_ns == 0 {
        "-".into()
    } else {
        format!("{} ({})", t.gaps, fmt_ns(t.total_ns))
    }
}

fn probes_text(p: &Probes) -> String {
    let g = &p.gaps;
    let mut s = format!(
        "\npauses of a spinning thread (> {}, {} s, every CPU at once)\n  {:<4} {:>6} {:>11} {:>11}  {:<16} {:<16} {:<16} {}\n",
        fmt_ns(g.threshold_ns),
        g.seconds,
        "cpu",
        "pauses",
        "total",
        "longest",
        "other task",
        "hypervisor",
        "kernel/exits",
        "/proc/stat steal"
    );
    for c in &g.cpus {
        s.push_str(&format!(
            "  {:<4} {:>6} {:>11} {:>11}  {:<16} {:<16} {:<16} {}{}\n",
            c.cpu,
            c.gaps,
            fmt_ns(c.total_gap_ns),
            fmt_ns(c.longest_gap_ns),
            cause(&c.neighbour),
            cause(&c.hypervisor),
            cause(&c.kernel),
            fmt_ns(c.proc_stat_steal_ns),
            if c.pinned { "" } else { " (not pinned)" }
        ));
    }
    s.push_str(&format!(
        "timer sleep to {} ahead, cpu {}, {} sleeps: late by {}\n",
        fmt_ns(SLEEP_AHEAD_NS),
        p.timer_sleep.cpu,
        p.timer_sleep.stats.count,
        tails(&p.timer_sleep.stats)
    ));
    s.push_str(&format!(
        "clock_nanosleep on a past target, cpu {}, {} calls: takes {} (the pacer never makes this call)\n",
        p.past_target_sleep.cpu,
        p.past_target_sleep.stats.count,
        tails(&p.past_target_sleep.stats)
    ));
    let f = &p.floor;
    s.push_str(&format!(
        "timer floor (the plant's pacer, no IPC), {} s on cpu {}{}, {} ticks: late by > Td ({}) {:.4} %, by > a period {:.4} %\n  lateness {}\n",
        f.seconds,
        f.cpu,
        if f.pinned { "" } else { " (not pinned)" },
        f.ticks,
        fmt_ns(f.td_ns),
        f.late_td_pct,
        f.late_period_pct,
        tails(&f.lateness)
    ));
    s
}

/// The whole report as text.
pub fn render(r: &DoctorReport) -> String {
    let mut s = format!("machine: {}\n{}\n", r.machine, verdict_line(r));
    for reason in &r.reasons {
        s.push_str(&format!("  - {reason}\n"));
    }
    let name_w = r
        .findings
        .iter()
        .map(|f| f.name.chars().count())
        .max()
        .unwrap_or(4)
        .max(4);
    s.push_str(&format!(
        "\n{}  {:<8}  {}  fix\n",
        pad("name", name_w),
        "severity",
        pad("observed", COLUMN)
    ));
    for f in &r.findings {
        let obs = wrap(&f.observed, COLUMN);
        let fix = if f.fix.is_empty() {
            vec!["-".to_string()]
        } else {
            wrap(&f.fix, COLUMN)
        };
        for i in 0..obs.len().max(fix.len()) {
            let (name, sev) = if i == 0 {
                (f.name.as_str(), f.severity.as_str())
            } else {
                ("", "")
            };
            let line = format!(
                "{}  {:<8}  {}  {}",
                pad(name, name_w),
                sev,
                pad(obs.get(i).map_or("", String::as_str), COLUMN),
                fix.get(i).map_or("", String::as_str)
            );
            s.push_str(line.trim_end());
            s.push('\n');
        }
    }
    if let Some(p) = &r.probes {
        s.push_str(&probes_text(p));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_wraps_at_spaces_within_the_column() {
        assert_eq!(wrap("a bb ccc dddd", 6), vec!["a bb", "ccc", "dddd"]);
        assert_eq!(wrap("", 6), vec![""]);
        assert_eq!(wrap("toolongword x", 4), vec!["toolongword", "x"]);
    }
}
