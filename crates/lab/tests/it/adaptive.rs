//! The adaptive notches (`controllers/adaptive.toml`) on the emulated drive: the spin-up
//! finds each resonance where it is, the seeks are then the tuned schedule's, and a
//! resonance that steps while the head follows the track is found again.

use std::path::Path;

use lab::inproc::{ClosedLoop, TickFault, Trace};
use lab::paper::{PaperSetup, TABLE1_LENGTHS_UM};
use plant_node::family::{EachResonance, Variation};
use plant_node::DriveConfig;
use servo_node::{ControllerConfig, Mode};

fn controller(name: &str) -> ControllerConfig {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../crates/servo-node/controllers");
    ControllerConfig::load(&p.join(name)).unwrap()
}

/// The default drive with each of its three resonances moved and damped on its own.
fn drive(shift_pct: [f64; 3], damping: [f64; 3]) -> DriveConfig {
    let mut each = EachResonance {
        len: 3,
        ..EachResonance::default()
    };
    each.shift_pct[..3].copy_from_slice(&shift_pct);
    each.damping_factor[..3].copy_from_slice(&damping);
    Variation {
        each,
        ..Variation::default()
    }
    .apply(&DriveConfig::default())
    .unwrap()
}

fn resonances(d: &DriveConfig) -> Vec<f64> {
    d.vcm
        .resonances
        .iter()
        .chain(&d.pzt.resonances)
        .map(|r| r.freq_hz)
        .collect()
}

/// The notches after the spin-up, Hz (None: still the file's).
fn notches_after_spin_up(drive: &DriveConfig, ctrl: &ControllerConfig) -> Vec<Option<f64>> {
    let mut cl = ClosedLoop::new(drive, ctrl, 1).unwrap();
    let mut t = Trace::default();
    cl.run_into(ctrl.adaptive.spin_up_samples(cl.ts_s()), &mut t);
    let a = cl.adaptive().unwrap();
    a.estimates().map(|e| e.notch_hz).collect()
}

#[test]
fn the_spin_up_places_each_notch_on_its_resonance() {
    // On the quiet drive of the seeks, and with the runout of track following; the
    // nominal drive and two corners of the independent family (±6 %, damping ×0.5 and
    // ×2). Measured with the prefilter's damping floor (`PREFILTER_ZETA_MIN`): on the
    // quiet drive every notch lands within 0.011 % of its resonance, with the runout
    // within 0.23 % (the VCM mode moved +6 % with damping ×2; the runout's 4 kHz NRRO
    // band lies in the VCM's identification band). The bounds, 0.05 % and 0.5 %, are a
    // half of what the paper's narrow notch tolerates in track following (unstable from
    // −1 %) or better. Before the floor the runout pulled the VCM's notch 1.31 % off.
    let ctrl = controller("adaptive.toml");
    each_notch_on_its_resonance(|run| notches_after_spin_up(run, &ctrl));
}

/// Runs `spin_up` (the notches it placed, Hz; None: not placed) on the nominal drive and
/// two corners of the independent family (±6 %, damping ×0.5 and ×2), each quiet and with
/// the runout, and holds every notch within 0.05 % (quiet) or 0.5 % of its resonance.
fn each_notch_on_its_resonance(spin_up: impl Fn(&DriveConfig) -> Vec<Option<f64>>) {
    for d in [
        drive([0.0; 3], [1.0; 3]),
        drive([-6.0, 6.0, -6.0], [0.5; 3]),
        drive([6.0, -6.0, 6.0], [2.0; 3]),
    ] {
        for with_runout in [false, true] {
            let run = if with_runout {
                d.clone()
            } else {
                d.clone().without_disturbances()
            };
            let placed = spin_up(&run);
            assert_eq!(
                placed.len(),
                resonances(&d).len(),
                "one notch per resonance"
            );
            for (notch, truth) in placed.iter().zip(resonances(&d)) {
                let n = notch.unwrap_or_else(|| panic!("{truth} Hz: not identified"));
                let bound = if with_runout { 5e-3 } else { 5e-4 };
                assert!(
                    (n / truth - 1.0).abs() < bound,
                    "runout {with_runout}: notch {n} Hz, resonance {truth} Hz"
                );
            }
        }
    }
}

/// The misses of a loaded real-time host over a spin-up, at tick `k`: about 1 % of the
/// commands late (the drive holds the previous one), about 0.5 % of the samples unseen
/// (the servo coasts over them), a 3-tick outage every 50 ms (under the watchdog's 4)
/// and a 60-tick one at 0.3 s (the watchdog coasts, the servo resynchronises), as
/// `launch` measured on the 2-core VM (0.43 % missed, outages to 164 ticks).
fn loaded_host(k: u64) -> TickFault {
    // A fixed hash of k: the same pattern on every host.
    let h = k.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 54; // 0..1024
    if (12_000..12_060).contains(&k) || k % 2000 < 3 {
        TickFault::ServoSilent
    } else if h < 10 {
        TickFault::CommandLate
    } else if h < 15 {
        TickFault::ServoSilent
    } else {
        TickFault::None
    }
}

#[test]
fn the_spin_up_places_each_notch_on_its_resonance_through_a_loaded_hosts_misses() {
    // The drive tells the servo which ticks held its command (FLAG_HELD) and the servo
    // knows the samples it never saw: the identification fits on the commands that
    // acted, and stops over an outage. The same bounds as on a host that misses nothing.
    // Measured: within 0.030 % on the quiet drive and 0.28 % with the runout (no misses:
    // 0.011 % and 0.23 %). Before (unseen samples skipped, every command taken as sent)
    // every notch was 0.2–0.57 % high, on both drives; advancing over the unseen samples
    // without the stop over a gap left the quiet +6 % drive's 9.3 kHz notch 0.051 % off
    // (docs/results.md, "Through a loaded host's misses").
    let ctrl = controller("adaptive.toml");
    each_notch_on_its_resonance(|run| {
        let mut cl = ClosedLoop::new(run, &ctrl, 1).unwrap();
        let n = ctrl.adaptive.spin_up_samples(cl.ts_s()) as u64;
        for k in 0..n {
            cl.step_faulted(false, loaded_host(k));
        }
        let c = cl.plant().counts();
        assert!(c.missed > 400 && c.watchdog_trips == 1, "{c:?}");
        cl.adaptive()
            .unwrap()
            .estimates()
            .map(|e| e.notch_hz)
            .collect()
    });
}

#[test]
fn after_its_spin_up_it_seeks_as_fast_as_the_tuned_schedule() {
    // Within one sample of controllers/tuned.toml on the nominal drive at Table I's
    // lengths, on the nominal drive and on a drive whose resonances moved on their own
    // (where tuned.toml's narrow notches miss them).
    let (adaptive, tuned) = (controller("adaptive.toml"), controller("tuned.toml"));
    let nominal = DriveConfig::default();
    let moved = drive([4.0, -5.0, 3.0], [0.6, 1.5, 0.8]);
    for &length_um in &TABLE1_LENGTHS_UM {
        let reference = lab::paper::run_seek(
            &PaperSetup {
                controller: tuned.clone(),
                ..PaperSetup::default()
            },
            Mode::Proposed,
            true,
            length_um,
        )
        .unwrap()
        .1
        .settling_time_s
        .unwrap();
        for d in [&nominal, &moved] {
            let (_, m) = lab::paper::run_seek(
                &PaperSetup {
                    drive: d.clone(),
                    controller: adaptive.clone(),
                    ..PaperSetup::default()
                },
                Mode::Proposed,
                true,
                length_um,
            )
            .unwrap();
            let t = m.settling_time_s.expect("settles");
            // One sample, and rounding.
            assert!(
                t <= reference + 25e-6 + 1e-9,
                "{length_um} µm: {t} s vs tuned {reference} s"
            );
        }
    }
}

#[test]
fn a_resonance_that_steps_while_following_the_track_is_found_again() {
    // The nominal drive with its runout; after the spin-up and 0.2 s on the track the
    // PZT's 6.8 kHz resonance steps 3 % down (the paper's narrow notch makes the loop
    // unstable from 1 % off). Within 1 s the detector notices, the resonance is
    // identified again and the notch sits on it, and the PES is as before.
    let ctrl = controller("adaptive.toml");
    let mut cl = ClosedLoop::new(&DriveConfig::default(), &ctrl, 1).unwrap();
    let ts = cl.ts_s();
    let mut t = Trace::default();
    cl.run_into(
        ctrl.adaptive.spin_up_samples(ts) + (0.2 / ts) as usize,
        &mut t,
    );
    let before = monitor::pes_stats(&t.pes_um(t.len() - 8000))
        .unwrap()
        .three_sigma;
    let moved = drive([0.0, -3.0, 0.0], [1.0; 3]);
    cl.restart_plant(&moved, 2, 2).unwrap();
    let mut after = Trace::default();
    cl.run_into((1.0 / ts) as usize, &mut after);
    let a = cl.adaptive().unwrap();
    assert_eq!(a.reidentifications(), 1);
    let notch = a.estimates().nth(1).unwrap().notch_hz.unwrap();
    assert!((notch / (6800.0 * 0.97) - 1.0).abs() < 1e-3, "{notch} Hz");
    let tail = monitor::pes_stats(&after.pes_um(after.len() - 8000))
        .unwrap()
        .three_sigma;
    // 0.2 s of runout: its 3σ scatters by a few %.
    assert!(
        tail < 1.1 * before,
        "PES 3σ {tail} µm after, {before} µm before"
    );
}
