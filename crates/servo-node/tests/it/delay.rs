//! A controller told the link delay D (`timing.delay_periods`) against the nominal plant
//! behind that delay: its prediction over Td + D·Ts with the commands in flight makes the
//! loop the undelayed one, shifted by D samples; a controller not told D is not.

use servo_node::{Controller, ControllerConfig};

use super::common::{notch_free, run_loop, NominalSim};

/// Samples of the runs: 4 ms, every seek below settled.
const SAMPLES: usize = 160;
/// The seek is asked before sample 10 (the loop at rest before it).
const SEEK_AT: usize = 10;

fn with_delay(d: u32) -> ControllerConfig {
    let mut cfg = notch_free();
    cfg.timing.delay_periods = d;
    cfg
}

/// y at every sample of a seek to `yr_um`, the controller told `told` periods, the plant
/// behind `actual`.
fn seek(yr_um: f64, told: u32, actual: usize) -> Vec<f64> {
    let cfg = with_delay(told);
    let mut ctl = Controller::new(&cfg).unwrap();
    let mut sim = NominalSim::new(&cfg).with_delay_periods(actual);
    run_loop(&mut ctl, &mut sim, SAMPLES, |k, c| {
        if k == SEEK_AT {
            c.seek(yr_um).unwrap()
        }
    })
    .iter()
    .map(|s| s.y_um)
    .collect()
}

#[test]
fn told_the_delay_the_loop_is_the_undelayed_one_shifted_by_d_samples() {
    // The law is state feedback on the state at the instant its command takes effect.
    // With D = 0 command k is f(x(t_k + Td)) acting from t_k + Td; with D it is
    // f(x(t_{k+D} + Td)) acting from t_{k+D} + Td, the prediction exact on the nominal
    // plant (the estimator at rest has no error, and its time update uses the commands
    // that act). So y_D[k + D] = y_0[k], to rounding: the two runs compute the same
    // states through different products (Φ^D applied step by step), 1e-9 µm on a 0.1–
    // 5 µm seek is 1e-8..1e-10 of it, far above the 1e-15 relative rounding of a few
    // hundred operations and far below any control effect. Seeks: 0.1 µm (linear, the
    // PZT does most), 2 µm (beyond the PZT's stroke, γ → 0 first) and 5 µm (the VCM law
    // saturates at ū1: nonlinear, and still exact).
    for yr in [0.1, 2.0, 5.0] {
        let y0 = seek(yr, 0, 0);
        for d in [1u32, 3, 4] {
            let yd = seek(yr, d, d as usize);
            let d = d as usize;
            for k in 0..SAMPLES - d {
                assert!(
                    (yd[k + d] - y0[k]).abs() < 1e-9,
                    "seek {yr} µm, D = {d}: y[{}] = {} but undelayed y[{k}] = {}",
                    k + d,
                    yd[k + d],
                    y0[k]
                );
            }
            // Not trivially: the head moved (by about the seek) within the window.
            assert!(
                (y0[SAMPLES - 1 - d] - yr).abs() < 0.02 * yr,
                "{yr}: settled"
            );
        }
    }
}

#[test]
fn not_told_the_delay_the_pzt_loop_rings_and_overshoots() {
    // The same 0.1 µm seek behind D = 3 with a controller that predicts over Td only:
    // 75 µs unmodelled at the PZT loop's 5 kHz is 135° of phase lost, and the response
    // leaves the undelayed one by more than the seek itself (checked margin: 10 % of it).
    let y0 = seek(0.1, 0, 0);
    let y_blind = seek(0.1, 0, 3);
    let worst = (0..SAMPLES - 3)
        .map(|k| (y_blind[k + 3] - y0[k]).abs())
        .fold(0.0, f64::max);
    assert!(worst > 0.01, "worst deviation {worst} µm");
    // And the controller told D does not: the deviation is a property of not knowing.
    let y_told = seek(0.1, 3, 3);
    let told = (0..SAMPLES - 3)
        .map(|k| (y_told[k + 3] - y0[k]).abs())
        .fold(0.0, f64::max);
    assert!(told < 1e-9, "told: {told} µm");
}

#[test]
fn a_delay_beyond_the_pipeline_is_refused_naming_the_field_and_range() {
    let e = Controller::new(&with_delay(9)).unwrap_err().to_string();
    assert!(
        e.contains("timing.delay_periods") && e.contains("0..=8"),
        "{e}"
    );
    let cfg = ControllerConfig::from_toml_str("[timing]\ndelay_periods = 3").unwrap();
    assert_eq!(cfg.timing.delay_periods, 3);
    assert_eq!(
        cfg.timing.td_s, 10e-6,
        "the other timing keys keep their defaults"
    );
}
