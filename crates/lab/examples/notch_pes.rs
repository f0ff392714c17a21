//! Track-following PES 3σ against a resonance shift, for the paper's notches and the
//! split ones (`controllers/robust-notch.toml`): 2 s of `launch paper`'s track following
//! with the runout on each member of `drives/family-shift.toml`. A settled 5 ms seek does
//! not prove a stable loop; this does.
//!
//! ```sh
//! cargo run --release -p lab --example notch_pes
//! ```

use std::path::Path;

use lab::paper::{reproduce, PaperSetup};
use plant_node::family::DriveFamily;
use servo_node::ControllerConfig;

fn main() -> anyhow::Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let family = DriveFamily::load(&root.join("crates/plant-node/drives/family-shift.toml"))?;
    let robust =
        ControllerConfig::load(&root.join("crates/servo-node/controllers/robust-notch.toml"))?;
    println!("track following, PES 3σ (nm): VCM only / dual stage");
    println!("shift (%)    paper's notches      split notches");
    for m in family.members()? {
        let mut cells = Vec::new();
        for controller in [ControllerConfig::default(), robust.clone()] {
            let r = reproduce(&PaperSetup {
                drive: m.drive.clone(),
                controller,
                ..PaperSetup::default()
            })?;
            let t = &r.track_following;
            cells.push(format!(
                "{:>8.1} / {:>8.1}",
                t.pes_3sigma_vcm_only_nm, t.pes_3sigma_dual_nm
            ));
        }
        println!(
            "{:>9}  {}  {}",
            m.variation.vcm_resonance_shift_pct, cells[0], cells[1]
        );
    }
    Ok(())
}
