//! Proximate time-optimal servo (PTOS) for the VCM (eq. 9–14):
//! u1 = sat_ū1(k2 (f(e1) − ẏV)), e1 = yr − yV, with
//! f(e1) = (k1/k2) e1 for |e1| ≤ yl, else sgn(e1)(√(2 ū1 b1 α |e1|) − ū1/k2).

use std::f64::consts::PI;

/// The PTOS gains for one damping ratio ζ1, computed from the physical parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ptos {
    /// k1 = (2π ω1)²/b1 [V/µm] (eq. 14).
    pub k1: f64,
    /// k2 = 2 (2π ω1) ζ1/b1 [V·s/µm] (eq. 14).
    pub k2: f64,
    /// Acceleration discount factor α = 2 k1/(b1 k2²) = 1/(2ζ1²) (eq. 12).
    pub alpha: f64,
    /// Half-width of the linear region yl = ū1/k1 \[µm\] (eq. 13).
    pub yl_um: f64,
    /// Saturation level ū1 \[V\].
    pub u1_max_v: f64,
    /// √(2 ū1 b1 α), precomputed for the nonlinear branch [µm^½/s].
    sqrt_gain: f64,
    /// ū1/k2 [µm/s].
    offset_um_per_s: f64,
}

impl Ptos {
    /// The gains for plant gain `b1` [µm/(V·s²)], natural frequency `omega1_hz`,
    /// damping `zeta1` (> 0) and saturation `u1_max_v`.
    pub fn new(b1: f64, omega1_hz: f64, zeta1: f64, u1_max_v: f64) -> Self {
        let w = 2.0 * PI * omega1_hz;
        let k1 = w * w / b1;
        let k2 = 2.0 * w * zeta1 / b1;
        let alpha = 2.0 * k1 / (b1 * k2 * k2);
        Self {
            k1,
            k2,
            alpha,
            yl_um: u1_max_v / k1,
            u1_max_v,
            sqrt_gain: (2.0 * u1_max_v * b1 * alpha).sqrt(),
            offset_um_per_s: u1_max_v / k2,
        }
    }

    /// The velocity reference f(e1) [µm/s] (eq. 10); odd in `e1_um`.
    #[inline]
    pub fn f(&self, e1_um: f64) -> f64 {
        let mag = e1_um.abs();
        if mag <= self.yl_um {
            self.k1 / self.k2 * e1_um
        } else {
            (self.sqrt_gain * mag.sqrt() - self.offset_um_per_s).copysign(e1_um)
        }
    }

    /// The saturated law u1 \[V\] (eq. 9) for position error `e1_um` = yr − yV and VCM
    /// velocity `v_um_per_s`.
    #[inline]
    pub fn law(&self, e1_um: f64, v_um_per_s: f64) -> f64 {
        saturate(self.k2 * (self.f(e1_um) - v_um_per_s), self.u1_max_v)
    }
}

/// sat(u) = sgn(u) min(ū, |u|) (eq. 5); odd, so mirrored inputs give mirrored outputs.
#[inline]
pub fn saturate(u: f64, u_max: f64) -> f64 {
    if u.abs() > u_max {
        u_max.copysign(u)
    } else {
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper(zeta1: f64) -> Ptos {
        Ptos::new(1.7e8, 1200.0, zeta1, 3.0)
    }

    #[test]
    fn gains_match_the_decoded_values() {
        // Decoded to 3 significant digits in docs/paper-notes.md: 0.2 % relative covers
        // rounding of the last digit (0.334 ± 0.0005 is 0.15 %).
        for zeta1 in [0.3, 0.527, 0.9] {
            let p = paper(zeta1);
            approx::assert_relative_eq!(p.k1, 0.334, max_relative = 2e-3);
            approx::assert_relative_eq!(p.k2, 8.87e-5 * zeta1, max_relative = 2e-3);
            approx::assert_relative_eq!(p.yl_um, 8.97, max_relative = 2e-3);
            // α = 1/(2ζ1²) is an identity of eq. 12 and 14: rounding only.
            approx::assert_relative_eq!(p.alpha, 0.5 / (zeta1 * zeta1), max_relative = 1e-12);
        }
    }

    #[test]
    fn f_is_continuous_at_the_edge_of_the_linear_region() {
        // Both branches give ū1/k2 at |e1| = yl (eq. 12–13); the nonlinear branch
        // evaluates it as √(4ū1²/k2²) − ū1/k2, so only rounding separates them: 1e-9.
        for zeta1 in [0.003, 0.3, 0.9, 1.3] {
            let p = paper(zeta1);
            let inside = p.f(p.yl_um);
            let outside = p.f(p.yl_um * (1.0 + 1e-15));
            approx::assert_relative_eq!(inside, outside, max_relative = 1e-9);
            approx::assert_relative_eq!(inside, p.u1_max_v / p.k2, max_relative = 1e-12);
            // And the slope: f'(yl±) = k1/k2 on both sides (eq. 12), compared by finite
            // differences of step 1e-6 yl: the curvature error is O(1e-6) relative.
            let h = p.yl_um * 1e-6;
            let left = (p.f(p.yl_um) - p.f(p.yl_um - h)) / h;
            let right = (p.f(p.yl_um + h) - p.f(p.yl_um)) / h;
            approx::assert_relative_eq!(left, right, max_relative = 1e-5);
        }
    }

    #[test]
    fn f_and_the_law_are_odd_bit_for_bit() {
        let p = paper(0.527);
        for e in [0.0, 1e-3, 0.7, 8.97, 9.5, 20.0, 1e3] {
            assert_eq!(p.f(-e), -p.f(e), "f at {e}");
            for v in [0.0, 150.0, -3e4] {
                assert_eq!(p.law(-e, -v), -p.law(e, v), "law at {e}, {v}");
            }
        }
    }

    #[test]
    fn the_law_saturates_at_u1_max() {
        let p = paper(0.3);
        assert_eq!(p.law(50.0, 0.0), 3.0);
        assert_eq!(p.law(-50.0, 0.0), -3.0);
        // In the linear region it is k1 e1 − k2 v.
        approx::assert_relative_eq!(
            p.law(0.1, 100.0),
            p.k1 * 0.1 - p.k2 * 100.0,
            max_relative = 1e-12
        );
    }
}
