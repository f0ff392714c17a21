//! Resonance compensators (eq. 1): cascaded notches
//! F(s) = Π (s² + 2ζ1 ω s + ω²)/(s² + 2ζ2 ω s + ω²), ζ1 < ζ2, as discrete biquads.
//!
//! They sit after the laws' saturation, between the laws and the actuators: the command
//! sent is F(z)·sat(u). With ζ1 equal to a mode's damping the zeros cancel the mode and the
//! poles put back a well-damped one (ζ2), which is what the paper's Fig. 2 shows.

use std::f64::consts::PI;

use nalgebra::Complex;

use crate::config::NotchSpec;

// The file's side of the notches (how many, how discretized) is the configuration's.
pub use crate::config::{NotchDiscretization, MAX_NOTCHES};

/// A biquad H(z) = (b0 + b1 z⁻¹ + b2 z⁻²)/(1 + a1 z⁻¹ + a2 z⁻²) in transposed direct
/// form II.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    state: [f64; 2],
}

impl Biquad {
    /// The identity filter (H = 1), the content of unused cascade slots.
    pub const IDENTITY: Biquad = Biquad {
        b: [1.0, 0.0, 0.0],
        a: [0.0, 0.0],
        state: [0.0; 2],
    };

    /// Discretizes one notch of eq. 1 at the sampling period `ts_s`. The spec is
    /// assumed validated (0 < freq < Nyquist, 0 ≤ ζ1 < ζ2), as
    /// [`crate::ControllerConfig::validate`] does.
    pub fn notch(spec: &NotchSpec, ts_s: f64, method: NotchDiscretization) -> Biquad {
        let w = 2.0 * PI * spec.freq_hz;
        match method {
            NotchDiscretization::TustinPrewarped => {
                let quad = |zeta: f64| [1.0, 2.0 * zeta * w, w * w];
                Biquad::tustin(quad(spec.zeta1), quad(spec.zeta2), ts_s, spec.freq_hz)
            }
            NotchDiscretization::MatchedPoleZero => {
                let n = matched_quadratic(spec.zeta1, w, ts_s);
                let d = matched_quadratic(spec.zeta2, w, ts_s);
                // Unit DC gain: N(1)·g = D(1).
                let g = (1.0 + d[0] + d[1]) / (1.0 + n[0] + n[1]);
                Biquad {
                    b: [g, g * n[0], g * n[1]],
                    a: d,
                    state: [0.0; 2],
                }
            }
        }
    }

    /// The Tustin (bilinear) discretization at `ts_s` of the continuous section
    /// H(s) = (n2 s² + n1 s + n0)/(d2 s² + d1 s + d0), `num` = [n2, n1, n0] and `den` =
    /// [d2, d1, d0] (d(s) not identically 0 at the map's c), pre-warped at `prewarp_hz`
    /// (> 0, below Nyquist): s = c (z − 1)/(z + 1) with c = ω/tan(ωTs/2), so that the
    /// discrete response at `prewarp_hz` equals the continuous one. A first-order section
    /// has n2 = d2 = 0. The notches of eq. 1 and the decoupled law's compensators
    /// ([`crate::decoupled`]) are discretized by it.
    pub fn tustin(num: [f64; 3], den: [f64; 3], ts_s: f64, prewarp_hz: f64) -> Biquad {
        let w = 2.0 * PI * prewarp_hz;
        let c = w / (0.5 * w * ts_s).tan();
        let map = |p: [f64; 3]| {
            [
                p[0] * c * c + p[1] * c + p[2],
                2.0 * (p[2] - p[0] * c * c),
                p[0] * c * c - p[1] * c + p[2],
            ]
        };
        // A first-order section (n2 = d2 = 0) mapped as a second-order one would carry a
        // pole and a zero at z = −1 that cancel only to rounding: map it as first order.
        let first_order = |p: [f64; 3]| [p[1] * c + p[2], p[2] - p[1] * c, 0.0];
        let (n, d) = if num[0] == 0.0 && den[0] == 0.0 {
            (first_order(num), first_order(den))
        } else {
            (map(num), map(den))
        };
        Biquad {
            b: [n[0] / d[0], n[1] / d[0], n[2] / d[0]],
            a: [d[1] / d[0], d[2] / d[0]],
            state: [0.0; 2],
        }
    }

    /// The biquad of the given coefficients, at rest: H(z) = (b0 + b1 z⁻¹ + b2 z⁻²)/(1 +
    /// a1 z⁻¹ + a2 z⁻²).
    pub const fn from_coefficients(b: [f64; 3], a: [f64; 2]) -> Biquad {
        Biquad {
            b,
            a,
            state: [0.0; 2],
        }
    }

    /// Its gain at DC, H(z = 1) (infinite for a section with a pole at z = 1).
    pub fn dc_gain(&self) -> f64 {
        (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1])
    }

    /// The notch whose zeros are the discrete poles z² + `d[0]` z + `d[1]` of an
    /// identified resonance (they cancel it exactly, whatever its continuous form) and
    /// whose poles are those of s² + 2 ζ2 ω s + ω² matched at `freq_hz`; unit DC gain.
    pub fn notch_on_poles(d: [f64; 2], freq_hz: f64, zeta2: f64, ts_s: f64) -> Biquad {
        let den = matched_quadratic(zeta2, 2.0 * PI * freq_hz, ts_s);
        let g = (1.0 + den[0] + den[1]) / (1.0 + d[0] + d[1]);
        Biquad::from_coefficients([g, g * d[0], g * d[1]], den)
    }

    /// The coefficients [b0, b1, b2, a1, a2].
    pub fn coefficients(&self) -> [f64; 5] {
        [self.b[0], self.b[1], self.b[2], self.a[0], self.a[1]]
    }

    /// Takes the coefficients of `other`, keeping this filter's memory (a notch that
    /// moves while it runs).
    pub fn retune(&mut self, other: &Biquad) {
        self.b = other.b;
        self.a = other.a;
    }

    /// One sample through the filter.
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.state[0];
        self.state[0] = self.b[1] * x - self.a[0] * y + self.state[1];
        self.state[1] = self.b[2] * x - self.a[1] * y;
        y
    }

    /// Clears the filter's memory.
    pub fn reset(&mut self) {
        self.state = [0.0; 2];
    }

    /// The discrete frequency response H(exp(jωTs)) at `freq_hz`.
    pub fn frequency_response(&self, freq_hz: f64, ts_s: f64) -> Complex<f64> {
        let zi = Complex::from_polar(1.0, -2.0 * PI * freq_hz * ts_s); // z⁻¹
        let num = self.b[0] + zi * (self.b[1] + zi * self.b[2]);
        let den = 1.0 + zi * (self.a[0] + zi * self.a[1]);
        num / den
    }
}

/// [c1, c0] of z² + c1 z + c0 whose roots are exp(s·Ts) for the roots s of
/// s² + 2ζω s + ω².
pub(crate) fn matched_quadratic(zeta: f64, w: f64, ts_s: f64) -> [f64; 2] {
    let decay = (-zeta * w * ts_s).exp();
    let disc = zeta * zeta - 1.0;
    let sum = if disc < 0.0 {
        2.0 * decay * (w * ts_s * (-disc).sqrt()).cos()
    } else {
        2.0 * decay * (w * ts_s * disc.sqrt()).cosh()
    };
    [-sum, decay * decay]
}

/// Up to [`MAX_NOTCHES`] biquads in series, in fixed-size storage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NotchCascade {
    stages: [Biquad; MAX_NOTCHES],
    len: usize,
}

impl NotchCascade {
    /// A cascade of the given notches (at most [`MAX_NOTCHES`] stages, a split notch
    /// counting twice; validated specs). An empty list gives the identity.
    ///
    /// # Panics
    /// If `specs` makes more than [`MAX_NOTCHES`] stages (validation rejects that).
    pub fn new(specs: &[NotchSpec], ts_s: f64, method: NotchDiscretization) -> Self {
        let mut stages = [Biquad::IDENTITY; MAX_NOTCHES];
        let mut len = 0;
        // A split notch (`split_pct` > 0) is its two halves, in order.
        for spec in specs.iter().flat_map(|s| s.stages()).flatten() {
            assert!(len < MAX_NOTCHES, "at most {MAX_NOTCHES} notches");
            stages[len] = Biquad::notch(&spec, ts_s, method);
            len += 1;
        }
        Self { stages, len }
    }

    /// Number of notches.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the cascade has no notch (it is then the identity).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The notches.
    pub fn stages(&self) -> &[Biquad] {
        &self.stages[..self.len]
    }

    /// Stage `i` (< [`MAX_NOTCHES`]; beyond [`NotchCascade::len`] an identity slot).
    pub fn stage_mut(&mut self, i: usize) -> &mut Biquad {
        &mut self.stages[i]
    }

    /// One sample through every notch.
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        let mut y = x;
        for stage in &mut self.stages[..self.len] {
            y = stage.process(y);
        }
        y
    }

    /// Clears every notch's memory.
    pub fn reset(&mut self) {
        for stage in &mut self.stages {
            stage.reset();
        }
    }

    /// The cascade's discrete frequency response at `freq_hz`.
    pub fn frequency_response(&self, freq_hz: f64, ts_s: f64) -> Complex<f64> {
        self.stages().iter().fold(Complex::new(1.0, 0.0), |h, s| {
            h * s.frequency_response(freq_hz, ts_s)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::NotchesConfig;

    const TS: f64 = 25e-6;
    const METHODS: [NotchDiscretization; 2] = [
        NotchDiscretization::TustinPrewarped,
        NotchDiscretization::MatchedPoleZero,
    ];

    fn db(h: Complex<f64>) -> f64 {
        20.0 * h.norm().log10()
    }

    fn default_specs() -> Vec<NotchSpec> {
        let n = NotchesConfig::default();
        n.vcm.into_iter().chain(n.pzt).collect()
    }

    #[test]
    fn each_default_notch_attenuates_its_centre_by_at_least_20_db() {
        // The continuous notch's depth is ζ1/ζ2: 0.004/0.05 = −21.9 dB.
        // Pre-warped Tustin reproduces it exactly at the centre; matched poles/zeros is
        // within a fraction of a dB at these ωTs (≤ 1.4 rad). Both must clear 20 dB.
        for method in METHODS {
            for spec in default_specs() {
                let q = Biquad::notch(&spec, TS, method);
                let att = db(q.frequency_response(spec.freq_hz, TS));
                assert!(att < -20.0, "{method:?} {spec:?}: {att} dB");
            }
        }
    }

    #[test]
    fn prewarped_tustin_notch_depth_equals_the_continuous_zeta_ratio() {
        // At the pre-warp frequency the bilinear map is exact: |H| = ζ1/ζ2 to rounding
        // (1e-9 relative covers the tan and the coefficient arithmetic).
        for spec in default_specs() {
            let q = Biquad::notch(&spec, TS, NotchDiscretization::TustinPrewarped);
            let h = q.frequency_response(spec.freq_hz, TS).norm();
            approx::assert_relative_eq!(h, spec.zeta1 / spec.zeta2, max_relative = 1e-9);
        }
    }

    #[test]
    fn notches_have_unit_dc_gain_and_near_unit_gain_far_away() {
        // DC: exactly 1 by construction (to rounding, 1e-12). A decade below the centre
        // the continuous notch deviates by about 2(ζ2−ζ1)·(ω/ω0)² ≈ 0.5 %; allow 0.1 dB.
        for method in METHODS {
            for spec in default_specs() {
                let q = Biquad::notch(&spec, TS, method);
                approx::assert_relative_eq!(
                    q.frequency_response(0.0, TS).norm(),
                    1.0,
                    max_relative = 1e-12
                );
                let low = db(q.frequency_response(spec.freq_hz / 10.0, TS));
                assert!(low.abs() < 0.1, "{method:?} {spec:?}: {low} dB at f0/10");
            }
        }
    }

    #[test]
    fn the_time_domain_filter_agrees_with_its_frequency_response() {
        // Drive the cascade with a sinusoid at a frequency with an integer number of
        // samples per period (5 kHz: 8 samples), let the transient die (poles at
        // |z| = exp(−ζ2 ω Ts) ≈ 0.85 per sample: 2000 samples is far beyond), and
        // compare the amplitude with |H|; a DFT over whole periods is exact, so 1e-9.
        let n = NotchesConfig::default();
        let mut cascade = NotchCascade::new(&n.pzt, TS, NotchDiscretization::TustinPrewarped);
        let f = 5000.0;
        let w = 2.0 * PI * f * TS;
        let (mut re, mut im) = (0.0, 0.0);
        let total = 2000 + 800;
        for k in 0..total {
            let y = cascade.process((w * k as f64).sin());
            if k >= 2000 {
                re += y * (w * k as f64).sin();
                im += y * (w * k as f64).cos();
            }
        }
        let amp = 2.0 * (re * re + im * im).sqrt() / 800.0;
        let expected = cascade.frequency_response(f, TS).norm();
        approx::assert_relative_eq!(amp, expected, max_relative = 1e-9);
    }

    #[test]
    fn a_split_notch_is_two_notches_either_side_of_its_centre() {
        // The cascade of a split entry is exactly the cascade of its two halves, and
        // both halves attenuate by the full ζ1/ζ2 at their own centres (Tustin is exact
        // at its pre-warp frequency: 1e-9); the centre still gets more than 6 dB.
        let split = NotchSpec {
            freq_hz: 6800.0,
            zeta1: 0.004,
            zeta2: 0.05,
            split_pct: 3.5,
        };
        let halves: Vec<NotchSpec> = split.stages().into_iter().flatten().collect();
        assert_eq!(halves.len(), 2);
        assert_eq!(halves[0].freq_hz, 6800.0 * (1.0 - 0.035));
        assert_eq!(halves[1].freq_hz, 6800.0 * (1.0 + 0.035));
        let m = NotchDiscretization::TustinPrewarped;
        let a = NotchCascade::new(&[split], TS, m);
        let b = NotchCascade::new(&halves, TS, m);
        assert_eq!(a, b);
        for h in &halves {
            let q = Biquad::notch(h, TS, m)
                .frequency_response(h.freq_hz, TS)
                .norm();
            approx::assert_relative_eq!(q, 0.004 / 0.05, max_relative = 1e-9);
        }
        assert!(db(a.frequency_response(6800.0, TS)) < -6.0);
    }

    #[test]
    fn an_empty_cascade_is_the_identity() {
        let mut c = NotchCascade::new(&[], TS, NotchDiscretization::TustinPrewarped);
        assert!(c.is_empty());
        for x in [0.3, -1.2, 7.0] {
            assert_eq!(c.process(x), x);
        }
    }
}
