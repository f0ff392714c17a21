//! The decoupled law's loops (crossover, margins, sensitivity peak, hand-off), on its
//! nominal design and measured by sine injection on the default drive, then its Table I
//! seeks and its track-following PES beside the paper's controller. An optional argument
//! is a controller file (default: `crates/servo-node/controllers/decoupled.toml`'s
//! values, the defaults).
//!
//! ```sh
//! cargo run --release -p lab --example decoupled_loops [CONTROLLER.toml]
//! ```

use lab::decoupled::{grid, measure, nominal, render};
use lab::paper::{run_seek, run_track_following, PaperSetup, TABLE1_LENGTHS_UM};
use monitor::pes_stats;
use plant_node::DriveConfig;
use servo_node::{ControllerConfig, Mode};

fn main() -> anyhow::Result<()> {
    let ctrl = match std::env::args().nth(1) {
        Some(p) => ControllerConfig::load(std::path::Path::new(&p))?,
        None => ControllerConfig::default(),
    };
    let drive = DriveConfig::default();
    let freqs = grid(drive.timing.ts_s);
    print!(
        "{}",
        render("nominal design (the model exact)", &nominal(&ctrl, &freqs)?)
    );
    let quiet = drive.clone().without_disturbances();
    print!(
        "{}",
        render(
            "measured on the default drive (sine injection)",
            &measure(&quiet, &ctrl, &freqs)?
        )
    );
    let setup = PaperSetup {
        controller: ctrl,
        ..PaperSetup::default()
    };
    println!("Table I, settling into ±5 % (ms) / overshoot (%) / PZT stroke (µm)");
    for &len in &TABLE1_LENGTHS_UM {
        let (_, m) = run_seek(&setup, Mode::Decoupled, true, len)?;
        println!(
            "{len:>5} µm  {:>7}  {:>6.1}  {:.3}",
            m.settling_time_s
                .map_or("never".into(), |s| format!("{:.3}", s * 1e3)),
            m.overshoot_pct,
            m.pzt_stroke_um.unwrap_or(0.0)
        );
    }
    for mode in [Mode::Decoupled, Mode::Proposed, Mode::VcmOnly] {
        let t = run_track_following(&setup, mode)?;
        let s = pes_stats(&t.pes_um(0))?;
        let stroke = t.yp_um.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        println!(
            "track following {mode}: PES 3σ {:.1} nm, PZT stroke {stroke:.3} µm",
            s.three_sigma * 1e3
        );
    }
    Ok(())
}
