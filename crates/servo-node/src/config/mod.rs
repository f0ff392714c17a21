//! The controller's parameters: a raw serde structure read from TOML, with the paper's
//! values as defaults, and its validation.
//!
//! Every field has a default, so an empty TOML document is the paper's controller; unknown
//! fields are rejected. [`ControllerConfig::validate`] checks every value (finite, in
//! range, consistent with the others) and names the offending field by its dotted path;
//! [`crate::Controller::new`] runs it and then checks what only the derived quantities
//! reveal (an unstable estimator).

mod adaptive;
mod decoupled;
mod error;
mod safety;
mod user_law;
mod validate;

use serde::{Deserialize, Serialize};

pub use adaptive::AdaptiveConfig;
pub use decoupled::{DecoupledConfig, DecoupledSeek};
pub use error::ControllerConfigError;
pub use safety::{EdgeConfig, WriteGateConfig, MAX_HOLD_REFUSED_SAMPLES, MAX_ON_TRACK_SAMPLES};

/// Which controller runs: the paper's (§III) in one of its three modes, or the linear
/// decoupled master–slave law ([`crate::decoupled`]).
///
/// Files and command lines spell it `proposed`, `conventional`, `vcm-only`, `decoupled`:
/// the names of the contract's one table ([`wire::MODES`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
// A clap value for the node's command line only: the bare library has no clap.
#[cfg_attr(feature = "node", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The paper's proposed control: ζ1 scheduled on the seek length (eq. 36), CNF on the
    /// PZT with γ = exp(−β|y − yr|) (eq. 35, 40).
    Proposed,
    /// The paper's comparison: ζ1 = `schedule.conventional_zeta1` (0.9) for every seek,
    /// everything else as in [`Mode::Proposed`].
    Conventional,
    /// Single stage: the PZT command is held at exactly 0 V (the estimator still runs,
    /// with u2 = 0). The VCM uses ζ1 = `schedule.conventional_zeta1` on a seek, since there
    /// is no second stage to take up an overshoot.
    VcmOnly,
    /// Not the paper's: the industry's linear dual-stage baseline, the decoupled
    /// master–slave loop of [`crate::decoupled`] (its own `[decoupled]` section; the
    /// paper's `ptos`, `cnf`, `schedule` and `estimator` sections are not used).
    Decoupled,
}

impl Mode {
    /// Every mode.
    pub const ALL: [Mode; 4] = [
        Mode::Proposed,
        Mode::Conventional,
        Mode::VcmOnly,
        Mode::Decoupled,
    ];

    /// The modes of the paper's controller ([`crate::Controller`]); [`Mode::Decoupled`]
    /// is another law's.
    pub const PAPER: [Mode; 3] = [Mode::Proposed, Mode::Conventional, Mode::VcmOnly];

    /// The mode's code in `wire::ServoTelemetry::mode`.
    pub fn wire_code(self) -> u32 {
        match self {
            Mode::Proposed => wire::MODE_PROPOSED,
            Mode::Conventional => wire::MODE_CONVENTIONAL,
            Mode::VcmOnly => wire::MODE_VCM_ONLY,
            Mode::Decoupled => wire::MODE_DECOUPLED,
        }
    }

    /// The mode of a wire code (`None` for a code no mode has).
    pub fn from_wire_code(code: u32) -> Option<Mode> {
        Self::ALL.into_iter().find(|m| m.wire_code() == code)
    }

    /// The mode of a name as files and command lines spell it (`None` for a name no
    /// mode has), from the contract's table.
    pub fn from_name(name: &str) -> Option<Mode> {
        wire::mode_code(name).and_then(Self::from_wire_code)
    }

    /// The mode's name, from the contract's table: `proposed`, `conventional`,
    /// `vcm-only`, `decoupled`.
    pub fn as_str(self) -> &'static str {
        wire::mode_name(self.wire_code()).expect("every mode is in wire::MODES")
    }
}

impl core::fmt::Display for Mode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// All parameters of the controller. `Default` is the paper's controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Which controller runs. Default [`Mode::Proposed`].
    pub mode: Mode,
    /// Compute the law on the state predicted at the instant the command takes effect
    /// (t_k + Td) instead of on the estimate at t_k. Default `true`; without it the PZT
    /// loop loses about ω·Td (18° at 5 kHz with Td = 10 µs) of phase.
    pub predict_delay: bool,
    /// Sampling and computation delay.
    pub timing: TimingConfig,
    /// Nominal compensated plant (eq. 2–7), the estimator's and the laws' model.
    pub plant: NominalPlantConfig,
    /// PTOS law of the VCM (eq. 9–14).
    pub ptos: PtosConfig,
    /// Composite nonlinear feedback of the PZT (eq. 15–23, 35, 40).
    pub cnf: CnfConfig,
    /// The VCM damping schedule ζ1(yr) (eq. 36).
    pub schedule: ScheduleConfig,
    /// State estimator (eq. 8).
    pub estimator: EstimatorConfig,
    /// Resonance compensators (eq. 1).
    pub notches: NotchesConfig,
    /// What the servo refuses at its edge (not the paper's: failing safely).
    pub edge: EdgeConfig,
    /// The on-track (write-gate) flag (not the paper's: what a drive's firmware does).
    pub write_gate: WriteGateConfig,
    /// The decoupled master–slave law of [`Mode::Decoupled`] (not the paper's: the
    /// industry's linear baseline, [`crate::decoupled`]); the paper's controller ignores
    /// it, and it is validated with the rest.
    pub decoupled: DecoupledConfig,
    /// The parameters of a law of the user's own (`servo_node::law::ControlLaw`), by
    /// name, each a finite number; the law reads and checks them
    /// ([`ControllerConfig::user_law_value`], [`ControllerConfig::check_user_law_names`]).
    /// Empty by default; the paper's controller refuses a file that has any.
    pub user_law: std::collections::BTreeMap<String, f64>,
    /// Adaptive notches (not the paper's): identify each resonance and place its notch
    /// there. Default off (`enabled = false`); absent from a file that does not use it.
    #[serde(default, skip_serializing_if = "is_default")]
    pub adaptive: AdaptiveConfig,
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            mode: Mode::Proposed,
            predict_delay: true,
            timing: TimingConfig::default(),
            plant: NominalPlantConfig::default(),
            ptos: PtosConfig::default(),
            cnf: CnfConfig::default(),
            schedule: ScheduleConfig::default(),
            estimator: EstimatorConfig::default(),
            notches: NotchesConfig::default(),
            edge: EdgeConfig::default(),
            write_gate: WriteGateConfig::default(),
            decoupled: DecoupledConfig::default(),
            user_law: Default::default(),
            adaptive: AdaptiveConfig::default(),
        }
    }
}

/// Sampling period and computation delay.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingConfig {
    /// Sampling period Ts \[s\]. Default 25e-6 (the paper's 40 kHz).
    pub ts_s: f64,
    /// Computation delay Td \[s\]: command k acts from t_k + Td; the previous command acts on
    /// [t_k, t_k + Td). Allowed 0 ≤ Td < Ts. Default 10e-6 (RECONSTRUCTED: the paper does
    /// not state its DSP's delay; this is the emulated drive's default).
    pub td_s: f64,
    /// Link delay D [whole periods]: command k acts from t_k + Td + D·Ts (a board behind
    /// a network link; the emulated drive runs D = 0). The estimator predicts over the
    /// whole Td + D·Ts with the D commands still in flight, and the servo refuses a plant
    /// whose samples carry another D. Allowed 0..=8 (`node_runtime::MAX_DELAY_PERIODS`).
    /// Default 0.
    pub delay_periods: u32,
}

impl Default for TimingConfig {
    fn default() -> Self {
        Self {
            ts_s: 25e-6,
            td_s: 10e-6,
            delay_periods: 0,
        }
    }
}

impl TimingConfig {
    /// Ts, Td and D as `node_runtime::check_timing` compares them.
    pub fn loop_delay(&self) -> node_runtime::LoopDelay {
        node_runtime::LoopDelay::new(self.ts_s, self.td_s).with_delay_periods(self.delay_periods)
    }
}

/// Nominal plant after resonance compensation (eq. 2–7): ÿV = b1 u1,
/// ÿP = a1 yP + a2 ẏP + b2 u2.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NominalPlantConfig {
    /// VCM gain b1 [µm/(V·s²)], > 0. Default 1.7e8 (eq. 6).
    pub b1_um_per_v_s2: f64,
    /// PZT stiffness term a1 [1/s²], < 0 and with its mode √(−a1)/2π below Nyquist.
    /// Default −1.0e9 (eq. 6).
    pub a1_per_s2: f64,
    /// PZT damping term a2 [1/s], < 0 (A2 Hurwitz, eq. 18). Default −3.1e4 (eq. 6).
    pub a2_per_s: f64,
    /// PZT gain b2 [µm/(V·s²)], > 0. Default 4.3e8 (eq. 7).
    pub b2_um_per_v_s2: f64,
}

impl Default for NominalPlantConfig {
    fn default() -> Self {
        Self {
            b1_um_per_v_s2: 1.7e8,
            a1_per_s2: -1.0e9,
            a2_per_s: -3.1e4,
            b2_um_per_v_s2: 4.3e8,
        }
    }
}

/// PTOS law of the VCM (eq. 9–14).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PtosConfig {
    /// Natural frequency ω1 of the linear VCM loop \[Hz\] (eq. 14), in (0, Nyquist).
    /// Default 1200.
    pub omega1_hz: f64,
    /// Saturation level ū1 of the VCM law \[V\], > 0. Default 3 (eq. 7).
    pub u1_max_v: f64,
}

impl Default for PtosConfig {
    fn default() -> Self {
        Self {
            omega1_hz: 1200.0,
            u1_max_v: 3.0,
        }
    }
}

/// Composite nonlinear feedback of the PZT (eq. 15–23, 35, 40).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CnfConfig {
    /// Lyapunov weight q1 on the PZT position (eq. 19), > 0. Default 1.3.
    pub q1: f64,
    /// Lyapunov weight q2 on the PZT velocity (eq. 19), ≥ 0. Default 9e-9.
    pub q2: f64,
    /// Saturation level ū2 of the PZT law \[V\], > 0. Default 1.25 (eq. 7).
    pub u2_max_v: f64,
    /// β of γ = exp(−β|y − yr|) for seeks of length ≤ `beta_switch_um` [1/µm], ≥ 0.
    /// Default 0.5 (eq. 40).
    pub beta_small_per_um: f64,
    /// β for longer seeks [1/µm], ≥ 0. Default 5 (RECONSTRUCTED: unreadable in the paper;
    /// 5 reproduces the trend of its Table I on the nominal model).
    pub beta_large_per_um: f64,
    /// Seek length at which β switches \[µm\], ≥ 0. Default 0.5 (eq. 40).
    pub beta_switch_um: f64,
}

impl Default for CnfConfig {
    fn default() -> Self {
        Self {
            q1: 1.3,
            q2: 9e-9,
            u2_max_v: 1.25,
            beta_small_per_um: 0.5,
            beta_large_per_um: 5.0,
            beta_switch_um: 0.5,
        }
    }
}

/// The VCM damping schedule (eq. 36): ζ1 = `zeta1_small` for a seek length L ≤
/// `switch_um`, otherwise ζ1 = factor·(ln L + offset)/√(π² + (ln L + offset)²).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScheduleConfig {
    /// ζ1 for short seeks, > 0. Default 0.3 (eq. 36).
    pub zeta1_small: f64,
    /// Factor on the overshoot-matching damping, > 0. Default 1.3 (eq. 36).
    pub overshoot_factor: f64,
    /// Offset added to ln L [-] (ln of the stroke ratio; ln 2 ≈ 0.693). Default 0.7 (eq. 36).
    pub log_offset: f64,
    /// Seek length at which the schedule switches \[µm\]; must satisfy
    /// ln(switch) + offset > 0 so that ζ1 > 0 above it. Default 0.5 (eq. 36).
    pub switch_um: f64,
    /// ζ1 of the conventional control for every seek, > 0. Default 0.9 (§III).
    pub conventional_zeta1: f64,
    /// ζ1 before any seek (track following at yr = 0), > 0. Default 0.9 (RECONSTRUCTED:
    /// the paper does not say which damping its track-following run used).
    pub track_following_zeta1: f64,
    /// A tuned schedule in place of eq. 36 and eq. 40 for the proposed control: ζ1 and β
    /// per seek length, interpolated linearly in ln L between rows and held at the first
    /// and last rows outside them (see [`crate::schedule::for_seek`]). Lengths strictly
    /// increasing, at most [`MAX_SCHEDULE_ROWS`] rows. Default empty: the paper's
    /// schedule (`zeta1_small`, the formula, `cnf.beta_*`). Conventional and VCM-only
    /// control ignore it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub table: Vec<ScheduleRow>,
}

/// Most rows of a tuned schedule table.
pub const MAX_SCHEDULE_ROWS: usize = 1024;

/// One row of a tuned schedule ([`ScheduleConfig::table`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleRow {
    /// Seek length |yr_new − yr_old| \[µm\], > 0.
    pub length_um: f64,
    /// The VCM damping ζ1 at that length, > 0.
    pub zeta1: f64,
    /// β of γ = exp(−β|y − yr|) at that length [1/µm], >= 0.
    pub beta_per_um: f64,
}

impl Default for ScheduleConfig {
    fn default() -> Self {
        Self {
            zeta1_small: 0.3,
            overshoot_factor: 1.3,
            log_offset: 0.7,
            switch_um: 0.5,
            conventional_zeta1: 0.9,
            track_following_zeta1: 0.9,
            table: Vec::new(),
        }
    }
}

/// State estimator (eq. 8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// The paper's continuous estimator gain L = [l1, l2, l3, l4]ᵀ, units
    /// [1/s, 1/s², 1/s, 1/s²]. Its poles (of A_D − L C_D) are placed, mapped by
    /// z = exp(s·Ts), on the discrete current estimator. Must give a stable estimator.
    /// Default [5.7e4, 5.1e8, 1.3e4, 3.7e8] (§III).
    pub l_continuous: [f64; 4],
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            l_continuous: [5.7e4, 5.1e8, 1.3e4, 3.7e8],
        }
    }
}

/// One notch of a resonance compensator (eq. 1):
/// (s² + 2ζ1 ω s + ω²)/(s² + 2ζ2 ω s + ω²), ω = 2π·freq_hz.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NotchSpec {
    /// Centre frequency \[Hz\], in (0, Nyquist).
    pub freq_hz: f64,
    /// Damping of the zeros, 0 ≤ ζ1 < ζ2 (the mode's damping, to cancel it).
    pub zeta1: f64,
    /// Damping of the poles, ζ2 > ζ1 (the compensated mode's damping).
    pub zeta2: f64,
    /// Split [%], 0 ≤ split < [`MAX_NOTCH_SPLIT_PCT`]: with split > 0 this entry is two
    /// notches of the same ζ1 and ζ2 at freq_hz·(1 − split/100) and freq_hz·(1 + split/100),
    /// a wider stop band that keeps attenuating a resonance that has moved (temperature)
    /// by up to about ±(split + 1.5) % instead of ±1 %, at the price of not cancelling the
    /// resonance exactly when it has not moved. Each half counts towards
    /// [`MAX_NOTCHES`]. Default 0 (one notch, the paper's).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub split_pct: f64,
}

/// Largest [`NotchSpec::split_pct`] accepted [%].
pub const MAX_NOTCH_SPLIT_PCT: f64 = 20.0;

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl NotchSpec {
    /// The notch (`split_pct` = 0) or the two notches (`split_pct` > 0) this entry stands
    /// for, each with `split_pct` = 0; the second is `None` for an unsplit notch.
    pub fn stages(&self) -> [Option<NotchSpec>; 2] {
        if self.split_pct > 0.0 {
            let at = |k: f64| NotchSpec {
                freq_hz: self.freq_hz * (1.0 + k * self.split_pct / 100.0),
                split_pct: 0.0,
                ..*self
            };
            [Some(at(-1.0)), Some(at(1.0))]
        } else {
            [Some(*self), None]
        }
    }
}

/// The most notches one actuator's cascade holds (fixed-size storage, no allocation).
pub const MAX_NOTCHES: usize = 4;

/// How a continuous notch is mapped to a discrete biquad.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NotchDiscretization {
    /// Tustin (bilinear) with pre-warping at the notch centre: the discrete response at
    /// the centre frequency equals the continuous one (depth ζ1/ζ2), and the DC gain is 1.
    TustinPrewarped,
    /// Matched poles and zeros, z = exp(s·Ts), numerator scaled for unit DC gain.
    MatchedPoleZero,
}

/// Resonance compensators (eq. 1), one cascade per actuator.
///
/// The defaults are RECONSTRUCTED: the paper prints the frequencies (4.2, 6.8, 8.8 kHz)
/// but not the resonances' damping. The default emulated drive of `crates/plant-node`
/// has series resonances (pole–zero pairs) at 4200, 6800 and 8800 Hz with poles at
/// ζ 0.004 and zeros at ζ 0.05: ζ1 = 0.004 cancels the poles, ζ2 = 0.05 the zeros, so
/// behind the notches the drive is exactly the nominal model of eq. 2–7 that the
/// estimator and the laws use, as the paper's Fig. 2 says of its identified model. Each
/// notch is 22 dB deep and narrow.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NotchesConfig {
    /// How the notches are discretized. Default [`NotchDiscretization::TustinPrewarped`].
    pub method: NotchDiscretization,
    /// Notches of F_V, at most [`MAX_NOTCHES`]. Default one at 4200 Hz, ζ1 0.004, ζ2 0.05.
    pub vcm: Vec<NotchSpec>,
    /// Notches of F_P, at most [`MAX_NOTCHES`]. Default 6800 Hz and 8800 Hz, ζ1 0.004,
    /// ζ2 0.05.
    pub pzt: Vec<NotchSpec>,
}

impl Default for NotchesConfig {
    fn default() -> Self {
        Self {
            method: NotchDiscretization::TustinPrewarped,
            vcm: vec![NotchSpec {
                freq_hz: 4200.0,
                zeta1: 0.004,
                zeta2: 0.05,
                split_pct: 0.0,
            }],
            pzt: vec![
                NotchSpec {
                    freq_hz: 6800.0,
                    zeta1: 0.004,
                    zeta2: 0.05,
                    split_pct: 0.0,
                },
                NotchSpec {
                    freq_hz: 8800.0,
                    zeta1: 0.004,
                    zeta2: 0.05,
                    split_pct: 0.0,
                },
            ],
        }
    }
}
