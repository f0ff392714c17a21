//! Composite nonlinear feedback (CNF) for the PZT (eq. 15–23, 35, 40):
//! u2 = sat_ū2(F x2 + γ H [yV − yr, ẏV]ᵀ).
//!
//! - F = −B2ᵀ P with A2ᵀ P + P A2 = −Q, Q = diag(q1, q2) (eq. 17–19): a well-damped,
//!   fast PZT loop that is globally asymptotically stable under saturation.
//! - H = (1/b2)[a1 + b2 f1 + b1 k1, a2 + b2 f2 + b1 k2] (eq. 22): in the linear region the
//!   loop from yr to y is (1 − γ) G1 + γ G2 (eq. 32–34).
//! - γ = exp(−β |y − yr|) (eq. 35, 40): VCM-dominated far from the target, PZT-dominated
//!   near it.

use nalgebra::{Matrix2, Matrix3, Vector3};

/// Solves the 2×2 Lyapunov equation Aᵀ P + P A = −Q for symmetric P (eq. 18), as a
/// linear system in the three unknowns [p11, p12, p22]. `None` if A has eigenvalues
/// λi + λj = 0 (no unique solution).
pub fn lyapunov_2x2(a: &Matrix2<f64>, q: &Matrix2<f64>) -> Option<Matrix2<f64>> {
    let (a11, a12, a21, a22) = (a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)]);
    // Entries (1,1), (1,2), (2,2) of Aᵀ P + P A with P = [[p11, p12], [p12, p22]].
    let m = Matrix3::new(
        2.0 * a11,
        2.0 * a21,
        0.0,
        a12,
        a11 + a22,
        a21,
        0.0,
        2.0 * a12,
        2.0 * a22,
    );
    let rhs = -Vector3::new(q[(0, 0)], 0.5 * (q[(0, 1)] + q[(1, 0)]), q[(1, 1)]);
    let p = m.lu().solve(&rhs)?;
    if !p.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(Matrix2::new(p[0], p[1], p[1], p[2]))
}

/// The linear PZT feedback F = −B2ᵀ P (eq. 17, 20) for A2 = [[0, 1], [a1, a2]],
/// B2 = [0, b2]ᵀ, Q = diag(q1, q2). `None` if the Lyapunov equation has no unique
/// solution (a2 = 0).
pub fn state_feedback_f(a1: f64, a2: f64, b2: f64, q1: f64, q2: f64) -> Option<[f64; 2]> {
    let a = Matrix2::new(0.0, 1.0, a1, a2);
    let p = lyapunov_2x2(&a, &Matrix2::new(q1, 0.0, 0.0, q2))?;
    Some([-b2 * p[(1, 0)], -b2 * p[(1, 1)]])
}

/// The nonlinear gain H (eq. 22) for the PZT gains `f` and the VCM gains `k1`, `k2`.
pub fn composite_gain_h(
    a1: f64,
    a2: f64,
    b1: f64,
    b2: f64,
    f: [f64; 2],
    k1: f64,
    k2: f64,
) -> [f64; 2] {
    [
        (a1 + b2 * f[0] + b1 * k1) / b2,
        (a2 + b2 * f[1] + b1 * k2) / b2,
    ]
}

/// γ = exp(−β |y − yr|) (eq. 35, 40), in (0, 1].
#[inline]
pub fn gamma(beta_per_um: f64, y_um: f64, yr_um: f64) -> f64 {
    (-beta_per_um * (y_um - yr_um).abs()).exp()
}

/// The unsaturated CNF law `F x2 + γ H [yV − yr, ẏV]ᵀ` \[V\] (eq. 23), for the PZT state
/// `x2` = [yP, ẏP] and VCM state `x1` = [yV, ẏV].
#[inline]
pub fn law(f: [f64; 2], h: [f64; 2], gamma: f64, x1: [f64; 2], x2: [f64; 2], yr_um: f64) -> f64 {
    f[0] * x2[0] + f[1] * x2[1] + gamma * (h[0] * (x1[0] - yr_um) + h[1] * x1[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    const A1: f64 = -1.0e9;
    const A2: f64 = -3.1e4;
    const B1: f64 = 1.7e8;
    const B2: f64 = 4.3e8;

    #[test]
    fn lyapunov_solution_satisfies_the_equation_and_the_closed_form() {
        // Closed form for A2 = [[0,1],[a1,a2]], Q = diag(q1,q2): p12 = −q1/(2a1),
        // p22 = −(q2/2 + p12)/a2, p11 = −a1 p22 − a2 p12. LU on a 3×3 with entries from 1
        // to 1e9 loses a few digits at most: 1e-9 relative.
        let (q1, q2) = (1.3, 9e-9);
        let a = Matrix2::new(0.0, 1.0, A1, A2);
        let p = lyapunov_2x2(&a, &Matrix2::new(q1, 0.0, 0.0, q2)).unwrap();
        let p12 = -q1 / (2.0 * A1);
        let p22 = -(q2 / 2.0 + p12) / A2;
        let p11 = -A1 * p22 - A2 * p12;
        approx::assert_relative_eq!(p[(0, 1)], p12, max_relative = 1e-9);
        approx::assert_relative_eq!(p[(1, 1)], p22, max_relative = 1e-9);
        approx::assert_relative_eq!(p[(0, 0)], p11, max_relative = 1e-9);
        let residual = a.transpose() * p + p * a + Matrix2::new(q1, 0.0, 0.0, q2);
        assert!(residual.abs().max() < 1e-9 * q1, "{residual}");
    }

    #[test]
    fn f_matches_the_decoded_value_and_places_the_pzt_loop_at_5_33_khz() {
        // Decoded values are 4 and 3 significant digits: 0.05 % and 0.1 %.
        let f = state_feedback_f(A1, A2, B2, 1.3, 9e-9).unwrap();
        approx::assert_relative_eq!(f[0], -0.2795, max_relative = 5e-4);
        approx::assert_relative_eq!(f[1], -7.14e-5, max_relative = 1e-3);
        // A2 + B2 F = [[0,1],[a1 + b2 f1, a2 + b2 f2]]: ω² = −(a1 + b2 f1),
        // 2ζω = −(a2 + b2 f2). Paper-notes values to 3 digits: 0.2 % and 0.005.
        let w = (-(A1 + B2 * f[0])).sqrt();
        let zeta = -(A2 + B2 * f[1]) / (2.0 * w);
        approx::assert_relative_eq!(
            w / (2.0 * std::f64::consts::PI),
            5330.0,
            max_relative = 2e-3
        );
        assert!((zeta - 0.92).abs() < 5e-3, "ζ = {zeta}");
    }

    #[test]
    fn h_matches_the_decoded_value() {
        // H ≈ [−2.47, −1.435e-4 + 3.51e-5 ζ1]: 3–4 significant digits, 0.3 %.
        let f = state_feedback_f(A1, A2, B2, 1.3, 9e-9).unwrap();
        for zeta1 in [0.3, 0.9] {
            let w = 2.0 * std::f64::consts::PI * 1200.0;
            let (k1, k2) = (w * w / B1, 2.0 * w * zeta1 / B1);
            let h = composite_gain_h(A1, A2, B1, B2, f, k1, k2);
            approx::assert_relative_eq!(h[0], -2.47, max_relative = 3e-3);
            approx::assert_relative_eq!(h[1], -1.435e-4 + 3.51e-5 * zeta1, max_relative = 3e-3);
        }
    }

    #[test]
    fn lyapunov_without_a_unique_solution_is_reported() {
        // a2 = 0: eigenvalues ±j√(−a1) sum to zero.
        assert!(state_feedback_f(A1, 0.0, B2, 1.3, 9e-9).is_none());
    }

    #[test]
    fn gamma_is_one_on_target_and_decays_with_distance() {
        assert_eq!(gamma(5.0, 2.0, 2.0), 1.0);
        approx::assert_relative_eq!(gamma(0.5, 0.0, 2.0), (-1.0f64).exp(), max_relative = 1e-15);
        assert_eq!(gamma(5.0, 3.0, 2.0), gamma(5.0, 1.0, 2.0));
    }
}
