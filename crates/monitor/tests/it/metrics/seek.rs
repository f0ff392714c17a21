//! Seek metrics against first- and second-order responses with closed-form answers.

use std::f64::consts::PI;

use monitor::{seek_metrics, settling_time_abs_s, try_settling_time_abs_s, SeekMetrics};

/// `L(1 − e^{−t/τ})` sampled at `k·ts`, `k = 0 .. n`.
fn first_order(length_um: f64, tau_s: f64, ts_s: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| length_um * (1.0 - (-(k as f64) * ts_s / tau_s).exp()))
        .collect()
}

/// Underdamped second-order step response (unit DC gain, no zero), with closed forms
/// for its extrema and band exits.
struct SecondOrder {
    length_um: f64,
    zeta: f64,
    omega_rad_s: f64,
}

impl SecondOrder {
    fn damped_rad_s(&self) -> f64 {
        self.omega_rad_s * (1.0 - self.zeta * self.zeta).sqrt()
    }

    /// `y(t) = L[1 − e^{−ζωt}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t)]`.
    fn y_um(&self, t_s: f64) -> f64 {
        let root = (1.0 - self.zeta * self.zeta).sqrt();
        let wd = self.damped_rad_s();
        self.length_um
            * (1.0
                - (-self.zeta * self.omega_rad_s * t_s).exp()
                    * ((wd * t_s).cos() + self.zeta / root * (wd * t_s).sin()))
    }

    fn sampled(&self, ts_s: f64, n: usize) -> Vec<f64> {
        (0..n).map(|k| self.y_um(k as f64 * ts_s)).collect()
    }

    /// `100·exp(−ζπ/√(1−ζ²))`, the textbook peak overshoot.
    fn overshoot_pct(&self) -> f64 {
        100.0 * (-self.zeta * PI / (1.0 - self.zeta * self.zeta).sqrt()).exp()
    }

    /// Normalized error `|y − L|/|L| = e^{−ζωt}·|cos(ω_d t − φ)|/√(1−ζ²)`,
    /// `tan φ = ζ/√(1−ζ²)`.
    fn error_fraction(&self, t_s: f64) -> f64 {
        let root = (1.0 - self.zeta * self.zeta).sqrt();
        let phi = (self.zeta / root).atan();
        (-self.zeta * self.omega_rad_s * t_s).exp() * (self.damped_rad_s() * t_s - phi).cos().abs()
            / root
    }

    /// The last time the error leaves the band `±band·|L|`, found analytically.
    ///
    /// The error's extrema are at `t_m = mπ/ω_d` (where y' ∝ sin ω_d t vanishes) with
    /// magnitude `M^m`, `M = exp(−ζπ/√(1−ζ²))`. The last extremum outside the band is
    /// the largest `m` with `M^m > band`; after it the error decreases monotonically
    /// until its zero at `(mπ + π/2 + φ)/ω_d`, and the exit is the root of
    /// `error_fraction(t) = band` on that interval, found by bisection.
    fn last_band_exit_s(&self, band: f64) -> f64 {
        let decrement = self.overshoot_pct() / 100.0;
        let m = (band.ln() / decrement.ln()).ceil() - 1.0;
        assert!(decrement.powf(m) > band && decrement.powf(m + 1.0) < band);
        let wd = self.damped_rad_s();
        let phi = (self.zeta / (1.0 - self.zeta * self.zeta).sqrt()).atan();
        let (mut lo_s, mut hi_s) = (m * PI / wd, (m * PI + PI / 2.0 + phi) / wd);
        for _ in 0..200 {
            let mid_s = 0.5 * (lo_s + hi_s);
            if self.error_fraction(mid_s) > band {
                lo_s = mid_s;
            } else {
                hi_s = mid_s;
            }
        }
        0.5 * (lo_s + hi_s)
    }
}

/// The settling rule written as its definition, sharing no code with the library: the
/// earliest sample from which every later sample is inside the band.
fn brute_force_settling_s(
    y_um: &[f64],
    ts_s: f64,
    target_um: f64,
    half_width_um: f64,
) -> Option<f64> {
    (0..y_um.len())
        .find(|&k| {
            y_um[k..]
                .iter()
                .all(|y| (y - target_um).abs() <= half_width_um)
        })
        .map(|k| k as f64 * ts_s)
}

fn metrics(y_um: &[f64], ts_s: f64, start_um: f64, target_um: f64) -> SeekMetrics {
    seek_metrics(y_um, None, ts_s, start_um, target_um, 0.05).expect("valid seek")
}

#[test]
fn a_first_order_response_settles_at_tau_ln_20_to_one_sample() {
    // |y − L| = L e^{−t/τ} ≤ 0.05 L ⇔ t ≥ τ ln 20. The sampled rule answers the first
    // sample at or after that instant, so it lies in [τ ln 20, τ ln 20 + ts).
    for &(tau_s, ts_s) in &[(100e-6, 25e-6), (100e-6, 1e-6), (37e-6, 25e-6)] {
        let y = first_order(2.0, tau_s, ts_s, 2000);
        let settle_s = metrics(&y, ts_s, 0.0, 2.0)
            .settling_time_s
            .expect("settles");
        let exact_s = tau_s * 20f64.ln();
        assert!(
            settle_s >= exact_s && settle_s < exact_s + ts_s,
            "τ {tau_s}, ts {ts_s}: {settle_s} vs τ ln 20 = {exact_s}"
        );
    }
}

#[test]
fn the_rise_time_of_a_first_order_response_is_tau_ln_9() {
    // 10 % at τ ln(10/9), 90 % at τ ln 10: rise τ ln 9. Linear interpolation between
    // samples of a concave curve finds each crossing late by at most
    // (ts²/8)·max|y''|/y' ≤ ts² e^{ts/τ}/(8τ); both crossings are late by an amount in
    // [0, that], so their difference is within that bound. At ts = 25 µs, τ = 100 µs
    // it is 1.0 µs, a 25th of a sample: the test fails if the crossings are not
    // interpolated.
    let (tau_s, ts_s) = (100e-6, 25e-6);
    let y = first_order(3.0, tau_s, ts_s, 400);
    let rise_s = metrics(&y, ts_s, 0.0, 3.0)
        .rise_time_s
        .expect("reaches 90 %");
    let bound_s = ts_s * ts_s * (ts_s / tau_s).exp() / (8.0 * tau_s);
    assert!(
        (rise_s - tau_s * 9f64.ln()).abs() <= bound_s,
        "rise {rise_s}"
    );
}

#[test]
fn a_first_order_response_has_no_overshoot() {
    let y = first_order(2.0, 100e-6, 25e-6, 400);
    let m = metrics(&y, 25e-6, 0.0, 2.0);
    assert_eq!(m.overshoot_um, 0.0);
    assert_eq!(m.overshoot_pct, 0.0);
    assert_eq!(m.length_um, 2.0);
}

#[test]
fn the_band_fraction_sets_the_band() {
    // Band ±2 % of the length: the first-order response enters it at τ ln 50.
    let (tau_s, ts_s) = (100e-6, 1e-6);
    let y = first_order(2.0, tau_s, ts_s, 2000);
    let settle_s = seek_metrics(&y, None, ts_s, 0.0, 2.0, 0.02)
        .unwrap()
        .settling_time_s
        .unwrap();
    let exact_s = tau_s * 50f64.ln();
    assert!(settle_s >= exact_s && settle_s < exact_s + ts_s);
}

#[test]
fn the_overshoot_of_an_underdamped_response_is_the_textbook_value() {
    // Peak at t_p = π/ω_d. Sampling at ts = 1 µs misses the peak by at most ts/2, which
    // lowers the sampled maximum by ≤ ½|y''(t_p)|(ts/2)² = ½ω²M·L·(ts/2)² ≈ 1e-5 of L
    // at ω = 2π·1 kHz, i.e. 1e-3 percentage points: far inside the 0.5 % abs bound.
    for &zeta in &[0.2, 0.5, 0.7] {
        let plant = SecondOrder {
            length_um: 3.0,
            zeta,
            omega_rad_s: 2.0 * PI * 1000.0,
        };
        let y = plant.sampled(1e-6, 8000);
        let m = metrics(&y, 1e-6, 0.0, 3.0);
        assert!(
            (m.overshoot_pct - plant.overshoot_pct()).abs() < 0.5,
            "ζ {zeta}: {} % vs {} %",
            m.overshoot_pct,
            plant.overshoot_pct()
        );
        assert!((m.overshoot_um - 3.0 * m.overshoot_pct / 100.0).abs() < 1e-12);
    }
}

#[test]
fn the_settling_time_of_an_underdamped_response_is_its_last_band_exit() {
    // ζ = 0.2 leaves the band four times (M = 0.527, M⁴ = 0.077 > 0.05 > M⁵), so the
    // rule must find the last exit, not the first entry. The sampled answer is the
    // first sample at or after the analytic exit t*: in [t*, t* + ts). The brute-force
    // scan must agree exactly (same samples, same comparison).
    let plant = SecondOrder {
        length_um: 5.0,
        zeta: 0.2,
        omega_rad_s: 2.0 * PI * 1000.0,
    };
    let exit_s = plant.last_band_exit_s(0.05);
    assert!(exit_s > 4.0 * PI / plant.damped_rad_s());
    for &ts_s in &[1e-6, 25e-6] {
        let n = (6e-3 / ts_s) as usize;
        let y = plant.sampled(ts_s, n);
        let settle_s = metrics(&y, ts_s, 0.0, 5.0)
            .settling_time_s
            .expect("settles");
        assert!(
            settle_s >= exit_s && settle_s < exit_s + ts_s,
            "ts {ts_s}: {settle_s} vs analytic exit {exit_s}"
        );
        assert_eq!(Some(settle_s), brute_force_settling_s(&y, ts_s, 5.0, 0.25));
    }
}

#[test]
fn a_response_outside_the_band_at_its_last_sample_has_not_settled() {
    let ts_s = 25e-6;
    let mut y = first_order(2.0, 100e-6, ts_s, 400);
    assert!(metrics(&y, ts_s, 0.0, 2.0).settling_time_s.is_some());
    *y.last_mut().unwrap() = 2.0 + 0.11; // 0.11 µm > 5 % of 2 µm
    assert_eq!(metrics(&y, ts_s, 0.0, 2.0).settling_time_s, None);
    // A record cut before τ ln 20 ≈ 300 µs (12 samples) has not settled either.
    let short = first_order(2.0, 100e-6, ts_s, 10);
    assert_eq!(metrics(&short, ts_s, 0.0, 2.0).settling_time_s, None);
}

#[test]
fn a_response_that_starts_inside_the_band_settles_at_zero() {
    let y = [2.0, 2.05, 1.97, 2.0];
    assert_eq!(metrics(&y, 25e-6, 0.0, 2.0).settling_time_s, Some(0.0));
}

#[test]
fn a_response_that_never_reaches_ninety_percent_has_no_rise_time() {
    let y: Vec<f64> = (0..100).map(|k| (k as f64 * 0.01).min(1.7)).collect();
    let m = metrics(&y, 25e-6, 0.0, 2.0);
    assert_eq!(m.rise_time_s, None);
    assert_eq!(m.settling_time_s, None);
}

#[test]
fn a_mirrored_seek_gives_identical_metrics() {
    // Negating a response and its target negates every difference exactly in IEEE
    // arithmetic, so the metrics must be bit-identical except the sign of the length.
    let plant = SecondOrder {
        length_um: 3.0,
        zeta: 0.3,
        omega_rad_s: 2.0 * PI * 1200.0,
    };
    let ts_s = 25e-6;
    let y_up = plant.sampled(ts_s, 400);
    let yp_up: Vec<f64> = y_up.iter().map(|y| 0.4 * (y - 3.0).tanh()).collect();
    let y_down: Vec<f64> = y_up.iter().map(|y| -y).collect();
    let yp_down: Vec<f64> = yp_up.iter().map(|y| -y).collect();
    let up = seek_metrics(&y_up, Some(&yp_up), ts_s, 0.0, 3.0, 0.05).unwrap();
    let down = seek_metrics(&y_down, Some(&yp_down), ts_s, 0.0, -3.0, 0.05).unwrap();
    assert_eq!(down.length_um, -3.0);
    assert_eq!(
        SeekMetrics {
            length_um: 3.0,
            ..down
        },
        up
    );
    assert!(
        up.overshoot_pct > 30.0,
        "the case must overshoot to test the sign"
    );
    assert!(up.settling_time_s.is_some() && up.rise_time_s.is_some());

    // From a non-zero start the mirror is only equal to rounding: 10 − y is rounded.
    let y_off: Vec<f64> = y_up.iter().map(|y| 5.0 - y).collect();
    let off = seek_metrics(&y_off, None, ts_s, 5.0, 2.0, 0.05).unwrap();
    assert_eq!(off.settling_time_s, up.settling_time_s);
    assert!((off.overshoot_um - up.overshoot_um).abs() < 1e-12);
    assert!((off.rise_time_s.unwrap() - up.rise_time_s.unwrap()).abs() < 1e-12);
}

#[test]
fn the_pzt_stroke_is_the_largest_absolute_displacement() {
    let y = first_order(2.0, 100e-6, 25e-6, 50);
    let yp = [0.1, 0.3, -0.45, 0.2, 0.0];
    let mut yp_um = yp.to_vec();
    yp_um.resize(50, 0.0);
    let m = seek_metrics(&y, Some(&yp_um), 25e-6, 0.0, 2.0, 0.05).unwrap();
    assert_eq!(m.pzt_stroke_um, Some(0.45));
    assert_eq!(metrics(&y, 25e-6, 0.0, 2.0).pzt_stroke_um, None);
}

#[test]
fn an_absolute_window_settles_where_the_first_order_envelope_enters_it() {
    // Track pitch 0.1 µm, window ±10 % = ±0.01 µm around a 2 µm target: τ ln(2/0.01).
    let (tau_s, ts_s) = (100e-6, 1e-6);
    let y = first_order(2.0, tau_s, ts_s, 3000);
    let settle_s = settling_time_abs_s(&y, ts_s, 2.0, 0.01).unwrap();
    let exact_s = tau_s * 200f64.ln();
    assert!(settle_s >= exact_s && settle_s < exact_s + ts_s);
    assert_eq!(
        try_settling_time_abs_s(&y, ts_s, 2.0, 0.01),
        Ok(Some(settle_s))
    );
    assert_eq!(Some(settle_s), brute_force_settling_s(&y, ts_s, 2.0, 0.01));
}

#[test]
fn an_absolute_window_counts_a_nan_sample_as_outside() {
    let y = [0.0, 1.0, f64::NAN, 1.0, 1.0];
    assert_eq!(settling_time_abs_s(&y, 1.0, 1.0, 0.1), Some(3.0));
    assert_eq!(settling_time_abs_s(&[], 1.0, 1.0, 0.1), None);
}

#[test]
#[should_panic(expected = "`ts_s` is 0")]
fn an_absolute_window_with_a_zero_sample_period_panics() {
    let _ = settling_time_abs_s(&[1.0], 0.0, 1.0, 0.1);
}

#[test]
fn metrics_serialize_to_json_with_null_for_missing_values() {
    let y = first_order(2.0, 100e-6, 25e-6, 5);
    let m = metrics(&y, 25e-6, 0.0, 2.0);
    let json = serde_json::to_string(&m).unwrap();
    assert!(json.contains("\"settling_time_s\":null"), "{json}");
    assert!(json.contains("\"length_um\":2.0"), "{json}");
}
