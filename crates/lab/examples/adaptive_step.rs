//! The adaptive notches after a step change of one resonance while the head follows the
//! track: the default drive with its runout, `controllers/adaptive.toml` after its spin-up
//! and 0.5 s of track following; then the drive is replaced by one whose resonance has
//! moved (the in-process loop's plant restart: the new drive starts at rest, the head on
//! the track, the controller keeps its notches and resynchronises its estimator). Prints,
//! per step: when the controller noticed (its detector started a new identification),
//! when the new notches were placed, and when the PES 3σ over 50 ms windows came back
//! within 20 % of its value before the step.
//!
//! ```sh
//! cargo run --release -p lab --example adaptive_step
//! ```

use std::path::Path;

use lab::inproc::ClosedLoop;
use plant_node::family::{EachResonance, Variation};
use plant_node::DriveConfig;
use servo_node::ControllerConfig;

/// 50 ms windows of 2000 samples (a 3σ over 10 ms of runout scatters by ±10 %).
const WINDOW: usize = 2000;

fn three_sigma_nm(pes_um: &[f64]) -> f64 {
    let n = pes_um.len() as f64;
    let mean = pes_um.iter().sum::<f64>() / n;
    let var = pes_um.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    3.0 * var.sqrt() * 1e3
}

fn main() -> anyhow::Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let ctrl = ControllerConfig::load(&root.join("crates/servo-node/controllers/adaptive.toml"))?;
    let ts = ctrl.timing.ts_s;
    println!(
        "step of one resonance while following the track (runout on); times from the step, ms"
    );
    println!("resonance       step   noticed   notches placed   PES back within 20 %   PES 3σ before / after (nm)   notch (Hz)");
    for (slot, name, shift) in [
        (1usize, "PZT 6.8 kHz", -3.0),
        (1, "PZT 6.8 kHz", 3.0),
        (2, "PZT 8.8 kHz", -4.0),
        (0, "VCM 4.2 kHz", 4.0),
        (0, "VCM 4.2 kHz", -2.0),
    ] {
        let mut cl = ClosedLoop::new(&DriveConfig::default(), &ctrl, 1)?;
        let before_n = ctrl.adaptive.spin_up_samples(ts) + (0.5 / ts) as usize;
        let mut pes = Vec::new();
        for _ in 0..before_n {
            let r = cl.step();
            pes.push(r.sample.y_meas_um);
        }
        let before = three_sigma_nm(&pes[pes.len() - 8000..]);
        if std::env::var("DEBUG").is_ok() {
            let a = cl.adaptive().unwrap();
            let d: Vec<String> = a
                .estimates()
                .map(|e| format!("{:.1} nm", e.detector_nm))
                .collect();
            println!(
                "  before the step: {} re-identifications, detectors {d:?}",
                a.reidentifications()
            );
        }
        let mut each = EachResonance {
            len: 3,
            ..EachResonance::default()
        };
        each.shift_pct[slot] = shift;
        let moved = Variation {
            each,
            ..Variation::default()
        }
        .apply(&DriveConfig::default())?;
        cl.restart_plant(&moved, 2, 2)?;
        let adaptive = |cl: &ClosedLoop| {
            let a = cl.adaptive().expect("adaptive.toml enables it");
            (a.reidentifications(), a.identifying())
        };
        let (mut noticed, mut placed) = (None, None);
        let mut after = Vec::new();
        let total = (1.5 / ts) as usize;
        for k in 0..total {
            let r = cl.step();
            after.push(r.sample.y_meas_um);
            let (n, identifying) = adaptive(&cl);
            if noticed.is_none() && n > 0 {
                noticed = Some(k);
            }
            if noticed.is_some() && placed.is_none() && !identifying {
                placed = Some(k);
            }
        }
        // The first window after which every window stays within 10 % of `before`.
        let windows: Vec<f64> = after.chunks(WINDOW).map(three_sigma_nm).collect();
        let back = (0..windows.len())
            .find(|&i| windows[i..].iter().all(|w| *w <= 1.2 * before))
            .map(|i| (i + 1) * WINDOW);
        let ms = |k: Option<usize>| {
            k.map_or_else(
                || "never".to_owned(),
                |k| format!("{:.1}", k as f64 * ts * 1e3),
            )
        };
        let tail = three_sigma_nm(&after[after.len() - 8000..]);
        let notch = cl
            .adaptive()
            .and_then(|a| a.estimates().nth(slot))
            .and_then(|e| e.notch_hz)
            .map_or_else(|| "file's".to_owned(), |f| format!("{f:.0}"));
        println!(
            "{name:<12} {shift:+5.1} %  {:>8}  {:>15}  {:>21}  {:>12.1} / {:<12.1}  {notch} (true {:.0})",
            ms(noticed),
            ms(placed),
            ms(back),
            before,
            tail,
            [4200.0, 6800.0, 8800.0][slot] * (1.0 + shift / 100.0)
        );
    }
    Ok(())
}
