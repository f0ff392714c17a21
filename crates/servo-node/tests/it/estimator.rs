//! The estimator on the nominal plant.

use std::f64::consts::PI;

use servo_node::Controller;

use super::common::{notch_free, run_loop, NominalSim};

#[test]
fn estimator_error_decays_below_one_percent_from_a_wrong_initial_state() {
    // The plant starts off rest (VCM 1 µm, PZT 0.2 µm, both moving), the estimator at zero.
    // Without notches the estimator's model and input are exactly the plant's, so the error
    // obeys e ← (Φ − Φ M C) e whatever the law does. The slowest error pole is 3.14 kHz,
    // ζ 0.92: |z| = exp(−0.92·2π·3140·Ts) = 0.635 per sample, so 20 samples (0.5 ms) give
    // 1.1e-4 and 80 samples (2 ms) 1.5e-16, times a transient growth of the non-normal
    // error matrix (a few units). Checked: below 1 % of the start from 0.5 ms on, and below
    // 1e-9 of it (rounding level in these units) at 2 ms.
    let cfg = notch_free();
    let mut ctl = Controller::new(&cfg).unwrap();
    let mut sim = NominalSim::new(&cfg);
    sim.x1 = [1.0, 2000.0];
    sim.x2 = [0.2, -500.0];
    // Velocity errors are weighted by 1/ω with ω = 2π·5.76 kHz, the estimator bandwidth,
    // to compare them with position errors in µm.
    let w = 2.0 * PI * 5760.0;
    let norm = |x: [f64; 4], t: &servo_node::Telemetry| {
        let e = [
            x[0] - t.yv_hat_um,
            (x[1] - t.vv_hat_um_per_s) / w,
            x[2] - t.yp_hat_um,
            (x[3] - t.vp_hat_um_per_s) / w,
        ];
        e.iter().map(|v| v * v).sum::<f64>().sqrt()
    };
    let trace = run_loop(&mut ctl, &mut sim, 81, |_, _| {});
    // The initial error, as the estimator sees it before its first measurement update.
    let e0 = {
        let x = trace[0].x;
        (x[0] * x[0] + (x[1] / w).powi(2) + x[2] * x[2] + (x[3] / w).powi(2)).sqrt()
    };
    for (k, s) in trace.iter().enumerate().skip(20) {
        let e = norm(s.x, &s.out.telemetry);
        assert!(e < 0.01 * e0, "k={k}: error {e} vs start {e0}");
    }
    let last = trace.last().unwrap();
    let e_end = norm(last.x, &last.out.telemetry);
    assert!(e_end < 1e-9 * e0, "error at 2 ms {e_end} vs start {e0}");
    // And the check is not met trivially: the first measurement update corrects only part
    // of the error (one scalar measurement for four states), leaving more than 10 %.
    let e_first = norm(trace[0].x, &trace[0].out.telemetry);
    assert!(e_first > 0.1 * e0, "first error {e_first} vs start {e0}");
}

#[test]
fn set_state_estimate_starts_the_estimator_from_the_given_prior() {
    let mut ctl = Controller::new(&notch_free()).unwrap();
    ctl.set_state_estimate([1.0, 2.0, 3.0, 4.0]);
    assert_eq!(ctl.state_estimate(), [1.0, 2.0, 3.0, 4.0]);
    // Measuring exactly the prior's head position leaves the estimate unchanged.
    let out = ctl.step(4.0);
    let t = out.telemetry;
    assert_eq!(
        [
            t.yv_hat_um,
            t.vv_hat_um_per_s,
            t.yp_hat_um,
            t.vp_hat_um_per_s
        ],
        [1.0, 2.0, 3.0, 4.0]
    );
    ctl.reset();
    assert_eq!(ctl.state_estimate(), [0.0; 4]);
}
