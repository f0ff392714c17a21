//! The tracking figures as text, for a terminal.

use std::io::{self, Write};
use std::time::SystemTime;

use super::Tracking;

/// The tracking figures as text lines, for a terminal.
pub fn tracking_text(t: &Tracking) -> String {
    let mut s = String::new();
    if t.position.is_measured() {
        s.push_str(
            "positions: measured (no truth): the plant side wrote no truth; settling, overshoot and PES are of the measured position y_meas (PES = y_meas - yr), and the PZT stroke is the board's alone\n",
        );
    }
    let ms =
        |v: Option<f64>| v.map_or_else(|| "never".to_string(), |x| format!("{:.3} ms", x * 1e3));
    for k in &t.seeks {
        match &k.paper_band {
            Some(m) => s.push_str(&format!(
                "seek {} at sample {}: {:+.3} um ({}), settling {} (+-5 %), {} (+-{:.0} nm), overshoot {:.1} %, PZT stroke {}\n",
                k.index,
                k.effective_seq,
                m.length_um,
                k.mode,
                ms(m.settling_time_s),
                ms(k.settling_time_track_window_s),
                k.track_window_half_width_um * 1e3,
                m.overshoot_pct,
                m.pzt_stroke_um.map_or_else(|| "-".to_string(), |p| format!("{p:.3} um")),
            )),
            None => s.push_str(&format!(
                "seek {} at sample {}: {}\n",
                k.index,
                k.effective_seq,
                k.note.as_deref().unwrap_or("no metrics")
            )),
        }
    }
    for r in &t.unapplied_seek_requests {
        s.push_str(&format!(
            "seek request {} to {} um (at_seq {}) never took effect in the trace\n",
            r.request_id, r.yr_um, r.at_seq
        ));
    }
    for st in &t.track_following {
        match &st.pes {
            Some(p) => {
                s.push_str(&format!(
                    "track following {}..{} ({}): PES mean {:.1} nm, 3sigma {:.1} nm",
                    st.from_seq, st.to_seq, st.mode, p.mean_nm, p.three_sigma_nm
                ));
                if let Some(r) = &st.runout {
                    s.push_str(&format!(
                        ", RPE p-p {:.1} nm, NRPE 3sigma {:.1} nm",
                        r.rpe_peak_to_peak_nm, r.nrpe_three_sigma_nm
                    ));
                }
                s.push('\n');
            }
            None => s.push_str(&format!(
                "track following {}..{}: {}\n",
                st.from_seq,
                st.to_seq,
                st.note.as_deref().unwrap_or("no samples")
            )),
        }
    }
    s
}

/// Writes `text` to `w` (a helper for the binary's stdout).
///
/// # Errors
/// What `w` returns.
pub fn print_to(w: &mut impl Write, text: &str) -> io::Result<()> {
    w.write_all(text.as_bytes())
}

/// The current wall-clock time, ISO 8601 UTC.
pub fn now_iso() -> String {
    crate::hlog::iso8601_utc(SystemTime::now())
}
