//! Probe (development): spin-up estimates, Table I and PES of the adaptive controller on
//! a few drives.
use std::path::Path;

use lab::inproc::{ClosedLoop, Trace};
use lab::paper::{reproduce, PaperSetup};
use plant_node::family::{EachResonance, Variation};
use plant_node::DriveConfig;
use servo_node::ControllerConfig;

fn main() -> anyhow::Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let file = std::env::args()
        .nth(1)
        .unwrap_or("crates/servo-node/controllers/adaptive.toml".into());
    let ctrl = ControllerConfig::load(&root.join(file))?;
    let corners: [([f64; 3], [f64; 3]); 6] = [
        ([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]),
        ([-6.0, 6.0, -6.0], [0.5, 0.5, 0.5]),
        ([6.0, -6.0, 6.0], [2.0, 2.0, 2.0]),
        ([3.0, 3.0, -3.0], [0.5, 2.0, 0.5]),
        ([-6.0, -6.0, 6.0], [0.5, 0.5, 2.0]),
        ([6.0, 6.0, 6.0], [0.5, 0.5, 0.5]),
    ];
    for (shift, damp) in corners {
        let mut each = EachResonance {
            len: 3,
            ..EachResonance::default()
        };
        each.shift_pct[..3].copy_from_slice(&shift);
        each.damping_factor[..3].copy_from_slice(&damp);
        let v = Variation {
            each,
            ..Variation::default()
        };
        let drive = v.apply(&DriveConfig::default())?;
        // Open loop: white noise only.
        {
            let mut quiet = drive.clone().without_disturbances();
            if std::env::var("NOADC").is_ok() {
                quiet.sensor.adc_step_nm = 0.0;
            }
            let mut d = plant_node::Drive::new(&quiet, 1)?;
            let mut a = servo_node::adaptive::AdaptiveNotches::new(&ctrl).unwrap();
            let mut nv = servo_node::notch::NotchCascade::new(
                &[],
                25e-6,
                servo_node::NotchDiscretization::TustinPrewarped,
            );
            let mut np = nv;
            for _ in 0..ctrl.adaptive.id_samples(25e-6) {
                let s = d.sample();
                a.observe(s.y_meas_um, &mut nv, &mut np);
                let w = a.excitation();
                d.step(w[0], w[1]);
                a.sent(w[0], w[1]);
            }
            let est: Vec<String> = a
                .estimates()
                .map(|e| {
                    format!(
                        "{:?}",
                        e.fit.map(|(f, z)| (f.round(), (z * 1e4).round() / 1e4))
                    )
                })
                .collect();
            println!("  open loop {est:?}");
        }
        // Quiet spin-up estimates.
        let mut cl = ClosedLoop::new(&drive.clone().without_disturbances(), &ctrl, 1)?;
        let n = ctrl.adaptive.spin_up_samples(cl.ts_s());
        let mut t = Trace::default();
        cl.run_into(n, &mut t);
        let est: Vec<String> = cl
            .servo()
            .controller()
            .adaptive()
            .map(|a| {
                a.estimates()
                    .map(|e| {
                        format!(
                            "{:?}",
                            (
                                e.fit.map(|(f, z)| (f.round(), (z * 1e4).round() / 1e4)),
                                e.estimate.is_some(),
                                e.notch_hz.map(|f| f.round())
                            )
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        let truth: Vec<String> = drive
            .vcm
            .resonances
            .iter()
            .chain(&drive.pzt.resonances)
            .map(|r| format!("({:.0}, {:.4})", r.freq_hz, r.damping))
            .collect();
        let last: Vec<f64> = t.pes_um(0)[n - 40..]
            .iter()
            .map(|v| (v * 1e4).round() / 10.0)
            .collect();
        println!("drive {shift:?} {damp:?}: truth {truth:?}\n  est {est:?}\n  last 40 samples (nm) max {:.1}", last.iter().fold(0.0f64, |m, v| m.max(v.abs())));
        let r = reproduce(&PaperSetup {
            drive,
            controller: ctrl.clone(),
            ..PaperSetup::default()
        })?;
        let seeks: Vec<String> = r
            .seek
            .iter()
            .map(|s| format!("{:?}/{:?}", s.proposed_ms, s.conventional_ms))
            .collect();
        println!(
            "  PES dual {:.1} vcm {:.1}; Table I prop/conv {seeks:?}",
            r.track_following.pes_3sigma_dual_nm, r.track_following.pes_3sigma_vcm_only_nm
        );
    }
    Ok(())
}
