//! The whole controller of the paper's Fig. 3: estimator → PTOS (VCM) and CNF (PZT) →
//! saturation → notches → actuators, one [`Controller::step`] per sample.

use nalgebra::Complex;

use crate::adaptive::AdaptiveNotches;
use crate::cnf;
use crate::config::{ControllerConfig, ControllerConfigError, Mode};
use crate::estimator::{Estimator, Input};
use crate::notch::NotchCascade;
use crate::ptos::{saturate, Ptos};
use crate::schedule;

/// The controller's current gains (they change with ζ1 at each seek), for tests and
/// reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// The VCM damping ratio ζ1 in force (eq. 36).
    pub zeta1: f64,
    /// PTOS k1 [V/µm] (eq. 14).
    pub k1: f64,
    /// PTOS k2 [V·s/µm] (eq. 14).
    pub k2: f64,
    /// PTOS acceleration discount factor α (eq. 12).
    pub alpha: f64,
    /// PTOS linear region yl \[µm\] (eq. 13).
    pub yl_um: f64,
    /// CNF linear gain F = [f1 V/µm, f2 V·s/µm] (eq. 17).
    pub f: [f64; 2],
    /// CNF nonlinear gain H = [h1 V/µm, h2 V·s/µm] (eq. 22).
    pub h: [f64; 2],
    /// β of γ in force [1/µm] (eq. 40).
    pub beta_per_um: f64,
    /// Discrete current-estimator gain M (x̂ = x̄ + M (y − C x̄)).
    pub estimator_m: [f64; 4],
    /// Its prediction form L_p = Φ M (error poles: eig(Φ − L_p C)).
    pub estimator_lp: [f64; 4],
    /// Continuous estimator poles, eigenvalues of A_D − L C_D [1/s].
    pub estimator_poles_s: [Complex<f64>; 4],
    /// Discrete estimator poles, exp(s·Ts).
    pub estimator_poles_z: [Complex<f64>; 4],
}

/// What one sample produces: the commands to send (after the notches) and telemetry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOutput {
    /// VCM command F_V(z)·sat(u1) \[V\].
    pub u_vcm_v: f64,
    /// PZT command F_P(z)·sat(u2) \[V\]; exactly 0.0 in [`Mode::VcmOnly`].
    pub u_pzt_v: f64,
    /// The controller's view of this sample.
    pub telemetry: Telemetry,
}

/// The controller's internal view of one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Telemetry {
    /// Reference yr \[µm\].
    pub yr_um: f64,
    /// Estimated VCM position ŷV at t_k (after the measurement update) \[µm\].
    pub yv_hat_um: f64,
    /// Estimated VCM velocity at t_k [µm/s].
    pub vv_hat_um_per_s: f64,
    /// Estimated PZT position ŷP at t_k \[µm\].
    pub yp_hat_um: f64,
    /// Estimated PZT velocity at t_k [µm/s].
    pub vp_hat_um_per_s: f64,
    /// γ used by the CNF law (eq. 35); 0 in [`Mode::VcmOnly`], where the PZT law is off.
    pub gamma: f64,
    /// ζ1 in force (eq. 36).
    pub zeta1: f64,
    /// Saturated VCM law output sat(u1), before the notch \[V\].
    pub u1_law_v: f64,
    /// Saturated PZT law output sat(u2), before the notch \[V\].
    pub u2_law_v: f64,
}

impl Telemetry {
    /// The telemetry of a law that reports only its reference `yr_um`: every estimate,
    /// γ, ζ1 and law output 0 (a law of your own fills what it has).
    pub fn of_reference(yr_um: f64) -> Self {
        Self {
            yr_um,
            yv_hat_um: 0.0,
            vv_hat_um_per_s: 0.0,
            yp_hat_um: 0.0,
            vp_hat_um_per_s: 0.0,
            gamma: 0.0,
            zeta1: 0.0,
            u1_law_v: 0.0,
            u2_law_v: 0.0,
        }
    }
}

impl ControlOutput {
    /// A single-stage answer: `u_vcm_v` on the VCM, exactly 0 V on the PZT.
    pub fn vcm_only(u_vcm_v: f64, telemetry: Telemetry) -> Self {
        Self {
            u_vcm_v,
            u_pzt_v: 0.0,
            telemetry,
        }
    }
}

/// Parameters fixed at construction.
#[derive(Clone, Debug)]
struct Fixed {
    cfg: ControllerConfig,
    f: [f64; 2],
    estimator: Estimator,
    notch_vcm: NotchCascade,
    notch_pzt: NotchCascade,
}

/// Why a reference change was refused.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum SeekError {
    /// The target is NaN or infinite.
    #[error(
        "seek target yr_um = {yr_um} is not a finite position in µm (allowed: any finite value)"
    )]
    NotFinite {
        /// The refused target, µm.
        yr_um: f64,
    },
}

/// The paper's dual-stage controller (Fig. 3).
///
/// Call [`Controller::seek`] to change the reference and [`Controller::step`] once per
/// sample with the measured head position. A step allocates nothing and takes no lock.
#[derive(Clone, Debug)]
pub struct Controller {
    fixed: Fixed,
    estimator: Estimator,
    notch_vcm: NotchCascade,
    notch_pzt: NotchCascade,
    ptos: Ptos,
    gains: Gains,
    yr_um: f64,
    in_flight: InFlight,
    gamma_override: Option<f64>,
    /// `[adaptive]`: the identification that moves the notches (`None`: off).
    adaptive: Option<AdaptiveNotches>,
}

/// The law outputs still in flight to the drive, newest first: `u[j]` = u_{k−1−j} for
/// j = 0..=D, where D is the link delay (`timing.delay_periods`); a fixed array, so a
/// step allocates nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
struct InFlight {
    /// u_{k−1}, …, u_{k−D−1}, and one more: the command a hold repeats.
    u: [Input; node_runtime::MAX_DELAY_PERIODS as usize + 2],
    d: usize,
}

impl InFlight {
    fn new(delay_periods: u32) -> Self {
        Self {
            u: [Input::zeros(); node_runtime::MAX_DELAY_PERIODS as usize + 2],
            d: delay_periods as usize,
        }
    }

    /// u_{k−1}, …, u_{k−D−1}.
    #[inline]
    fn all(&self) -> &[Input] {
        &self.u[..=self.d]
    }

    /// The command acting on [t_k, t_k + Td): u_{k−D−1}.
    #[inline]
    fn acting(&self) -> Input {
        self.u[self.d]
    }

    /// The command taking effect at t_k + Td: u_{k−D}, or `new` (u_k) with D = 0.
    #[inline]
    fn taking_effect(&self, new: &Input) -> Input {
        if self.d == 0 {
            *new
        } else {
            self.u[self.d - 1]
        }
    }

    /// The newest sent, u_{k−1}.
    #[inline]
    fn newest(&self) -> Input {
        self.u[0]
    }

    /// u_k was sent: it becomes u[0], the oldest leaves.
    #[inline]
    fn push(&mut self, u: Input) {
        self.u.copy_within(0..=self.d, 1);
        self.u[0] = u;
    }
}

impl Controller {
    /// Validates `cfg` (see [`ControllerConfig::validate`], plus the estimator's
    /// stability, one of the paper's modes, and no `[user_law]` parameters: those are
    /// another law's) and builds the controller at rest, tracking yr = 0 with
    /// ζ1 = `schedule.track_following_zeta1` and β = `cnf.beta_small_per_um`.
    pub fn new(cfg: &ControllerConfig) -> Result<Self, ControllerConfigError> {
        cfg.validate()?;
        // `mode = "decoupled"` is another law's (`crate::law::BuiltinLaw` picks it).
        cfg.check_mode("the paper's controller", &Mode::PAPER)?;
        // A file written for a law of the user's own is not this controller's.
        cfg.check_user_law_names("the paper's controller", &[])?;
        let p = &cfg.plant;
        let ts = cfg.timing.ts_s;
        let estimator = Estimator::new(p, ts, cfg.timing.td_s, cfg.estimator.l_continuous)?;
        // Validation makes a2 < 0, so A2 is Hurwitz and the Lyapunov solution unique.
        let f = cnf::state_feedback_f(
            p.a1_per_s2,
            p.a2_per_s,
            p.b2_um_per_v_s2,
            cfg.cnf.q1,
            cfg.cnf.q2,
        )
        .ok_or_else(|| ControllerConfigError::OutOfRange {
            field: "plant.a2_per_s".to_owned(),
            value: p.a2_per_s,
            allowed: "< 0 (A2 Hurwitz, eq. 18)".to_owned(),
        })?;
        let method = cfg.notches.method;
        let fixed = Fixed {
            cfg: cfg.clone(),
            f,
            estimator,
            notch_vcm: NotchCascade::new(&cfg.notches.vcm, ts, method),
            notch_pzt: NotchCascade::new(&cfg.notches.pzt, ts, method),
        };
        let zeta1 = cfg.schedule.track_following_zeta1;
        let beta = cfg.cnf.beta_small_per_um;
        let ptos = Self::ptos_for(cfg, zeta1);
        let gains = Self::gains_for(&fixed, &ptos, zeta1, beta);
        Ok(Self {
            estimator: fixed.estimator,
            notch_vcm: fixed.notch_vcm,
            notch_pzt: fixed.notch_pzt,
            fixed,
            ptos,
            gains,
            yr_um: 0.0,
            in_flight: InFlight::new(cfg.timing.delay_periods),
            gamma_override: None,
            adaptive: AdaptiveNotches::new(cfg),
        })
    }

    fn ptos_for(cfg: &ControllerConfig, zeta1: f64) -> Ptos {
        Ptos::new(
            cfg.plant.b1_um_per_v_s2,
            cfg.ptos.omega1_hz,
            zeta1,
            cfg.ptos.u1_max_v,
        )
    }

    fn gains_for(fixed: &Fixed, ptos: &Ptos, zeta1: f64, beta_per_um: f64) -> Gains {
        let p = &fixed.cfg.plant;
        let h = cnf::composite_gain_h(
            p.a1_per_s2,
            p.a2_per_s,
            p.b1_um_per_v_s2,
            p.b2_um_per_v_s2,
            fixed.f,
            ptos.k1,
            ptos.k2,
        );
        let est = &fixed.estimator;
        Gains {
            zeta1,
            k1: ptos.k1,
            k2: ptos.k2,
            alpha: ptos.alpha,
            yl_um: ptos.yl_um,
            f: fixed.f,
            h,
            beta_per_um,
            estimator_m: est.gain_m().into(),
            estimator_lp: est.gain_lp().into(),
            estimator_poles_s: est.poles_continuous(),
            estimator_poles_z: est.poles_discrete(),
        }
    }

    /// Sets a new absolute target `yr_um`, taking effect at the next [`Controller::step`].
    ///
    /// The seek length |yr_new − yr_old| picks ζ1 (eq. 36, per the mode) and β (eq. 40), or
    /// both from `schedule.table` when one is given,
    /// which stay until the next seek; k2, α and H are recomputed for that ζ1. A
    /// non-finite target is refused with [`SeekError::NotFinite`] and changes nothing
    /// (the reference and gains keep their values), so a bad request never moves the head.
    pub fn seek(&mut self, yr_um: f64) -> Result<(), SeekError> {
        if !yr_um.is_finite() {
            return Err(SeekError::NotFinite { yr_um });
        }
        let cfg = &self.fixed.cfg;
        let len = (yr_um - self.yr_um).abs();
        let (zeta1, beta) = schedule::for_seek(&cfg.schedule, &cfg.cnf, cfg.mode, len);
        self.ptos = Self::ptos_for(cfg, zeta1);
        self.gains = Self::gains_for(&self.fixed, &self.ptos, zeta1, beta);
        self.yr_um = yr_um;
        if let Some(a) = self.adaptive.as_mut() {
            a.on_seek(&mut self.notch_vcm, &mut self.notch_pzt);
        }
        Ok(())
    }

    /// One sample: the measured head position y = yV + yP \[µm\] in, both commands out.
    ///
    /// Measurement update, prediction to t_k + Td + D·Ts (if `predict_delay`), PTOS (eq. 9) and
    /// CNF (eq. 23) on that state, saturation, estimator time update with the saturated
    /// law outputs, then the notches (eq. 1).
    pub fn step(&mut self, y_meas_um: f64) -> ControlOutput {
        if let Some(a) = self.adaptive.as_mut() {
            a.observe(y_meas_um, &mut self.notch_vcm, &mut self.notch_pzt);
        }
        let cfg = &self.fixed.cfg;
        let x_hat = self.estimator.measure(y_meas_um);
        let x = if cfg.predict_delay {
            self.estimator.predict(&x_hat, self.in_flight.all())
        } else {
            x_hat
        };
        let yr = self.yr_um;

        let u1 = self.ptos.law(yr - x[0], x[1]);
        // `Controller::new` refuses every mode but the paper's three.
        let pzt_on = cfg.mode != Mode::VcmOnly;
        let (u2, gamma) = if pzt_on {
            // γ from the estimated head position at the prediction instant: the
            // measured y is a sample old by then, and the law acts on the same
            // predicted state.
            let gamma = self
                .gamma_override
                .unwrap_or_else(|| cnf::gamma(self.gains.beta_per_um, x[0] + x[2], yr));
            let u = cnf::law(
                self.gains.f,
                self.gains.h,
                gamma,
                [x[0], x[1]],
                [x[2], x[3]],
                yr,
            );
            (saturate(u, cfg.cnf.u2_max_v), gamma)
        } else {
            (0.0, 0.0)
        };
        let u = Input::new(u1, u2);
        let (u_old, u_new) = (self.in_flight.acting(), self.in_flight.taking_effect(&u));
        self.estimator.time_update(&x_hat, &u_old, &u_new);
        self.in_flight.push(u);

        let mut u_vcm_v = self.notch_vcm.process(u1);
        let mut u_pzt_v = if pzt_on {
            self.notch_pzt.process(u2)
        } else {
            0.0
        };
        if let Some(a) = self.adaptive.as_mut() {
            // VCM only: the PZT gets no command, so no excitation either.
            let w = a.excitation(pzt_on);
            u_vcm_v += w[0];
            u_pzt_v += w[1];
            a.sent(u_vcm_v, u_pzt_v);
        }
        ControlOutput {
            u_vcm_v,
            u_pzt_v,
            telemetry: Telemetry {
                yr_um: yr,
                yv_hat_um: x_hat[0],
                vv_hat_um_per_s: x_hat[1],
                yp_hat_um: x_hat[2],
                vp_hat_um_per_s: x_hat[3],
                gamma,
                zeta1: self.gains.zeta1,
                u1_law_v: u1,
                u2_law_v: u2,
            },
        }
    }

    /// Advances the estimator over one sample without a measurement: one the servo
    /// never saw (it fell behind and the plant held the previous command), or one it
    /// refused at its edge (answered with the held command, or not at all while the
    /// drive still holds it). It is eq. 8 without its correction term l(y − C_D x̂):
    /// dx̂/dt = A_D x̂ + B_D sat(u), sampled exactly as the time update
    /// x̄_{k+1} = Φ x̄_k + (Γ_old + Γ_new) u_{k−1}, the previous law outputs held over
    /// the whole period (the prediction with the command last sent). The reference, the
    /// notches and the law are untouched; the next [`Controller::step`] corrects the
    /// prediction with its measurement as usual.
    ///
    /// Over a link delay D the drive applies the commands already in flight meanwhile
    /// (u_{k−D−1}, u_{k−D}), and D periods later it holds the last one it got: the
    /// unseen sample's slot in flight is that command again.
    pub fn coast(&mut self) {
        if let Some(a) = self.adaptive.as_mut() {
            a.unseen(&mut self.notch_vcm, &mut self.notch_pzt);
        }
        let x = self.estimator.prior();
        let held = self.in_flight.newest();
        let (u_old, u_new) = (self.in_flight.acting(), self.in_flight.taking_effect(&held));
        self.estimator.time_update(&x, &u_old, &u_new);
        self.in_flight.push(held);
    }

    /// Resynchronises the controller to a drive whose state it lost track of (a
    /// restarted plant, a drive that applied its own safe output instead of the commands,
    /// an outage longer than the estimator can bridge): the estimator's prior becomes
    /// x̄ = [`y_um`, `v_um_per_s`, 0, 0] (the whole head position on the VCM, the PZT at
    /// rest), the previous law outputs 0 and the notch memories empty (the amplifiers'
    /// state before this sample is not the one the commands left). The next
    /// [`Controller::step`] with the same `y_um` then has a zero innovation in eq. 8, so
    /// its estimate is exactly that state. The reference and the gains stay.
    ///
    /// The PZT at rest: a new plant starts there, and with 0 V on its amplifier (coast,
    /// retract, parked) the PZT (a1 = −1e9 s⁻², a2 = −3.1e4 s⁻¹: 5 kHz, ζ 0.49) settles
    /// to 0 within about 10 samples; any error is bounded by its ±0.5 µm stroke and
    /// corrected by the estimator at its 3–6 kHz poles.
    pub fn resync(&mut self, y_um: f64, v_um_per_s: f64) {
        self.estimator
            .set_prior(crate::estimator::State::new(y_um, v_um_per_s, 0.0, 0.0));
        self.in_flight = InFlight::new(self.fixed.cfg.timing.delay_periods);
        // Memories only: adapted notches stay where the identification put them; the
        // fits skip the data around the gap.
        self.notch_vcm.reset();
        self.notch_pzt.reset();
        if let Some(a) = self.adaptive.as_mut() {
            a.gap();
        }
    }

    /// The sample about to be stepped says that the drive did not apply the command due
    /// at the tick before it, and held the previous one (`wire::FLAG_HELD`). The
    /// estimator's prior took the command due, u_{k−1−D}, as taking effect at
    /// t_{k−1} + Td; the held one, u_{k−2−D}, acted instead: x̄_k += Γ_new (u_{k−2−D} −
    /// u_{k−1−D}), and the held command takes its slot in flight (it is what acts on
    /// [t_k, t_k + Td), and what a next hold repeats). In the law's terms, before the
    /// notches, as the estimator's model is. The adaptive notches' identification takes
    /// the held command as that tick's input too ([`AdaptiveNotches::held`]).
    pub fn note_held(&mut self) {
        let d = self.in_flight.d;
        let (sent, held) = (self.in_flight.u[d], self.in_flight.u[d + 1]);
        self.estimator.correct_taking_effect(&(held - sent));
        self.in_flight.u[d] = held;
        if let Some(a) = self.adaptive.as_mut() {
            a.held();
        }
    }

    /// The gains in force.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// The configuration the controller was built from.
    pub fn config(&self) -> &ControllerConfig {
        &self.fixed.cfg
    }

    /// The reference in force \[µm\].
    pub fn reference_um(&self) -> f64 {
        self.yr_um
    }

    /// Returns to the state right after [`Controller::new`]: estimate, previous command
    /// and notch memories zeroed, yr = 0, track-following gains, γ override cleared.
    pub fn reset(&mut self) {
        let cfg = &self.fixed.cfg;
        let zeta1 = cfg.schedule.track_following_zeta1;
        let beta = cfg.cnf.beta_small_per_um;
        self.estimator = self.fixed.estimator;
        self.notch_vcm = self.fixed.notch_vcm;
        self.notch_pzt = self.fixed.notch_pzt;
        self.ptos = Self::ptos_for(cfg, zeta1);
        self.gains = Self::gains_for(&self.fixed, &self.ptos, zeta1, beta);
        self.yr_um = 0.0;
        self.in_flight = InFlight::new(cfg.timing.delay_periods);
        self.gamma_override = None;
        self.adaptive = AdaptiveNotches::new(cfg);
    }

    /// The adaptive notches' identification (`None` unless `adaptive.enabled`).
    pub fn adaptive(&self) -> Option<&AdaptiveNotches> {
        self.adaptive.as_ref()
    }

    /// ANALYSIS HOOK, not part of the paper's controller: fixes γ of the CNF law (eq. 23)
    /// to the given value instead of exp(−β|y − yr|), or restores the law with `None`.
    ///
    /// With γ = 0 the loop from yr to y is the VCM loop G1 of eq. 33, with γ = 1 the PZT
    /// loop G2 of eq. 34 (in the linear region). Any finite value is used as given.
    /// Cleared by [`Controller::reset`]. Has no effect in [`Mode::VcmOnly`].
    pub fn set_gamma_override(&mut self, gamma: Option<f64>) {
        self.gamma_override = gamma;
    }

    /// ANALYSIS HOOK: sets the estimator's prior x̄ for the coming sample
    /// ([yV µm, ẏV µm/s, yP µm, ẏP µm/s]), e.g. to start it from a wrong guess.
    pub fn set_state_estimate(&mut self, x: [f64; 4]) {
        self.estimator.set_prior(x.into());
    }

    /// The estimator's prior x̄ for the coming sample ([yV, ẏV, yP, ẏP]).
    pub fn state_estimate(&self) -> [f64; 4] {
        self.estimator.prior().into()
    }
}
