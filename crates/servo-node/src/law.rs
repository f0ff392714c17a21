//! The control law as a trait: what any controller, the paper's or a user's, does with
//! one sample, and what it must do when the servo cannot give it one.
//!
//! [`crate::task::ServoTask`] wraps any [`ControlLaw`]: the edge checks, the refusal of
//! bad samples, the plant-restart and safe-state resynchronisation, the seek queue, the
//! write gate, the counters and the wire messages exist once, around every law, so a law
//! is only the mathematics (as ros2_control's controllers are plugins behind one
//! manager, and copper-rs's tasks are plain algorithms behind one runtime).
//!
//! The contract between the task and a law, sample by sample:
//!
//! 1. the task applies the seeks due at this sample: [`ControlLaw::seek`] with the new
//!    absolute target (a law refuses a target it cannot take; the task counts it);
//! 2. a sample the task accepts (finite, within `edge.max_abs_y_um`, of the law's
//!    timing) goes to [`ControlLaw::step`], with [`LawInput`]: the measured position,
//!    the sample's timing and the effective delay Td + D·Ts, the reference in force;
//! 3. a sample the servo never saw (it fell behind) or refused goes to
//!    [`ControlLaw::coast`]: the drive holds the last command over it, and the law
//!    advances its state as if that command acted, without a measurement;
//! 4. a drive whose state the law lost (a restarted plant, an outage longer than
//!    [`crate::task::MAX_COAST_SAMPLES`], a sample in a safe state, during which the drive
//!    applies its own output instead of the commands) calls [`ControlLaw::resync`] before
//!    the step: the law's state becomes "the head at `y_um`, moving at `v_um_per_s`, the
//!    second stage at rest, no command in flight".
//!
//! A law never sees NaN: the task refuses it at the edge. What a law sends is the drive's
//! business, as on hardware: a NaN or an out-of-range voltage meets the drive's own edge
//! (the plant refuses a non-finite command and clips each amplifier at its rail).
//!
//! A step runs inside the 25 µs period: no allocation, no lock, no system call.
//!
//! # A law of your own
//!
//! ```
//! use servo_node::law::{ControlLaw, LawInput};
//! use servo_node::{ControlOutput, ControllerConfig, SeekError, Telemetry};
//! use servo_node::task::ServoTask;
//! use node_runtime::timing::LoopDelay;
//!
//! /// A VCM-only proportional law, u = kp·(yr − y): too simple to fly a drive well,
//! /// enough to show the trait.
//! struct Proportional { kp_v_per_um: f64, timing: LoopDelay, yr_um: f64 }
//!
//! impl ControlLaw for Proportional {
//!     fn loop_delay(&self) -> LoopDelay { self.timing }
//!     fn wire_mode(&self) -> u32 { wire::MODE_USER }
//!     fn seek(&mut self, yr_um: f64) -> Result<(), SeekError> {
//!         if !yr_um.is_finite() { return Err(SeekError::NotFinite { yr_um }); }
//!         self.yr_um = yr_um;
//!         Ok(())
//!     }
//!     fn reference_um(&self) -> f64 { self.yr_um }
//!     fn step(&mut self, input: &LawInput) -> ControlOutput {
//!         let u = self.kp_v_per_um * (input.yr_um - input.y_meas_um);
//!         ControlOutput::vcm_only(u, Telemetry::of_reference(input.yr_um))
//!     }
//!     fn coast(&mut self) {}
//!     fn resync(&mut self, _y_um: f64, _v_um_per_s: f64) {}
//! }
//!
//! let cfg = ControllerConfig::default(); // its timing, edge and write gate
//! let law = Proportional { kp_v_per_um: 0.1, timing: cfg.timing.loop_delay(), yr_um: 0.0 };
//! let mut task = ServoTask::with_law(law, &cfg, 16);
//! let sample = wire::PositionSample { seq: 0, ts_ns: 25_000, td_ns: 10_000, y_meas_um: 1.0,
//!     ..Default::default() };
//! let step = task.on_sample(&sample, 0, || 0)?;
//! assert_eq!(step.command.u_vcm_v, -0.1);
//! assert_eq!(step.telemetry.mode, wire::MODE_USER);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use node_runtime::timing::LoopDelay;

use crate::decoupled::DecoupledLaw;
use crate::{ControlOutput, Controller, ControllerConfig, ControllerConfigError, Mode, SeekError};

/// What a law gets with each sample it is to answer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawInput {
    /// The sample's sequence number (consecutive while the servo keeps up; the task has
    /// already coasted the law over any it did not see).
    pub seq: u64,
    /// The measured head position y = yV + yP at t_k \[µm\]: finite and within
    /// `edge.max_abs_y_um` (the task refuses anything else).
    pub y_meas_um: f64,
    /// The reference in force at this sample, after its seeks \[µm\].
    pub yr_um: f64,
    /// The loop's timing as the sample carries it (checked against
    /// [`ControlLaw::loop_delay`]): Ts, Td and the link delay D.
    pub timing: LoopDelay,
    /// The effective delay from this sample to its command's effect, Td + D·Ts \[s\].
    pub effective_delay_s: f64,
    /// The tick before this sample did not apply the command due at it: the drive held
    /// the previous one, or applied its safe output (`wire::FLAG_HELD`). A law that fits
    /// a model to the commands it sent takes the held one instead.
    pub held_before: bool,
}

/// A control law the servo runs: one [`ControlLaw::step`] per accepted sample.
///
/// See the [module documentation](self) for when the task calls each method. `Send`, so
/// a runner may build it on one thread and run it on another.
pub trait ControlLaw: Send {
    /// The timing the law was designed for: Ts, Td and D. The task refuses a plant of
    /// another timing at its first sample (and every sample of another timing after).
    fn loop_delay(&self) -> LoopDelay;

    /// The law's code in `wire::ServoTelemetry::mode`: one of [`wire::MODES`]
    /// ([`wire::MODE_USER`] for a law of your own).
    fn wire_mode(&self) -> u32;

    /// A new absolute target `yr_um`, taking effect at the next step. A target the law
    /// cannot take (non-finite, out of its reach) is refused and changes nothing.
    fn seek(&mut self, yr_um: f64) -> Result<(), SeekError>;

    /// The reference in force \[µm\].
    fn reference_um(&self) -> f64;

    /// One sample: the two commands (before the drive's amplifiers) and the telemetry.
    fn step(&mut self, input: &LawInput) -> ControlOutput;

    /// One sample without a measurement: the drive holds the last command over it.
    fn coast(&mut self);

    /// The law lost the drive's state: restart from the head at `y_um` moving at
    /// `v_um_per_s`, the second stage at rest, no command in flight. The reference stays.
    fn resync(&mut self, y_um: f64, v_um_per_s: f64);

    /// The gains' damping ζ1 a law reports in its telemetry while it has not answered
    /// yet (0 for a law without one).
    fn idle_zeta1(&self) -> f64 {
        0.0
    }
}

/// A law built from a controller file: what a runner needs to build it by name, as
/// `servo_node::cli::main_with`, `lab`'s in-process runner and `launch`'s law hook
/// (`launch::law::ServoLaw::of`) do.
pub trait BuildLaw: ControlLaw + Sized + 'static {
    /// The law's name in messages (`the paper's controller`, `pd-law`).
    const NAME: &'static str;

    /// The law of the controller file `cfg` (already validated: its `timing`, `edge`
    /// and `write_gate`); the law checks its own sections (`[user_law]` for a law of
    /// your own), naming the field and its range.
    fn build(cfg: &ControllerConfig) -> Result<Self, ControllerConfigError>;

    /// How reports name the law that `cfg` builds (default [`BuildLaw::NAME`]; the
    /// paper's controller says its mode: `proposed`, `conventional`, `vcm-only`).
    fn label(cfg: &ControllerConfig) -> String {
        let _ = cfg;
        Self::NAME.to_owned()
    }
}

impl BuildLaw for Controller {
    const NAME: &'static str = "the paper's controller";

    fn build(cfg: &ControllerConfig) -> Result<Self, ControllerConfigError> {
        Controller::new(cfg)
    }

    fn label(cfg: &ControllerConfig) -> String {
        cfg.mode.as_str().to_owned()
    }
}

/// The paper's controller (Fig. 3) as a law: [`Controller::step`], [`Controller::coast`],
/// [`Controller::resync`] as they are.
impl ControlLaw for Controller {
    #[inline]
    fn loop_delay(&self) -> LoopDelay {
        self.config().timing.loop_delay()
    }

    #[inline]
    fn wire_mode(&self) -> u32 {
        self.config().mode.wire_code()
    }

    #[inline]
    fn seek(&mut self, yr_um: f64) -> Result<(), SeekError> {
        Controller::seek(self, yr_um)
    }

    #[inline]
    fn reference_um(&self) -> f64 {
        Controller::reference_um(self)
    }

    #[inline]
    fn step(&mut self, input: &LawInput) -> ControlOutput {
        if input.held_before {
            self.note_held();
        }
        Controller::step(self, input.y_meas_um)
    }

    #[inline]
    fn coast(&mut self) {
        Controller::coast(self)
    }

    #[inline]
    fn resync(&mut self, y_um: f64, v_um_per_s: f64) {
        Controller::resync(self, y_um, v_um_per_s)
    }

    fn idle_zeta1(&self) -> f64 {
        self.gains().zeta1
    }
}

/// The laws servo-node has built in, picked by the controller file's `mode`: the
/// paper's controller (`proposed`, `conventional`, `vcm-only`) or the decoupled
/// master–slave law (`decoupled`, [`crate::decoupled`]). Enum dispatch: no box, no
/// allocation, one match per call. What every runner that builds a servo from a
/// controller file runs ([`crate::task::ServoTask::new`], `lab`'s closed loop, the
/// node).
#[derive(Clone, Debug)]
// 3.4 kB against 2.7 kB (clippy's limit is 200 bytes of difference): both laws hold their
// configuration, matrices and notches inline, and the enum is built once per run and
// never moved in the loop; a box would be the allocation the loop must not need.
#[allow(clippy::large_enum_variant)]
pub enum BuiltinLaw {
    /// The paper's controller (Fig. 3).
    Paper(Controller),
    /// The decoupled master–slave law.
    Decoupled(DecoupledLaw),
}

impl BuiltinLaw {
    /// The law of `cfg.mode`, validated and built at rest ([`Controller::new`] or
    /// [`DecoupledLaw::new`]).
    pub fn new(cfg: &ControllerConfig) -> Result<Self, ControllerConfigError> {
        Ok(match cfg.mode {
            Mode::Decoupled => Self::Decoupled(DecoupledLaw::new(cfg)?),
            Mode::Proposed | Mode::Conventional | Mode::VcmOnly => {
                Self::Paper(Controller::new(cfg)?)
            }
        })
    }

    /// The mode it was built for.
    pub fn mode(&self) -> Mode {
        match self {
            Self::Paper(c) => c.config().mode,
            Self::Decoupled(_) => Mode::Decoupled,
        }
    }

    /// The configuration it was built from.
    pub fn config(&self) -> &ControllerConfig {
        match self {
            Self::Paper(c) => c.config(),
            Self::Decoupled(d) => d.config(),
        }
    }

    /// The paper's controller, if that is the law (`None` for the decoupled law): the
    /// way to the paper's analysis hooks, which no other law has.
    pub fn paper(&self) -> Option<&Controller> {
        match self {
            Self::Paper(c) => Some(c),
            Self::Decoupled(_) => None,
        }
    }
}

macro_rules! dispatch {
    ($self:ident, $law:ident => $e:expr) => {
        match $self {
            BuiltinLaw::Paper($law) => $e,
            BuiltinLaw::Decoupled($law) => $e,
        }
    };
}

/// The built-in law of a controller file's mode: what `servo-node` and the launcher run
/// unless a crate of yours gives them a law of its own.
impl BuildLaw for BuiltinLaw {
    const NAME: &'static str = "servo-node's built-in law";

    fn build(cfg: &ControllerConfig) -> Result<Self, ControllerConfigError> {
        BuiltinLaw::new(cfg)
    }

    /// The mode: `proposed`, `conventional`, `vcm-only`, `decoupled`.
    fn label(cfg: &ControllerConfig) -> String {
        cfg.mode.as_str().to_owned()
    }
}

impl BuildLaw for DecoupledLaw {
    const NAME: &'static str = crate::decoupled::LAW;

    fn build(cfg: &ControllerConfig) -> Result<Self, ControllerConfigError> {
        DecoupledLaw::new(cfg)
    }
}

impl ControlLaw for BuiltinLaw {
    #[inline]
    fn loop_delay(&self) -> LoopDelay {
        dispatch!(self, law => law.loop_delay())
    }

    #[inline]
    fn wire_mode(&self) -> u32 {
        dispatch!(self, law => law.wire_mode())
    }

    #[inline]
    fn seek(&mut self, yr_um: f64) -> Result<(), SeekError> {
        dispatch!(self, law => ControlLaw::seek(law, yr_um))
    }

    #[inline]
    fn reference_um(&self) -> f64 {
        dispatch!(self, law => ControlLaw::reference_um(law))
    }

    #[inline]
    fn step(&mut self, input: &LawInput) -> ControlOutput {
        dispatch!(self, law => ControlLaw::step(law, input))
    }

    #[inline]
    fn coast(&mut self) {
        dispatch!(self, law => ControlLaw::coast(law))
    }

    #[inline]
    fn resync(&mut self, y_um: f64, v_um_per_s: f64) {
        dispatch!(self, law => ControlLaw::resync(law, y_um, v_um_per_s))
    }

    fn idle_zeta1(&self) -> f64 {
        dispatch!(self, law => law.idle_zeta1())
    }
}
