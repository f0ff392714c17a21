//! The tables `launch delay` prints.

use std::fmt::Write;

use super::loopgain::Margins;
use super::{DelayReport, SeekOutcome, Thresholds, MARGINAL_PHASE_MARGIN_DEG};

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or_else(|| "-".to_string(), |x| format!("{x:.prec$}"))
}

/// "fc PM GM" of one loop, or "unstable".
fn loop_cells(m: &Margins, gm: bool) -> String {
    if !m.stable {
        let w = if gm { 19 } else { 12 };
        return format!("{:>w$}", "unstable");
    }
    let mut s = format!(
        "{:>6} {:>5}",
        opt(m.crossover_hz, 0),
        opt(m.phase_margin_deg, 1)
    );
    if gm {
        s.push_str(&format!(" {:>6}", opt(m.gain_margin_db, 1)));
    }
    s
}

fn seek_cell(o: &SeekOutcome) -> String {
    match o {
        SeekOutcome::Settled { ms } => format!("{ms:.3}"),
        SeekOutcome::DoesNotSettle => "no-settle".to_string(),
        SeekOutcome::Unstable => "unstable".to_string(),
    }
}

fn threshold_line(who: &str, t: &Thresholds, max_d: u32) -> String {
    let at = |d: Option<u32>| {
        d.map_or_else(
            || format!("not for D <= {max_d}"),
            |d| format!("from D = {d}"),
        )
    };
    format!(
        "PZT loop, controller {who}: phase margin below {MARGINAL_PHASE_MARGIN_DEG:.0}° {}; below 0 (unstable) {}\n",
        at(t.pzt_below_30_deg),
        at(t.pzt_unstable)
    )
}

/// Renders the report as text.
pub fn render_text(r: &DelayReport) -> String {
    let mut s = String::new();
    let max_d = r.rows.last().map_or(0, |row| row.delay_periods);
    s.push_str(
        "Loops measured by sine injection at the actuator's command (quiet drive; γ fixed):\n\
         crossover fc [Hz], phase margin PM [°], gain margin GM [dB]\n",
    );
    s.push_str(&format!(
        "{:>2} | {:^19} | {:^19} | {:^12} | {:^12}\n",
        "D", "PZT told D", "PZT not told", "VCM told D", "VCM not told"
    ));
    s.push_str(&format!(
        "{:>2} | {:>6} {:>5} {:>6} | {:>6} {:>5} {:>6} | {:>6} {:>5} | {:>6} {:>5}\n",
        "", "fc", "PM", "GM", "fc", "PM", "GM", "fc", "PM", "fc", "PM"
    ));
    for row in &r.rows {
        s.push_str(&format!(
            "{:>2} | {} | {} | {} | {}\n",
            row.delay_periods,
            loop_cells(&row.pzt.told, true),
            loop_cells(&row.pzt.not_told, true),
            loop_cells(&row.vcm.told, false),
            loop_cells(&row.vcm.not_told, false),
        ));
    }
    s.push('\n');
    s.push_str(&threshold_line("told D", &r.told, max_d));
    s.push_str(&threshold_line("not told D", &r.not_told, max_d));

    s.push_str(
        "\nController told D, proposed control: track following with every disturbance on\n\
         (PES 3σ [nm]) and Table I seeks (settling into ±5 % [ms], from the request)\n",
    );
    let _ = write!(s, "{:>2} | {:>7} |", "D", "PES 3σ");
    for len in &r.seek_lengths_um {
        let _ = write!(s, " {:>9}", format!("{len} µm"));
    }
    s.push('\n');
    for row in &r.rows {
        let _ = write!(
            s,
            "{:>2} | {:>7} |",
            row.delay_periods,
            opt(row.pes_3sigma_nm, 1)
        );
        for o in &row.seeks {
            let _ = write!(s, " {:>9}", seek_cell(o));
        }
        s.push('\n');
    }
    let f = &r.measurement.freqs_hz;
    let _ = writeln!(
        s,
        "\nGrid: {} frequencies, {:.0}–{:.0} Hz; injection {} V (PZT), {} V (VCM); {} samples of transient, {} in the window.",
        f.len(),
        f.first().copied().unwrap_or(0.0),
        f.last().copied().unwrap_or(0.0),
        r.measurement.pzt.amplitude_v,
        r.measurement.vcm.amplitude_v,
        r.measurement.pzt.settle_samples,
        r.measurement.pzt.window_samples,
    );
    s
}
