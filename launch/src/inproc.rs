//! The in-process closed loop: the controller of `servo-node` coupled to the emulated
//! drive of `plant-node`, sample by sample, in simulated time.
//!
//! One step follows the timing contract of `shared/DESIGN.md` exactly as the two
//! processes will: at tick k the drive is sampled (measured position at t_k), the
//! controller answers with command k, and the drive applies command k at t_k + Td
//! while the previous command acts on [t_k, t_k + Td). No clock, no transport: the run
//! is deterministic for a given seed and as fast as the two libraries allow.

use plant_node::{Applied, Drive, DriveConfig, DriveModelError, Sample};
use servo_node::{ControlOutput, Controller, ControllerConfig, ControllerConfigError, SeekError};

/// Why a closed loop could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ClosedLoopError {
    /// The drive model was rejected.
    #[error("drive model: {0}")]
    Drive(#[from] DriveModelError),
    /// The controller configuration was rejected.
    #[error("controller: {0}")]
    Controller(#[from] ControllerConfigError),
    /// A seek request was refused.
    #[error("seek: {0}")]
    Seek(#[from] SeekError),
    /// Controller and drive disagree on the sample period or the computation delay.
    #[error(
        "controller timing ({ctrl_name} = {ctrl_s:e} s) differs from the drive's \
         ({drive_s:e} s): both must use the same period and delay"
    )]
    TimingMismatch {
        /// Which timing field differs (`ts_s` or `td_s`).
        ctrl_name: &'static str,
        /// The controller's value, s.
        ctrl_s: f64,
        /// The drive's value, s.
        drive_s: f64,
    },
}

/// One recorded sample of the closed loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TraceRow {
    /// What the drive showed at t_k (true and measured positions, runout).
    pub sample: Sample,
    /// What the controller answered for sample k (commands after the notches, telemetry).
    pub output: ControlOutput,
}

/// The controller and the drive, coupled in simulated time.
pub struct ClosedLoop {
    drive: Drive,
    controller: Controller,
}

impl ClosedLoop {
    /// Builds the loop from a drive and a controller configuration; `seed` seeds every
    /// disturbance of the drive. The two must agree on `ts_s` and `td_s` (the controller
    /// predicts over the drive's delay).
    pub fn new(
        drive_cfg: &DriveConfig,
        ctrl_cfg: &ControllerConfig,
        seed: u64,
    ) -> Result<Self, ClosedLoopError> {
        let drive = Drive::new(drive_cfg, seed)?;
        let controller = Controller::new(ctrl_cfg)?;
        // Exact equality is not required of decimal files; 1 ns is far below anything
        // that matters and far above rounding.
        let check = |name: &'static str, c: f64, d: f64| {
            if (c - d).abs() > 1e-9 {
                Err(ClosedLoopError::TimingMismatch {
                    ctrl_name: name,
                    ctrl_s: c,
                    drive_s: d,
                })
            } else {
                Ok(())
            }
        };
        check("ts_s", ctrl_cfg.timing.ts_s, drive.ts_s())?;
        check("td_s", ctrl_cfg.timing.td_s, drive.td_s())?;
        Ok(Self { drive, controller })
    }

    /// The sample period, s.
    pub fn ts_s(&self) -> f64 {
        self.drive.ts_s()
    }

    /// A reference change (a seek to the absolute position `yr_um`), taking effect at the
    /// next step, as a seek request reaching the servo would. A non-finite target is
    /// refused and changes nothing.
    pub fn seek(&mut self, yr_um: f64) -> Result<(), SeekError> {
        self.controller.seek(yr_um)
    }

    /// One sample of the loop: sample the drive, compute the command, apply it at
    /// t_k + Td and advance to t_{k+1}. Allocates nothing.
    pub fn step(&mut self) -> TraceRow {
        let sample = self.drive.sample();
        let output = self.controller.step(sample.y_meas_um);
        self.drive.step(output.u_vcm_v, output.u_pzt_v);
        TraceRow { sample, output }
    }

    /// [`ClosedLoop::step`], also returning what reached the actuators (after clip and
    /// DAC), as the plant process publishes it.
    pub fn step_applied(&mut self) -> (TraceRow, Applied) {
        let sample = self.drive.sample();
        let output = self.controller.step(sample.y_meas_um);
        let applied = self.drive.step(output.u_vcm_v, output.u_pzt_v);
        (TraceRow { sample, output }, applied)
    }

    /// Keeps the drive quiet (no runout, force or sensor noise) before sample `k`, as
    /// [`Drive::set_disturbances_from`] does. Call before the first step.
    pub fn set_disturbances_from(&mut self, k: u64) {
        self.drive.set_disturbances_from(k);
    }

    /// Runs `n` samples, appending each row to `trace`.
    pub fn run_into(&mut self, n: usize, trace: &mut Trace) {
        trace.reserve(n);
        for _ in 0..n {
            let row = self.step();
            trace.push(&row);
        }
    }
}

/// A recorded run, column by column (what the metrics functions take).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    /// Sample instants t_k, s.
    pub t_s: Vec<f64>,
    /// Reference yr, µm.
    pub yr_um: Vec<f64>,
    /// True head position y = yV + yP, µm.
    pub y_um: Vec<f64>,
    /// True VCM position, µm.
    pub yv_um: Vec<f64>,
    /// True PZT position, µm.
    pub yp_um: Vec<f64>,
    /// Measured position (y − d + noise, quantized), µm.
    pub y_meas_um: Vec<f64>,
    /// Track runout d, µm.
    pub d_um: Vec<f64>,
    /// VCM command sent (after the notch), V.
    pub u_vcm_v: Vec<f64>,
    /// PZT command sent (after the notches), V.
    pub u_pzt_v: Vec<f64>,
    /// CNF weight γ.
    pub gamma: Vec<f64>,
}

impl Trace {
    fn reserve(&mut self, n: usize) {
        for v in [
            &mut self.t_s,
            &mut self.yr_um,
            &mut self.y_um,
            &mut self.yv_um,
            &mut self.yp_um,
            &mut self.y_meas_um,
            &mut self.d_um,
            &mut self.u_vcm_v,
            &mut self.u_pzt_v,
            &mut self.gamma,
        ] {
            v.reserve(n);
        }
    }

    fn push(&mut self, row: &TraceRow) {
        let s = &row.sample;
        let o = &row.output;
        self.t_s.push(s.t_s);
        self.yr_um.push(o.telemetry.yr_um);
        self.y_um.push(s.y_um);
        self.yv_um.push(s.yv_um);
        self.yp_um.push(s.yp_um);
        self.y_meas_um.push(s.y_meas_um);
        self.d_um.push(s.d_um);
        self.u_vcm_v.push(o.u_vcm_v);
        self.u_pzt_v.push(o.u_pzt_v);
        self.gamma.push(o.telemetry.gamma);
    }

    /// Number of samples recorded.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// The position error signal as the paper defines it for track following,
    /// PES = y − d (true head position against the track), µm, from sample `from` on.
    pub fn pes_um(&self, from: usize) -> Vec<f64> {
        self.y_um[from..]
            .iter()
            .zip(&self.d_um[from..])
            .map(|(y, d)| y - d)
            .collect()
    }
}
