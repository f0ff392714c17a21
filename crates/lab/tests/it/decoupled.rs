//! The decoupled law in the closed loop on the default emulated drive (resonances,
//! notches, computation delay, quantization): its loops measured by sine injection
//! against its nominal design, the runners building it from a file's mode, coasting and
//! a restarted drive, the paper's analysis hooks out of its reach.

use std::sync::OnceLock;

use lab::decoupled::{grid, measure, nominal, DecoupledLoops};
use lab::inproc::{run_schedule, run_schedule_with, ClosedLoop, ClosedLoopError, TickFault, Trace};
use plant_node::DriveConfig;
use servo_node::decoupled::DecoupledLaw;
use servo_node::{ControllerConfig, Mode};
use wire::SeekRequest;

fn decoupled() -> ControllerConfig {
    ControllerConfig {
        mode: Mode::Decoupled,
        ..ControllerConfig::default()
    }
}

fn loops() -> &'static (DecoupledLoops, DecoupledLoops) {
    static L: OnceLock<(DecoupledLoops, DecoupledLoops)> = OnceLock::new();
    L.get_or_init(|| {
        let drive = DriveConfig::default();
        let freqs = grid(drive.timing.ts_s);
        let quiet = drive.without_disturbances();
        (
            nominal(&decoupled(), &freqs).unwrap(),
            measure(&quiet, &decoupled(), &freqs).unwrap(),
        )
    })
}

#[test]
fn the_measured_loops_are_the_nominal_design_and_keep_their_margins() {
    // Behind the notches the default drive is the nominal model but for the notches'
    // Tustin map against the resonances' exact one (they cancel exactly only at each
    // notch's centre) and the 1 nm ADC step: the crossovers agree within 1 %, the phase
    // margins within 1°; the gain margins, read at 6.4–6.7 kHz next to the 6.8 kHz
    // notch, within 1 dB, the sensitivity peak within 0.5 dB.
    let (n, m) = loops();
    for (name, a, b) in [
        ("whole loop", &n.total.margins, &m.total.margins),
        ("VCM loop", &n.vcm.margins, &m.vcm.margins),
    ] {
        assert!(b.stable && b.points_left_out == 0, "{name}: {b:?}");
        let (fa, fb) = (a.crossover_hz.unwrap(), b.crossover_hz.unwrap());
        assert!(
            (fa - fb).abs() <= 0.01 * fa,
            "{name}: crossover {fa} vs {fb} Hz"
        );
        let (pa, pb) = (a.phase_margin_deg.unwrap(), b.phase_margin_deg.unwrap());
        assert!((pa - pb).abs() <= 1.0, "{name}: PM {pa} vs {pb}°");
        let (ga, gb) = (a.gain_margin_db.unwrap(), b.gain_margin_db.unwrap());
        assert!((ga - gb).abs() <= 1.0, "{name}: GM {ga} vs {gb} dB");
    }
    assert!((n.sensitivity_peak_db - m.sensitivity_peak_db).abs() <= 0.5);
    assert_eq!(n.hand_off_hz, m.hand_off_hz);
    // The design's specification, on the drive as measured: the usual servo floors of
    // 45° and 6 dB for the whole loop, 6 dB for |S|; the textbook's 120° at the hand-off.
    let t = &m.total.margins;
    assert!(t.phase_margin_deg.unwrap() >= 45.0, "{t:?}");
    assert!(t.gain_margin_db.unwrap() >= 6.0, "{t:?}");
    assert!(m.sensitivity_peak_db <= 6.0, "{}", m.sensitivity_peak_db);
    assert!(m.hand_off_phase_deg.unwrap().abs() <= 120.0);
    // The VCM loop at its configured crossover (K_V is set on the nominal model).
    let fv = m.vcm.margins.crossover_hz.unwrap();
    assert!((fv - 820.0).abs() <= 0.01 * 820.0, "{fv}");
}

#[test]
fn a_decoupled_controller_file_runs_the_decoupled_law_in_every_runner() {
    // run_schedule builds the law from the file's mode (BuiltinLaw), as launch run, the
    // servo node and the sweeps do: the same traces, bit for bit, as the law given
    // explicitly, and every telemetry row says the mode.
    let drive = DriveConfig::default();
    let cfg = decoupled();
    let seeks = [SeekRequest {
        request_id: 1,
        yr_um: 2.0,
        at_seq: 400,
    }];
    let (ta, sa) = run_schedule(&drive, &cfg, 3, 200, 2000, &seeks).unwrap();
    let law = DecoupledLaw::new(&cfg).unwrap();
    let (tb, sb) = run_schedule_with(&drive, law, &cfg, 3, 200, 2000, &seeks).unwrap();
    assert_eq!(ta, tb);
    assert_eq!(sa, sb);
    assert!(sa.iter().all(|s| s.mode == wire::MODE_DECOUPLED));
    assert_eq!(sa.last().unwrap().yr_um, 2.0);
}

#[test]
fn the_papers_analysis_hooks_refuse_the_decoupled_law() {
    // The γ override and the untold link delay exist only on a loop of the paper's
    // controller; asked for one with a decoupled file, they refuse it, naming the mode.
    let drive = DriveConfig::default();
    for e in [
        ClosedLoop::with_paper_law(&drive, &decoupled(), 1).err(),
        ClosedLoop::with_untold_link_delay(&drive, &decoupled(), 1, 1).err(),
    ] {
        match e {
            Some(ClosedLoopError::Controller(e)) => {
                assert_eq!(e.field(), Some("mode"), "{e}");
            }
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn the_law_coasts_over_a_silent_servo_and_keeps_following() {
    // Track following with the runout on; the servo misses 3 ticks (fewer than the
    // drive's watchdog M = 4: the drive holds the last commands). The law coasts its PZT
    // model over them; the PES over the next 10 ms is no worse than without the gap
    // (3σ within 5 %: the gap is 3 of 400 samples).
    let drive = DriveConfig::default();
    let run = |gap: bool| {
        let mut cl = ClosedLoop::new(&drive, &decoupled(), 1).unwrap();
        let mut pes = Vec::new();
        for k in 0..6000u64 {
            let fault = if gap && (2000..2003).contains(&k) {
                TickFault::ServoSilent
            } else {
                TickFault::None
            };
            let (truth, _) = cl.step_faulted(false, fault);
            if k >= 2000 {
                pes.push(truth.y_um - truth.d_um);
            }
        }
        assert_eq!(cl.servo().counts().resyncs, 0);
        monitor::pes_stats(&pes).unwrap().three_sigma
    };
    let (with_gap, without) = (run(true), run(false));
    assert!(
        (with_gap - without).abs() <= 0.05 * without,
        "{with_gap} vs {without} µm"
    );
}

#[test]
fn a_restarted_drive_is_resynchronised_and_brought_to_the_reference() {
    // The drive restarts at rest at 0 while the law holds yr = 2 µm: the servo sees the
    // new run id, resynchronises the law (its PZT model at rest, its memories empty) and
    // the loop takes the 2 µm as a seek: within ±5 % by 2 ms (a Table I seek of 2 µm
    // settles in 1.15 ms).
    let drive = DriveConfig::default().without_disturbances();
    let mut cl = ClosedLoop::new(&drive, &decoupled(), 1).unwrap();
    cl.seek(2.0).unwrap();
    let mut t = Trace::default();
    cl.run_into(400, &mut t);
    cl.restart_plant(&drive, 1, 7).unwrap();
    let mut after = Trace::default();
    cl.run_into(80, &mut after);
    assert_eq!(cl.servo().counts().plant_restarts, 1);
    assert_eq!(cl.servo().counts().resyncs, 1);
    let mut rest = Trace::default();
    cl.run_into(400, &mut rest);
    assert!(
        rest.y_um.iter().all(|y| (y - 2.0).abs() <= 0.1),
        "{:?}",
        rest.y_um
            .iter()
            .fold(0.0_f64, |m, y| m.max((y - 2.0).abs()))
    );
}
