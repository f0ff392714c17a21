//! The state estimator (eq. 8) of x̂ = [ŷV, ẏV, ŷP, ẏP] for the nominal compensated
//! plant, as an exact discrete current estimator with the computation delay modelled.
//!
//! Continuous model (eq. 2–4): A_D = blockdiag(A1, A2), B_D = blockdiag(B1, B2),
//! `C_D = [1, 0, 1, 0]`, `A1 = [[0,1],[0,0]]`, `B1 = [0,b1]ᵀ`, `A2 = [[0,1],[a1,a2]]`, `B2 = [0,b2]ᵀ`.
//!
//! Discrete model with the delay: the drive applies command k at t_k + Td and the previous
//! command on [t_k, t_k + Td), so exactly
//! x_{k+1} = Φ x_k + Γ_old u_{k−1} + Γ_new u_k, Φ = e^{A Ts},
//! Γ_new = ∫_0^{Ts−Td} e^{Aτ}dτ B, Γ_old = e^{A(Ts−Td)} ∫_0^{Td} e^{Aτ}dτ B.
//! These come from the matrix exponential of the augmented matrix [[A, B], [0, 0]] (never
//! Euler), computed on a balanced state scaling.
//!
//! Current estimator: x̂_k = x̄_k + M (y_k − C x̄_k); x̄_{k+1} = Φ x̂_k + Γ_old u_{k−1} +
//! Γ_new u_k. Over a link delay of D whole periods (command k acts from t_k + Td + D·Ts)
//! the same holds with u_{k−D−1} and u_{k−D} in place of u_{k−1} and u_k, and the law's
//! prediction spans Td + D·Ts with the commands still in flight ([`Estimator::predict`]). The paper's continuous gain L fixes the error poles (of A_D − L C_D: 3.14 kHz
//! ζ 0.92 and 5.76 kHz ζ 0.89); they are mapped by z = exp(s·Ts) and placed on (Φ, C) by
//! Ackermann's formula, giving L_p with eig(Φ − L_p C) = those z, and M = Φ⁻¹ L_p so that
//! Φ − Φ M C = Φ − L_p C. The input u is the saturated law output before the notches:
//! the estimator models the compensated plant.

use nalgebra::{Complex, Matrix4, Matrix4x2, RowVector4, SMatrix, Vector2, Vector4};

use crate::config::{ControllerConfigError, NominalPlantConfig};

/// The estimator's state, [yV µm, ẏV µm/s, yP µm, ẏP µm/s].
pub type State = Vector4<f64>;
/// The saturated law outputs [u1 V, u2 V].
pub type Input = Vector2<f64>;

/// The continuous nominal model (A_D, B_D, C_D) of eq. 2–4 and 8.
pub fn nominal_model(p: &NominalPlantConfig) -> (Matrix4<f64>, Matrix4x2<f64>, RowVector4<f64>) {
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
        0.0, 0.0, p.a1_per_s2, p.a2_per_s,
    );
    let mut b = Matrix4x2::zeros();
    b[(1, 0)] = p.b1_um_per_v_s2;
    b[(3, 1)] = p.b2_um_per_v_s2;
    (a, b, RowVector4::new(1.0, 0.0, 1.0, 0.0))
}

/// e^{A t} and ∫_0^t e^{Aτ}dτ B from the exponential of the augmented matrix, on the
/// balanced coordinates x = D x̃, D = diag(1, d, 1, d), d = `velocity_scale` (√|a1| puts
/// every entry of D⁻¹ A t near ω t, so the exponential's scaling-and-squaring needs few
/// squarings instead of the ~15 that |a1| t ≈ 1.5e4 would).
fn zoh(
    a: &Matrix4<f64>,
    b: &Matrix4x2<f64>,
    t_s: f64,
    velocity_scale: f64,
) -> (Matrix4<f64>, Matrix4x2<f64>) {
    let d = Vector4::new(1.0, velocity_scale, 1.0, velocity_scale);
    let mut aug = SMatrix::<f64, 6, 6>::zeros();
    for i in 0..4 {
        for j in 0..4 {
            aug[(i, j)] = a[(i, j)] * d[j] / d[i] * t_s;
        }
        for j in 0..2 {
            aug[(i, 4 + j)] = b[(i, j)] / d[i] * t_s;
        }
    }
    let e = aug.exp();
    let mut phi = Matrix4::zeros();
    let mut gamma = Matrix4x2::zeros();
    for i in 0..4 {
        for j in 0..4 {
            phi[(i, j)] = e[(i, j)] * d[i] / d[j];
        }
        for j in 0..2 {
            gamma[(i, j)] = e[(i, 4 + j)] * d[i];
        }
    }
    (phi, gamma)
}

/// The exact sampled model of the nominal plant with the computation delay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DelayedZoh {
    /// Φ = e^{A Ts}.
    pub phi: Matrix4<f64>,
    /// Γ_old = e^{A(Ts−Td)} ∫_0^{Td} e^{Aτ}dτ B: effect of u_{k−1}, applied on [t_k, t_k+Td).
    pub gamma_old: Matrix4x2<f64>,
    /// Γ_new = ∫_0^{Ts−Td} e^{Aτ}dτ B: effect of u_k, applied on [t_k+Td, t_{k+1}).
    pub gamma_new: Matrix4x2<f64>,
    /// e^{A Td}: state propagation to the instant the command takes effect.
    pub e_td: Matrix4<f64>,
    /// ∫_0^{Td} e^{Aτ}dτ B: the old command's effect up to that instant.
    pub gamma_td: Matrix4x2<f64>,
    /// Γ_old + Γ_new = ∫_0^{Ts} e^{Aτ}dτ B: the effect of one command held a whole period
    /// (from t_j + Td to t_{j+1} + Td), for the prediction over a link delay D.
    pub gamma_ts: Matrix4x2<f64>,
}

impl DelayedZoh {
    /// Discretizes (A, B) at `ts_s` with the delay `td_s` (0 ≤ Td < Ts).
    pub fn new(a: &Matrix4<f64>, b: &Matrix4x2<f64>, ts_s: f64, td_s: f64) -> Self {
        let scale = (-a[(3, 2)]).abs().sqrt().max(1.0);
        let (e_new, gamma_new) = zoh(a, b, ts_s - td_s, scale);
        let (e_td, gamma_td) = zoh(a, b, td_s, scale);
        let gamma_old = e_new * gamma_td;
        Self {
            phi: e_new * e_td,
            gamma_old,
            gamma_new,
            e_td,
            gamma_td,
            gamma_ts: gamma_old + gamma_new,
        }
    }
}

/// Eigenvalues of A − L C, ordered by increasing modulus, then by imaginary part.
pub fn continuous_poles(
    a: &Matrix4<f64>,
    l: &Vector4<f64>,
    c: &RowVector4<f64>,
) -> [Complex<f64>; 4] {
    let ev = (a - l * c).complex_eigenvalues();
    let mut poles = [ev[0], ev[1], ev[2], ev[3]];
    poles.sort_by(|x, y| x.norm().total_cmp(&y.norm()).then(x.im.total_cmp(&y.im)));
    poles
}

/// Ackermann's formula for an observer: the L_p with eig(Φ − L_p C) = `poles_z` (a set
/// closed under conjugation). `None` if (Φ, C) is not observable.
pub fn place_observer(
    phi: &Matrix4<f64>,
    c: &RowVector4<f64>,
    poles_z: &[Complex<f64>; 4],
) -> Option<Vector4<f64>> {
    // Coefficients of Π (z − z_i), highest power first after the leading 1.
    let mut coeffs = [
        Complex::new(1.0, 0.0),
        Complex::new(0.0, 0.0),
        Complex::new(0.0, 0.0),
        Complex::new(0.0, 0.0),
        Complex::new(0.0, 0.0),
    ];
    for (n, z) in poles_z.iter().enumerate() {
        for k in (1..=n + 1).rev() {
            coeffs[k] -= z * coeffs[k - 1];
        }
    }
    // p(Φ) by Horner, with the real parts (the imaginary parts cancel in conjugate pairs).
    let mut p_phi = Matrix4::identity();
    for coeff in &coeffs[1..] {
        p_phi = p_phi * phi + Matrix4::identity() * coeff.re;
    }
    let cp = c * phi;
    let cp2 = cp * phi;
    let cp3 = cp2 * phi;
    let mut obs = Matrix4::zeros();
    obs.set_row(0, c);
    obs.set_row(1, &cp);
    obs.set_row(2, &cp2);
    obs.set_row(3, &cp3);
    let obs_inv = obs.try_inverse()?;
    let lp = p_phi * obs_inv.column(3);
    lp.iter().all(|v| v.is_finite()).then_some(lp)
}

/// The discrete current estimator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimator {
    zoh: DelayedZoh,
    c: RowVector4<f64>,
    /// Measurement-update gain M.
    m: Vector4<f64>,
    /// Prediction-form gain L_p = Φ M.
    lp: Vector4<f64>,
    poles_s: [Complex<f64>; 4],
    poles_z: [Complex<f64>; 4],
    /// Prior estimate x̄_k.
    x_bar: State,
}

impl Estimator {
    /// The estimator for the nominal plant `plant`, sampled at `ts_s` with delay `td_s`,
    /// whose error poles are those of the paper's continuous gain `l_continuous`, mapped.
    pub fn new(
        plant: &NominalPlantConfig,
        ts_s: f64,
        td_s: f64,
        l_continuous: [f64; 4],
    ) -> Result<Self, ControllerConfigError> {
        let (a, b, c) = nominal_model(plant);
        let poles_s = continuous_poles(&a, &Vector4::from(l_continuous), &c);
        if let Some(bad) = poles_s.iter().find(|p| p.re >= 0.0 || p.re.is_nan()) {
            return Err(ControllerConfigError::UnstableEstimator {
                field: "estimator.l_continuous".to_owned(),
                value: l_continuous,
                pole_re: bad.re,
                pole_im: bad.im,
            });
        }
        let poles_z = poles_s.map(|s| (s * ts_s).exp());
        let zoh = DelayedZoh::new(&a, &b, ts_s, td_s);
        let not_observable = || ControllerConfigError::NotObservable {
            field: "plant".to_owned(),
        };
        let lp = place_observer(&zoh.phi, &c, &poles_z).ok_or_else(not_observable)?;
        let m = zoh.phi.try_inverse().ok_or_else(not_observable)? * lp;
        Ok(Self {
            zoh,
            c,
            m,
            lp,
            poles_s,
            poles_z,
            x_bar: State::zeros(),
        })
    }

    /// The sampled model.
    pub fn model(&self) -> &DelayedZoh {
        &self.zoh
    }

    /// The measurement-update gain M.
    pub fn gain_m(&self) -> Vector4<f64> {
        self.m
    }

    /// The prediction-form gain L_p = Φ M.
    pub fn gain_lp(&self) -> Vector4<f64> {
        self.lp
    }

    /// The continuous error poles (of A_D − L C_D) [1/s, rad/s].
    pub fn poles_continuous(&self) -> [Complex<f64>; 4] {
        self.poles_s
    }

    /// The discrete error poles exp(s·Ts).
    pub fn poles_discrete(&self) -> [Complex<f64>; 4] {
        self.poles_z
    }

    /// Measurement update: x̂_k = x̄_k + M (y_k − C x̄_k).
    #[inline]
    pub fn measure(&self, y_um: f64) -> State {
        let innovation = y_um - (self.c * self.x_bar)[0];
        self.x_bar + self.m * innovation
    }

    /// The state at t_k + Td + D·Ts, when the command computed now takes effect, from the
    /// D + 1 commands still in flight, newest first: `in_flight[j]` = u_{k−1−j}, so
    /// `in_flight[D]` = u_{k−D−1} acts on [t_k, t_k + Td) and each u_{k−D+i} for one whole
    /// period after it:
    /// x = e^{A Td} x̂_k + (∫_0^{Td} e^{Aτ}dτ B) u_{k−D−1}, then D times
    /// x ← Φ x + (∫_0^{Ts} e^{Aτ}dτ B) u_j for j = k−D … k−1.
    /// With D = 0 (`in_flight` = [u_{k−1}]) this is e^{A Td} x̂_k + (∫_0^{Td}) u_{k−1}.
    #[inline]
    pub fn predict(&self, x_hat: &State, in_flight: &[Input]) -> State {
        let d = in_flight.len() - 1;
        let mut x = self.zoh.e_td * x_hat + self.zoh.gamma_td * in_flight[d];
        for u in in_flight[..d].iter().rev() {
            x = self.zoh.phi * x + self.zoh.gamma_ts * u;
        }
        x
    }

    /// Time update: x̄_{k+1} = Φ x̂_k + Γ_old u_old + Γ_new u_new, where u_old acts on
    /// [t_k, t_k + Td) and u_new on [t_k + Td, t_{k+1}) (u_{k−1} and u_k with D = 0;
    /// u_{k−D−1} and u_{k−D} over a link delay D).
    #[inline]
    pub fn time_update(&mut self, x_hat: &State, u_old: &Input, u_new: &Input) {
        self.x_bar = self.zoh.phi * x_hat + self.zoh.gamma_old * u_old + self.zoh.gamma_new * u_new;
    }

    /// The prior estimate x̄_k corrected for a command that did not take effect at the
    /// last period's t + Td: `du` is what acted minus what the time update took
    /// (x̄_k += Γ_new du).
    pub fn correct_taking_effect(&mut self, du: &Input) {
        self.x_bar += self.zoh.gamma_new * du;
    }

    /// The prior estimate x̄_k for the coming sample.
    pub fn prior(&self) -> State {
        self.x_bar
    }

    /// Sets the prior estimate (the initial guess of the state).
    pub fn set_prior(&mut self, x: State) {
        self.x_bar = x;
    }
}
