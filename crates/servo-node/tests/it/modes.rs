//! Modes, seeks and the mirror symmetry.

use servo_node::{ControlOutput, Controller, ControllerConfig, Mode};

use super::common::{notch_free, run_loop, NominalSim, Sample};

fn with_mode(mut cfg: ControllerConfig, mode: Mode) -> ControllerConfig {
    cfg.mode = mode;
    cfg
}

/// 0.25 ms of track following at yr = 0, then a seek to `yr_um`, then 15 ms.
fn seek_trace(cfg: &ControllerConfig, yr_um: f64) -> Vec<Sample> {
    let mut ctl = Controller::new(cfg).unwrap();
    let mut sim = NominalSim::new(cfg);
    run_loop(&mut ctl, &mut sim, 610, |k, c| {
        if k == 10 {
            c.seek(yr_um).unwrap()
        }
    })
}

/// Time after the seek to enter and stay within ±5 % of the seek length (the paper's
/// definition), in s.
fn settling_time_s(trace: &[Sample], yr_um: f64, ts_s: f64) -> f64 {
    let last_out = trace
        .iter()
        .rposition(|s| (s.y_um - yr_um).abs() > 0.05 * yr_um.abs())
        .expect("the seek starts outside the band");
    assert!(last_out + 1 < trace.len(), "never settled");
    (last_out + 1 - 10) as f64 * ts_s
}

fn bits_negated(a: f64, b: f64) -> bool {
    (-a).to_bits() == b.to_bits() || (a == 0.0 && b == 0.0)
}

fn assert_mirror(up: &ControlOutput, down: &ControlOutput, k: usize) {
    assert!(
        bits_negated(up.u_vcm_v, down.u_vcm_v),
        "k={k}: {} vs {}",
        up.u_vcm_v,
        down.u_vcm_v
    );
    assert!(
        bits_negated(up.u_pzt_v, down.u_pzt_v),
        "k={k}: {} vs {}",
        up.u_pzt_v,
        down.u_pzt_v
    );
    let (a, b) = (up.telemetry, down.telemetry);
    assert!(
        bits_negated(a.yv_hat_um, b.yv_hat_um)
            && bits_negated(a.vp_hat_um_per_s, b.vp_hat_um_per_s)
    );
    assert_eq!(a.gamma.to_bits(), b.gamma.to_bits(), "k={k}: γ");
    assert_eq!(a.zeta1.to_bits(), b.zeta1.to_bits(), "k={k}: ζ1");
}

#[test]
fn a_seek_in_the_opposite_direction_is_the_bit_for_bit_mirror_image() {
    // With the notches on (the shipped controller) and in every mode; 0.3 µm stays in
    // the small-seek branch, 2 µm in the scheduled one, 12 µm starts PTOS outside its
    // linear region (yl = 8.97 µm), so both branches of f and the saturation are used.
    for mode in [Mode::Proposed, Mode::Conventional, Mode::VcmOnly] {
        let cfg = with_mode(ControllerConfig::default(), mode);
        for len in [0.3, 2.0, 12.0] {
            let up = seek_trace(&cfg, len);
            let down = seek_trace(&cfg, -len);
            for (k, (u, d)) in up.iter().zip(&down).enumerate() {
                assert_mirror(&u.out, &d.out, k);
                assert!(bits_negated(u.y_um, d.y_um));
            }
            if len == 12.0 {
                let saturated = up
                    .iter()
                    .any(|s| s.out.telemetry.u1_law_v.abs() == cfg.ptos.u1_max_v);
                assert!(
                    saturated,
                    "{mode:?}: the 12 µm seek should saturate the VCM law"
                );
            }
        }
    }
}

#[test]
fn vcm_only_never_commands_the_pzt() {
    let cfg = with_mode(ControllerConfig::default(), Mode::VcmOnly);
    for len in [0.3, 2.0, 12.0] {
        let trace = seek_trace(&cfg, len);
        for s in &trace {
            assert_eq!(s.out.u_pzt_v.to_bits(), 0.0f64.to_bits());
            assert_eq!(s.out.telemetry.u2_law_v.to_bits(), 0.0f64.to_bits());
        }
        // The VCM alone still reaches the target (ζ1 = 0.9: settles within the run).
        assert!((trace.last().unwrap().y_um - len).abs() < 1e-3 * len);
    }
}

#[test]
fn conventional_control_uses_zeta1_0_9_for_every_seek_length() {
    let cfg = with_mode(ControllerConfig::default(), Mode::Conventional);
    let mut ctl = Controller::new(&cfg).unwrap();
    for len in [0.1, 0.5, 0.6, 2.0, 3.0, 10.0, 30.0] {
        ctl.seek(ctl.reference_um() + len).unwrap();
        assert_eq!(ctl.gains().zeta1, 0.9);
        assert_eq!(ctl.step(0.0).telemetry.zeta1, 0.9);
    }
}

#[test]
fn proposed_control_schedules_zeta1_on_the_seek_length() {
    // eq. 36 at 0.5, 2 and 10 µm: 0.3, 0.52697, 0.89785 (3 digits quoted: 5e-4). The seek
    // length is measured from the previous target, not from zero.
    let mut ctl = Controller::new(&ControllerConfig::default()).unwrap();
    for (target, expected) in [
        (0.5, 0.3),
        (2.5, 0.527),
        (12.5, 0.898),
        (2.5, 0.898),
        (2.0, 0.3),
    ] {
        ctl.seek(target).unwrap();
        let z = ctl.step(target).telemetry.zeta1;
        assert!(
            (z - expected).abs() < 5e-4,
            "seek to {target}: ζ1 = {z}, expected {expected}"
        );
    }
}

#[test]
fn the_proposed_control_settles_a_2_and_3_um_seek_faster_than_the_conventional() {
    // The paper's Table I: 0.38 → 0.30 ms at 2 µm, 0.40 → 0.30 ms at 3 µm. On the nominal
    // plant (notch-free: the simulator has no resonances) we check the claim itself,
    // proposed faster by at least 10 %, and that both settle within 0.6 ms.
    let ts = ControllerConfig::default().timing.ts_s;
    for len in [2.0, 3.0] {
        let proposed = settling_time_s(&seek_trace(&notch_free(), len), len, ts);
        let conventional = settling_time_s(
            &seek_trace(&with_mode(notch_free(), Mode::Conventional), len),
            len,
            ts,
        );
        eprintln!("{len} µm: proposed {proposed:e} s, conventional {conventional:e} s");
        assert!(
            proposed < 0.9 * conventional,
            "{len} µm: {proposed} vs {conventional}"
        );
        assert!(conventional < 0.6e-3);
    }
}

#[test]
fn the_pzt_stays_within_its_stroke_during_a_proposed_seek() {
    // ū2 = 1.25 V on a 0.43 µm/V DC gain: ±0.54 µm; the CNF law is saturated, and the
    // well-damped PZT overshoots its static stroke by at most a few percent: 0.6 µm.
    for len in [2.0, 5.0, 10.0] {
        for s in seek_trace(&notch_free(), len) {
            assert!(s.x[2].abs() < 0.6, "{len} µm: yP = {}", s.x[2]);
        }
    }
}

#[test]
fn reset_returns_to_the_freshly_built_controller() {
    let cfg = ControllerConfig::default();
    let mut fresh = Controller::new(&cfg).unwrap();
    let mut used = Controller::new(&cfg).unwrap();
    used.set_gamma_override(Some(0.5));
    used.seek(3.0).unwrap();
    for k in 0..50 {
        used.step(0.05 * k as f64);
    }
    used.reset();
    assert_eq!(used.gains(), fresh.gains());
    assert_eq!(used.reference_um(), 0.0);
    for k in 0..50 {
        let y = 0.01 * k as f64;
        assert_eq!(used.step(y), fresh.step(y));
    }
}

#[test]
fn a_non_finite_seek_is_refused_and_changes_nothing() {
    let mut ctl = Controller::new(&ControllerConfig::default()).unwrap();
    ctl.seek(2.0).unwrap();
    let before = *ctl.gains();
    let e = ctl.seek(f64::NAN).unwrap_err();
    assert!(e.to_string().contains("yr_um"), "{e}");
    assert!(ctl.seek(f64::INFINITY).is_err());
    assert_eq!(ctl.reference_um(), 2.0);
    assert_eq!(*ctl.gains(), before);
}
