//! The in-process closed loop: the servo's task of `servo-node` coupled to the drive's
//! task of `plant-node`, sample by sample, in simulated time.
//!
//! It calls exactly what the node processes call ([`PlantTask`], [`ServoTask`]): at tick
//! k the drive is sampled (sample k), the servo answers with command k, and the drive
//! applies it at t_k + Td while the previous command acts on [t_k, t_k + Td); with the
//! controller's link delay D (`timing.delay_periods`) at t_k + Td + D·Ts, as a board
//! behind a link would. No clock,
//! no transport: the wall-clock stamps are 0, everything else of the messages is what a
//! lockstep run over iceoryx2 records, bit for bit (a test checks every column), and a
//! run is deterministic for a given seed and as fast as the two libraries allow.

use node_runtime::{check_timing, LoopDelay, TimingMismatch};
use plant_node::task::{PlantTask, TickStamps};
use plant_node::{Applied, Drive, DriveConfig, DriveModelError, Sample};
use servo_node::law::{BuiltinLaw, ControlLaw};
use servo_node::task::{ServoStep, ServoTask, SEEK_QUEUE_CAPACITY};
use servo_node::{ControlOutput, Controller, ControllerConfig, ControllerConfigError, SeekError};
use wire::{PlantTruth, SeekRequest, ServoTelemetry};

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
    /// Controller and drive disagree on the sample period or the computation delay
    /// (the controller predicts over the drive's delay).
    #[error(transparent)]
    TimingMismatch(#[from] TimingMismatch),
    /// The drive's link delay of [`ClosedLoop::with_untold_link_delay`] is out of range.
    #[error(transparent)]
    LinkDelay(#[from] node_runtime::error::ArgError),
}

/// One sample of the in-process closed loop, as the two libraries see it (the joined
/// record of a run is `monitor::trace::TraceRow`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopStep {
    /// What the drive showed at t_k (true and measured positions, runout).
    pub sample: Sample,
    /// What the controller answered for sample k (commands after the notches, telemetry).
    pub output: ControlOutput,
}

/// A fault the in-process loop injects at one tick ([`ClosedLoop::step_faulted`]): what
/// `launch faults` does to the processes at a moment of wall-clock time, here at an exact
/// tick of simulated time, so that the physics of each fault (the watchdog at the M-th
/// miss, coasting in free flight, a resynchronisation) can be asserted to the sample on
/// any host.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TickFault {
    /// None: the tick as [`ClosedLoop::step_messages`] runs it.
    #[default]
    None,
    /// The servo does not run this tick (a stopped or killed process): it never sees the
    /// sample, and the drive misses the command.
    ServoSilent,
    /// The sample's measured position reaches the servo as NaN (as `plant-node
    /// --inject-nonfinite-sample` sends it).
    NonfiniteSample,
    /// The servo answers the sample, but its command reaches the drive after the tick
    /// (a servo preempted between its law and its send): the drive holds the previous
    /// command and drops this one as late, as over IPC.
    CommandLate,
}

/// The servo's and the drive's tasks, coupled in simulated time; the servo runs any
/// [`ControlLaw`] (by default the built-in law of the controller file's mode,
/// [`BuiltinLaw`]: the paper's [`Controller`] or the decoupled law).
pub struct ClosedLoop<L: ControlLaw = BuiltinLaw> {
    plant: PlantTask,
    servo: ServoTask<L>,
    /// ANALYSIS HOOK ([`ClosedLoop::with_untold_link_delay`]): the D the samples announce
    /// to the servo instead of the drive's own; `None` in every runner.
    announced_delay: Option<u32>,
}

impl ClosedLoop<BuiltinLaw> {
    /// The adaptive notches' identification of the servo's controller: `None` for the
    /// decoupled law, or a controller without `adaptive.enabled`.
    pub fn adaptive(&self) -> Option<&servo_node::adaptive::AdaptiveNotches> {
        self.servo
            .controller()
            .paper()
            .and_then(Controller::adaptive)
    }

    /// Builds the loop from a drive and a controller configuration (the built-in law of
    /// its `mode`, [`BuiltinLaw::new`]); `seed` seeds every disturbance of the drive. The
    /// two must agree on `ts_s` and `td_s` within 1 ns (`node_runtime::check_timing`, the
    /// check every runner makes).
    pub fn new(
        drive_cfg: &DriveConfig,
        ctrl_cfg: &ControllerConfig,
        seed: u64,
    ) -> Result<Self, ClosedLoopError> {
        Self::with_law(drive_cfg, BuiltinLaw::new(ctrl_cfg)?, ctrl_cfg, seed)
    }

    /// FAULT HOOK: a new servo of `ctrl_cfg` (the built-in law of its mode) takes over
    /// the running drive at the next tick (a killed servo-node started again by hand:
    /// nothing of the old one's state, seeks or counters is kept).
    pub fn restart_servo(&mut self, ctrl_cfg: &ControllerConfig) -> Result<(), ClosedLoopError> {
        self.restart_servo_with(BuiltinLaw::new(ctrl_cfg)?, ctrl_cfg);
        Ok(())
    }
}

/// The paper's analysis hooks: only on a loop that runs the paper's controller itself
/// (no other law has a γ to fix), so that an analysis of another law cannot reach them.
impl ClosedLoop<Controller> {
    /// The loop with the paper's controller of `ctrl_cfg` (refused, naming the mode, for
    /// `mode = "decoupled"`), as [`ClosedLoop::new`] builds it otherwise: the loop of the
    /// paper's analysis hooks.
    pub fn with_paper_law(
        drive_cfg: &DriveConfig,
        ctrl_cfg: &ControllerConfig,
        seed: u64,
    ) -> Result<Self, ClosedLoopError> {
        Self::with_law(drive_cfg, Controller::new(ctrl_cfg)?, ctrl_cfg, seed)
    }

    /// ANALYSIS HOOK, not a runner's: the drive behind a link delay of
    /// `drive_delay_periods` (0..=8) while the controller is told its own
    /// `timing.delay_periods` (a controller NOT told the drive's D, for `launch delay`).
    /// The samples announce the controller's D, so the servo's timing check passes, as
    /// over a link whose delay nobody configured; Ts and Td are checked as in
    /// [`ClosedLoop::new`].
    pub fn with_untold_link_delay(
        drive_cfg: &DriveConfig,
        ctrl_cfg: &ControllerConfig,
        seed: u64,
        drive_delay_periods: u32,
    ) -> Result<Self, ClosedLoopError> {
        let servo = ServoTask::with_law(Controller::new(ctrl_cfg)?, ctrl_cfg, SEEK_QUEUE_CAPACITY);
        let plant = PlantTask::new(Drive::new(drive_cfg, seed)?, true)
            .with_delay_periods(drive_delay_periods)?;
        let (ts_ns, td_ns) = plant.timing_ns();
        let told = ctrl_cfg.timing.delay_periods;
        check_timing(
            LoopDelay::from_ns(ts_ns, td_ns, told),
            ctrl_cfg.timing.loop_delay(),
        )?;
        Ok(Self {
            plant,
            servo,
            announced_delay: Some(told),
        })
    }

    /// ANALYSIS HOOK: fixes γ of the CNF law (1: the PZT loop, 0: the VCM loop), or
    /// restores the law with `None` ([`servo_node::Controller::set_gamma_override`]).
    pub fn set_gamma_override(&mut self, gamma: Option<f64>) {
        self.servo.set_gamma_override(gamma);
    }
}

impl<L: ControlLaw> ClosedLoop<L> {
    /// Builds the loop from a drive and any control law; `ctrl_cfg` gives the servo's
    /// edge checks and write gate (its law sections are not used) and `seed` seeds every
    /// disturbance of the drive. The drive emulates a board behind the law's link delay
    /// D, and the two must agree on Ts and Td within 1 ns (`node_runtime::check_timing`,
    /// the check every runner makes).
    pub fn with_law(
        drive_cfg: &DriveConfig,
        law: L,
        ctrl_cfg: &ControllerConfig,
        seed: u64,
    ) -> Result<Self, ClosedLoopError> {
        let law_delay = law.loop_delay();
        let servo = ServoTask::with_law(law, ctrl_cfg, SEEK_QUEUE_CAPACITY);
        let plant = PlantTask::new(Drive::new(drive_cfg, seed)?, true)
            .with_delay_periods(law_delay.delay_periods)?;
        // The same check, on the same nanoseconds, as the servo makes on the plant's
        // first sample: once it passes here, `ServoTask::on_sample` cannot refuse.
        let (ts_ns, td_ns) = plant.timing_ns();
        let plant_delay = LoopDelay::from_ns(ts_ns, td_ns, plant.delay_periods());
        check_timing(plant_delay, law_delay)?;
        Ok(Self {
            plant,
            servo,
            announced_delay: None,
        })
    }

    /// The sample period, s.
    pub fn ts_s(&self) -> f64 {
        self.plant.drive().ts_s()
    }

    /// A reference change (a seek to the absolute position `yr_um`), taking effect at the
    /// next step, as a seek request reaching the servo would. A non-finite target is
    /// refused and changes nothing.
    pub fn seek(&mut self, yr_um: f64) -> Result<(), SeekError> {
        self.servo.seek_now(yr_um)
    }

    /// A seek request as the servo node receives it: queued, applied at the first sample
    /// with seq ≥ `at_seq` (a non-finite target or a full queue is counted as rejected).
    pub fn request_seek(&mut self, r: &SeekRequest) {
        self.servo.request_seek(r);
    }

    /// Keeps the drive quiet (no runout, force or sensor noise) before sample `k`, as
    /// `Drive::set_disturbances_from` does. Call before the first step.
    pub fn set_disturbances_from(&mut self, k: u64) {
        self.plant.set_disturbances_from(k);
    }

    /// `w` = [VCM, PZT] V is added to the commands sent (the analysis hook of
    /// [`ClosedLoop::step_injected`]); [0, 0] sends them untouched, bit for bit.
    #[inline]
    fn tick(&mut self, last: bool, w: [f64; 2]) -> (ServoStep, PlantTruth) {
        self.tick_sample(last, w, false)
    }

    /// [`ClosedLoop::tick`], with the sample's measurement made NaN when `nonfinite`.
    #[inline]
    fn tick_sample(&mut self, last: bool, w: [f64; 2], nonfinite: bool) -> (ServoStep, PlantTruth) {
        let w_y = if nonfinite { f64::NAN } else { 0.0 };
        self.tick_measured(last, w, w_y)
    }

    /// [`ClosedLoop::tick`], with `w_y_um` added to the measurement the servo gets (NaN
    /// makes it NaN; 0 leaves it untouched, bit for bit).
    #[inline]
    fn tick_measured(&mut self, last: bool, w: [f64; 2], w_y_um: f64) -> (ServoStep, PlantTruth) {
        let mut sample = self.plant.begin_tick(last);
        if let Some(d) = self.announced_delay {
            sample.delay_periods = d;
        }
        if w_y_um != 0.0 {
            sample.y_meas_um += w_y_um;
        }
        let step = self
            .servo
            .on_sample(&sample, 0, || 0)
            .expect("ClosedLoop::new checked the timing the servo checks");
        // A servo that stays silent (it refused more samples in a row than it holds
        // for) sends nothing: the plant misses the tick, as over IPC.
        if step.sends() {
            let mut command = step.command;
            if w != [0.0; 2] {
                command.u_vcm_v += w[0];
                command.u_pzt_v += w[1];
            }
            let accepted = self.plant.offer(&command, 0);
            debug_assert!(accepted, "the servo answers the tick in progress");
        }
        let truth = self.plant.end_tick(TickStamps::default());
        (step, truth)
    }

    /// One sample of the loop as the nodes' messages: the plant's truth and the servo's
    /// telemetry of tick k (`last` marks the run's last sample, as the plant does); no
    /// telemetry when the servo stayed silent, as over IPC. Allocates nothing.
    #[inline]
    pub fn step_messages(&mut self, last: bool) -> (PlantTruth, Option<ServoTelemetry>) {
        let (step, truth) = self.tick(last, [0.0; 2]);
        (truth, step.sends().then_some(step.telemetry))
    }

    /// FAULT HOOK: [`ClosedLoop::step_messages`] with `fault` injected at this tick
    /// ([`TickFault`]). Allocates nothing.
    pub fn step_faulted(
        &mut self,
        last: bool,
        fault: TickFault,
    ) -> (PlantTruth, Option<ServoTelemetry>) {
        match fault {
            TickFault::None => self.step_messages(last),
            TickFault::ServoSilent => {
                self.plant.begin_tick(last);
                (self.plant.end_tick(TickStamps::default()), None)
            }
            TickFault::NonfiniteSample => {
                let (step, truth) = self.tick_sample(last, [0.0; 2], true);
                (truth, step.sends().then_some(step.telemetry))
            }
            TickFault::CommandLate => {
                let sample = self.plant.begin_tick(last);
                let step = self
                    .servo
                    .on_sample(&sample, 0, || 0)
                    .expect("ClosedLoop::new checked the timing the servo checks");
                let truth = self.plant.end_tick(TickStamps::default());
                if step.sends() {
                    let accepted = self.plant.offer(&step.command, 0);
                    debug_assert!(!accepted, "a command after its tick is late");
                }
                (truth, step.sends().then_some(step.telemetry))
            }
        }
    }

    /// FAULT HOOK: a new servo running `law` (with `ctrl_cfg`'s edge and write gate)
    /// takes over the running drive at the next tick, as [`ClosedLoop::restart_servo`].
    pub fn restart_servo_with(&mut self, law: L, ctrl_cfg: &ControllerConfig) {
        self.servo = ServoTask::with_law(law, ctrl_cfg, SEEK_QUEUE_CAPACITY);
    }

    /// FAULT HOOK: a new drive of `drive_cfg` (seeded with `seed`, run id `run_id`)
    /// replaces the running one at the next tick, from tick 0 and at rest (a killed
    /// plant-node started again): the servo sees the new run id and resynchronises.
    /// The drive keeps the link delay D of the one it replaces.
    pub fn restart_plant(
        &mut self,
        drive_cfg: &DriveConfig,
        seed: u64,
        run_id: u64,
    ) -> Result<(), ClosedLoopError> {
        let d = self.plant.delay_periods();
        self.plant = PlantTask::new(Drive::new(drive_cfg, seed)?, true)
            .with_delay_periods(d)?
            .with_run_id(run_id);
        Ok(())
    }

    /// The drive's task (its counters, safety events, run id).
    pub fn plant(&self) -> &PlantTask {
        &self.plant
    }

    /// The servo's task (its counters: refused samples, plant restarts).
    pub fn servo(&self) -> &ServoTask<L> {
        &self.servo
    }

    /// One sample of the loop: sample the drive, compute the command, apply it at
    /// t_k + Td and advance to t_{k+1}. Allocates nothing.
    #[inline]
    pub fn step(&mut self) -> LoopStep {
        self.step_injected(0.0, 0.0)
    }

    /// ANALYSIS HOOK, the sine injection of a loop measurement: [`ClosedLoop::step`]
    /// with `w_vcm_v` and `w_pzt_v` added to the commands sent to the drive (u_total =
    /// u_ctrl + w, the controller unaware of w). The returned output is u_ctrl, the
    /// controller's own commands. Allocates nothing.
    #[inline]
    pub fn step_injected(&mut self, w_vcm_v: f64, w_pzt_v: f64) -> LoopStep {
        let (step, _) = self.tick(false, [w_vcm_v, w_pzt_v]);
        LoopStep {
            sample: *self.plant.sample(),
            output: step.output,
        }
    }

    /// ANALYSIS HOOK, the sine injection at the sensor: [`ClosedLoop::step`] with
    /// `w_um` added to the measured position the servo gets (y_meas + w, the servo
    /// unaware of w), which breaks the loop where every law closes it: L(jω) =
    /// −Y/(Y + W), Y the measured position without w (the returned sample's
    /// `y_meas_um`). Measures the whole loop of any law. Allocates nothing.
    #[inline]
    pub fn step_sensor_injected(&mut self, w_um: f64) -> LoopStep {
        let (step, _) = self.tick_measured(false, [0.0; 2], w_um);
        LoopStep {
            sample: *self.plant.sample(),
            output: step.output,
        }
    }

    /// [`ClosedLoop::step`], also returning what reached the actuators (after clip and
    /// DAC), as the plant process publishes it.
    pub fn step_applied(&mut self) -> (LoopStep, Applied) {
        let row = self.step();
        (row, *self.plant.applied())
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

/// Runs `samples` ticks with a whole seek schedule queued before the first, as the
/// launcher sends it to a servo node: the traces the plant and the servo nodes write
/// (wall-clock stamps 0).
pub fn run_schedule(
    drive: &DriveConfig,
    controller: &ControllerConfig,
    seed: u64,
    disturbances_from_sample: u64,
    samples: u64,
    seeks: &[SeekRequest],
) -> Result<(Vec<PlantTruth>, Vec<ServoTelemetry>), ClosedLoopError> {
    let law = BuiltinLaw::new(controller)?;
    run_schedule_with(
        drive,
        law,
        controller,
        seed,
        disturbances_from_sample,
        samples,
        seeks,
    )
}

/// [`run_schedule`] with any control law (`controller` gives the servo's edge checks and
/// write gate).
pub fn run_schedule_with<L: ControlLaw>(
    drive: &DriveConfig,
    law: L,
    controller: &ControllerConfig,
    seed: u64,
    disturbances_from_sample: u64,
    samples: u64,
    seeks: &[SeekRequest],
) -> Result<(Vec<PlantTruth>, Vec<ServoTelemetry>), ClosedLoopError> {
    let mut cl = ClosedLoop::with_law(drive, law, controller, seed)?;
    cl.set_disturbances_from(disturbances_from_sample);
    for r in seeks {
        cl.request_seek(r);
    }
    let n = samples as usize;
    let mut truth = Vec::with_capacity(n);
    let mut tele = Vec::with_capacity(n);
    for k in 0..samples {
        let (t, s) = cl.step_messages(k + 1 == samples);
        truth.push(t);
        tele.extend(s);
    }
    Ok((truth, tele))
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

    fn push(&mut self, row: &LoopStep) {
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
