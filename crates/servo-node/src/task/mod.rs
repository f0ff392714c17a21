//! The servo as a pure task: one [`PositionSample`] in, one [`Command`] and one
//! [`ServoTelemetry`] out, with no transport, no clock of its own and no allocation.
//!
//! As copper-rs does with its tasks, the algorithm (any [`ControlLaw`]: by default the
//! built-in law of the controller file's mode, [`BuiltinLaw`], the paper's [`Controller`]
//! or the decoupled law; or a law of your own through [`ServoTask::with_law`]) sits
//! behind a thin adapter, and every runner calls the same adapter: the `servo-node` process over
//! iceoryx2, the in-process closed loop of `launch`, and the tests. What the servo does
//! with a sample (which seeks are due, how many samples went unanswered, the estimator
//! coasting over them, the plant's timing check, the conversion into the wire
//! messages and every counter in them) therefore exists once, and lockstep over IPC
//! equals the in-process run in every column but the wall-clock stamps.
//!
//! Failing safely happens here too, so that every runner does it the same way:
//!
//! - **Refused samples.** A sample whose `y_meas_um` is non-finite or beyond
//!   `edge.max_abs_y_um`, or that comes from a plant of another timing, never reaches the
//!   estimator or the law: it is counted, the estimator coasts over it
//!   ([`ControlLaw::coast`]), and it is answered with the command sent last, unchanged
//!   ([`Answer::Held`]), for up to `edge.hold_refused_samples` refused samples in a row;
//!   after that the servo stops answering ([`Answer::Silent`]), so that the drive's
//!   amplifier watchdog applies its safe output. No NaN reaches a command.
//! - **Plant restarts.** A sample with another `plant_run_id`, or a seq going back, is a
//!   new plant: counted, its seq and skip bookkeeping start afresh, and the estimator is
//!   re-initialised from its measured position ([`ControlLaw::resync`], velocity 0: a
//!   plant starts at rest, and one sample says nothing more).
//! - **Safe outputs.** While a sample says `safe_state != SAFE_NONE` the drive is not
//!   applying the commands: the estimator is resynchronised to each such sample (position
//!   measured, velocity from the last two consecutive measurements), so that when the
//!   commands apply again the law acts on where the head is. With
//!   [`ServoTask::set_release_retract`] the commands then carry `CMD_RESET` while the
//!   drive retracts or is parked.
//! - **Taking over.** A servo whose first sample has seq > 0 joins a running plant: the
//!   estimator starts from that measurement, and the answer goes out at once. An outage
//!   longer than [`MAX_COAST_SAMPLES`] without a measurement resynchronises too.
//! - **Write gate.** `on_track` is 1 when the PES has been inside the write window for
//!   `write_gate.on_track_samples` samples in a row ([`crate::WriteGateConfig`]).
//!
//! The clock is injected ([`ServoTask::on_sample`] takes a function that reads it): the
//! node passes the monotonic clock, the in-process runner a constant 0, so its traces
//! are deterministic.
//!
//! ```
//! use servo_node::{ControllerConfig, task::ServoTask};
//! use wire::{PositionSample, SeekRequest};
//!
//! let mut task = ServoTask::new(&ControllerConfig::default(), 256)?;
//! task.request_seek(&SeekRequest { request_id: 0, yr_um: 2.0, at_seq: 0 });
//! let sample = PositionSample { seq: 0, ts_ns: 25_000, td_ns: 10_000, ..Default::default() };
//! let step = task.on_sample(&sample, 0, || 0)?;
//! assert_eq!(step.command.seq, 0);
//! assert_eq!(step.telemetry.yr_um, 2.0);
//! assert_eq!(step.telemetry.seeks_applied, 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use node_runtime::timing::{check_timing, LoopDelay, TimingMismatch};
use wire::{
    Command, PositionSample, SeekRequest, ServoTelemetry, CMD_RESET, FLAG_HELD, SAFE_NONE,
    SAFE_PARKED, SAFE_RETRACT,
};

use crate::law::{BuiltinLaw, ControlLaw, LawInput};
use crate::seeks::SeekQueue;
use crate::{ControlOutput, Controller, ControllerConfig, ControllerConfigError, Mode};

mod counts;
mod gate;
#[cfg(test)]
mod tests;

pub use counts::ServoCounts;
use gate::WriteGate;

/// Pending seeks a servo holds unless told otherwise (allocated before the loop): the
/// node's and the in-process runner's queue.
pub const SEEK_QUEUE_CAPACITY: usize = 256;

/// Most samples without a measurement (unseen, or refused) the estimator is advanced
/// over by prediction (1 ms at 40 kHz); after a longer outage the estimator is
/// resynchronised to the next accepted measurement instead.
pub const MAX_COAST_SAMPLES: u64 = 40;

/// How the servo answers a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Answer {
    /// With the law's command for this sample.
    Law,
    /// The sample was refused; the command is the one sent last, held.
    Held,
    /// The sample was refused once too often in a row (or there is no command to hold
    /// yet): send nothing, neither command nor telemetry, so that the drive's watchdog
    /// takes over. [`ServoStep::command`] still holds the last command (finite), for a
    /// runner that cannot stay silent.
    Silent,
}

/// What one sample produced: the command to send first, then the telemetry, and the
/// controller's own output (for in-process traces).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoStep {
    /// The command that answers the sample.
    pub command: Command,
    /// What the controller did with it.
    pub telemetry: ServoTelemetry,
    /// The law's output as the controller gave it (the last one, for a refused sample).
    pub output: ControlOutput,
    /// Whether to send `command` and `telemetry` (not for [`Answer::Silent`]).
    pub answer: Answer,
}

impl ServoStep {
    /// Whether the runner sends the command and the telemetry.
    #[inline]
    pub fn sends(&self) -> bool {
        self.answer != Answer::Silent
    }
}

/// What the servo knows of the plant it serves now.
#[derive(Debug, Clone, Copy, Default)]
struct Link {
    /// Its `plant_run_id` (0: a plant that does not say).
    run_id: u64,
    /// The first of its samples received (given to the task, or passed over for a newer
    /// one: [`ServoTask::passed_over`]).
    first_seen: Option<u64>,
    /// The last of its samples seen (answered or not).
    last_seen: Option<u64>,
    /// The last of its samples answered.
    last_answered: Option<u64>,
    /// The last accepted measurement (seq, µm), for a velocity from two samples.
    prev_meas: Option<(u64, f64)>,
    /// Refused samples in a row.
    refused_run: u32,
    /// Samples since the last measurement update (unseen or refused).
    blind: u64,
    /// The estimator must be resynchronised at the next accepted measurement.
    resync_pending: bool,
}

/// The servo: the control law (by default the built-in law of a controller file's mode,
/// [`BuiltinLaw`]), its pending seeks and its counters.
#[derive(Debug)]
pub struct ServoTask<L: ControlLaw = BuiltinLaw> {
    controller: L,
    /// The law's `wire::ServoTelemetry::mode` code.
    wire_mode: u32,
    /// The law's timing (Ts, Td, D).
    loop_delay: LoopDelay,
    seeks: SeekQueue,
    counts: ServoCounts,
    link: Link,
    gate: WriteGate,
    /// Ts and Td of the first plant, as its samples said them (checked then).
    timing_ns: Option<(u32, u32, u32)>,
    max_abs_y_um: f64,
    hold_refused: u32,
    release_retract: bool,
    /// The last answer: its output and the measurement it used.
    last: Option<(ControlOutput, f64)>,
    /// The first sample passed over before the sample now given (run id, seq).
    passed_over: Option<(u64, u64)>,
}

impl ServoTask<BuiltinLaw> {
    /// A servo running the built-in law of `cfg.mode` ([`BuiltinLaw::new`]: the paper's
    /// controller, or the decoupled law), holding up to `seek_capacity` pending seeks
    /// (allocated now).
    pub fn new(
        cfg: &ControllerConfig,
        seek_capacity: usize,
    ) -> Result<Self, ControllerConfigError> {
        Ok(Self::with_law(BuiltinLaw::new(cfg)?, cfg, seek_capacity))
    }

    /// The law's mode.
    pub fn mode(&self) -> Mode {
        self.controller.mode()
    }
}

impl ServoTask<Controller> {
    /// ANALYSIS HOOK, not part of a runner, and only for the paper's controller (a task
    /// built with `ServoTask::with_law(Controller::new(cfg)?, …)`; no other law has γ):
    /// [`Controller::set_gamma_override`] on the task's controller (γ fixed, for
    /// measuring the PZT loop at γ = 1 or the VCM loop at γ = 0; `None` restores the
    /// law). Allocates nothing.
    pub fn set_gamma_override(&mut self, gamma: Option<f64>) {
        self.controller.set_gamma_override(gamma);
    }
}

impl<L: ControlLaw> ServoTask<L> {
    /// A servo running `law`, with the edge checks (`cfg.edge`) and the write gate
    /// (`cfg.write_gate`) of a controller file, holding up to `seek_capacity` pending
    /// seeks (allocated now). `cfg`'s law sections are not used: the law is `law`, and
    /// its timing is [`ControlLaw::loop_delay`].
    pub fn with_law(law: L, cfg: &ControllerConfig, seek_capacity: usize) -> Self {
        Self {
            wire_mode: law.wire_mode(),
            loop_delay: law.loop_delay(),
            controller: law,
            seeks: SeekQueue::with_capacity(seek_capacity),
            counts: ServoCounts::default(),
            link: Link::default(),
            gate: WriteGate::new(&cfg.write_gate),
            timing_ns: None,
            max_abs_y_um: cfg.edge.max_abs_y_um,
            hold_refused: cfg.edge.hold_refused_samples,
            release_retract: false,
            last: None,
            passed_over: None,
        }
    }

    /// The law's code in `wire::ServoTelemetry::mode`.
    pub fn wire_mode(&self) -> u32 {
        self.wire_mode
    }

    /// Whether commands carry `CMD_RESET` while the samples say the drive retracts or
    /// is parked (`SAFE_RETRACT`, `SAFE_PARKED`), which releases its latch. Default
    /// off: whether a drive that retracted may fly again is an operator's decision.
    pub fn set_release_retract(&mut self, on: bool) {
        self.release_retract = on;
    }

    /// The counters so far.
    pub fn counts(&self) -> ServoCounts {
        self.counts
    }

    /// Seek requests still waiting for their `at_seq`.
    pub fn seeks_pending(&self) -> usize {
        self.seeks.len()
    }

    /// Whether a sample with this seq of the plant served now is newer than the last
    /// one seen (a repeated or older one is stale; but see [`ServoTask::is_new_sample`],
    /// which also recognises a restarted plant).
    #[inline]
    pub fn is_new(&self, seq: u64) -> bool {
        self.link.last_seen.is_none_or(|l| seq > l)
    }

    /// Whether `sample` is to be given to [`ServoTask::on_sample`]: any sample of
    /// another plant (another run id, or a seq going back: a restart), else one newer
    /// than the last seen. Only a repeat of the last seq is stale.
    #[inline]
    pub fn is_new_sample(&self, sample: &PositionSample) -> bool {
        match self.link.last_seen {
            None => true,
            Some(l) => sample.plant_run_id != self.link.run_id || sample.seq != l,
        }
    }

    /// Tells the task that the runner received `sample` (new by
    /// [`ServoTask::is_new_sample`]) and passed it over for a newer one it gives to
    /// [`ServoTask::on_sample`] next. Only the first of a plant matters: the servo's
    /// skipped samples of a plant are counted from the first it received, so that those
    /// it had and passed over count, while those published before it was there (a servo
    /// joining a running plant) do not.
    #[inline]
    pub fn passed_over(&mut self, sample: &PositionSample) {
        if self.passed_over.is_none() {
            self.passed_over = Some((sample.plant_run_id, sample.seq));
        }
    }

    /// Queues a seek request; it takes effect at the first sample with seq ≥ `at_seq`.
    /// A non-finite target, or a full queue, is refused and counted in `seeks_rejected`.
    #[inline]
    pub fn request_seek(&mut self, r: &SeekRequest) {
        if self.seeks.push(r.at_seq, r.yr_um).is_err() {
            self.counts.seeks_rejected += 1;
        }
    }

    /// Handles `sample` (which must be new: [`ServoTask::is_new_sample`]); `received_ns`
    /// is when the adapter had it, `now_ns` reads the clock (after the law, for the
    /// compute time and the command's send stamp). Send the step's command and
    /// telemetry only if [`ServoStep::sends`].
    ///
    /// In order: on the first sample, the plant's Ts and Td must be the controller's
    /// (else [`TimingMismatch`], and nothing is counted); a restarted plant is detected
    /// and the link to it started afresh; the seeks due are applied; a refused sample is
    /// counted, coasted over and held or left unanswered; otherwise the estimator coasts
    /// over the unseen samples (at most [`MAX_COAST_SAMPLES`]) or is resynchronised, the
    /// law runs, the write gate is updated, and the command and the telemetry are built.
    /// No allocation, no lock, no system call but what `now_ns` does.
    #[inline]
    pub fn on_sample(
        &mut self,
        sample: &PositionSample,
        received_ns: u64,
        now_ns: impl Fn() -> u64,
    ) -> Result<ServoStep, TimingMismatch> {
        let seq = sample.seq;
        let timing = (sample.ts_ns, sample.td_ns, sample.delay_periods);
        let timing_ok = match self.timing_ns {
            None => {
                self.check_timing(sample)?;
                self.timing_ns = Some(timing);
                true
            }
            Some(t) => t == timing || self.check_timing(sample).is_ok(),
        };

        // Which plant is this?
        match self.link.last_seen {
            None => {
                // The run's first sample: a plant at seq > 0 is running already, and the
                // estimator starts from its measurement rather than from rest at 0.
                self.link.run_id = sample.plant_run_id;
                self.link.resync_pending = seq > 0;
            }
            Some(l) if sample.plant_run_id != self.link.run_id || seq < l => {
                self.counts.plant_restarts += 1;
                self.link = Link {
                    run_id: sample.plant_run_id,
                    resync_pending: true,
                    ..Link::default()
                };
            }
            Some(_) => {}
        }
        let link = &mut self.link;
        let unseen = link.last_seen.map_or(0, |l| seq.saturating_sub(l + 1));
        if link.first_seen.is_none() {
            link.first_seen = match self.passed_over {
                Some((run_id, first)) if run_id == link.run_id && first <= seq => Some(first),
                _ => Some(seq),
            };
        }
        self.passed_over = None;
        link.last_seen = Some(seq);
        link.blind += unseen;
        self.counts.seen += 1;

        while let Some(yr_um) = self.seeks.pop_due(seq) {
            match self.controller.seek(yr_um) {
                Ok(()) => self.counts.seeks_applied += 1,
                Err(_) => self.counts.seeks_rejected += 1,
            }
        }

        let y = sample.y_meas_um;
        // `<=` is false for NaN: a non-finite value is refused by the same comparison.
        if !(timing_ok && y.abs() <= self.max_abs_y_um) {
            return Ok(self.refuse(sample, unseen, received_ns, now_ns));
        }
        self.link.refused_run = 0;

        // The drive held our previous command through the unseen samples: advance the
        // estimator over them, unless it is to be resynchronised anyway.
        let safe = sample.safe_state != SAFE_NONE;
        self.coast_over(unseen);
        if self.link.resync_pending || safe {
            // A safe output moves the head on its own: its velocity from the last two
            // consecutive measurements (the VCM coasts at the speed it had; zero would be
            // wrong by all of it), good to the ADC step / Ts (1 nm / 25 µs = 40 µm/s) and
            // half a sample of acceleration. After a restart or an outage there is one
            // measurement only: velocity 0 (a new plant starts at rest).
            let v = match self.link.prev_meas {
                Some((s, y_prev)) if safe && !self.link.resync_pending && s + 1 == seq => {
                    (y - y_prev) / self.loop_delay.ts_s
                }
                _ => 0.0,
            };
            self.controller.resync(y, v);
            self.counts.resyncs += 1;
            self.link.resync_pending = false;
        }
        if safe {
            self.counts.safe_state_samples += 1;
        }
        let input = LawInput {
            seq,
            y_meas_um: y,
            yr_um: self.controller.reference_um(),
            timing: LoopDelay::from_ns(sample.ts_ns, sample.td_ns, sample.delay_periods),
            effective_delay_s: self.loop_delay.effective_delay_s(),
            held_before: sample.flags & FLAG_HELD != 0,
        };
        let out = self.controller.step(&input);
        self.link.blind = 0;
        self.link.prev_meas = Some((seq, y));

        let on_track = self.gate.update(y - out.telemetry.yr_um, !safe);
        self.counts.on_track += u64::from(on_track);
        let reset = self.release_retract
            && (sample.safe_state == SAFE_RETRACT || sample.safe_state == SAFE_PARKED);
        self.counts.reset_commands += u64::from(reset);
        let flags = if reset { CMD_RESET } else { 0 };
        self.last = Some((out, y));
        Ok(self.answer(
            sample,
            Answer::Law,
            out,
            y,
            flags,
            on_track,
            received_ns,
            now_ns,
        ))
    }

    fn check_timing(&self, sample: &PositionSample) -> Result<(), TimingMismatch> {
        let plant = LoopDelay::from_ns(sample.ts_ns, sample.td_ns, sample.delay_periods);
        check_timing(plant, self.loop_delay)
    }

    /// Advances the estimator over `n` samples without a measurement (already counted in
    /// `link.blind`), or marks it for a resync when the outage is too long to predict.
    #[inline]
    fn coast_over(&mut self, n: u64) {
        if self.link.resync_pending || n == 0 {
            return;
        }
        if self.link.blind > MAX_COAST_SAMPLES {
            self.link.resync_pending = true;
            return;
        }
        for _ in 0..n {
            self.controller.coast();
        }
    }

    /// A refused sample: counted, coasted over, answered with the held command or not
    /// at all. Its telemetry repeats the last answer's, with the measurement that answer
    /// used (the refused value itself would poison every analysis of the trace; the
    /// plant's sample still carries it).
    #[cold]
    fn refuse(
        &mut self,
        sample: &PositionSample,
        unseen: u64,
        received_ns: u64,
        now_ns: impl Fn() -> u64,
    ) -> ServoStep {
        let c = &mut self.counts;
        c.refused += 1;
        self.gate.break_run();
        let link = &mut self.link;
        link.refused_run = link.refused_run.saturating_add(1);
        link.prev_meas = None;
        // The unseen samples and this one: the drive holds (or gets again) the command
        // last sent over each of them.
        link.blind += 1;
        self.coast_over(unseen + 1);

        let held = self.link.refused_run <= self.hold_refused && self.link.last_answered.is_some();
        let (out, y_used) = self.last.unwrap_or_else(|| (self.idle_output(), 0.0));
        let answer = if held {
            self.counts.refused_held += 1;
            Answer::Held
        } else {
            self.counts.refused_silent += 1;
            Answer::Silent
        };
        self.answer(sample, answer, out, y_used, 0, false, received_ns, now_ns)
    }

    /// What a servo that never answered would hold: 0 V on both amplifiers.
    fn idle_output(&self) -> ControlOutput {
        let yr_um = self.controller.reference_um();
        ControlOutput {
            u_vcm_v: 0.0,
            u_pzt_v: 0.0,
            telemetry: crate::Telemetry {
                yr_um,
                yv_hat_um: 0.0,
                vv_hat_um_per_s: 0.0,
                yp_hat_um: 0.0,
                vp_hat_um_per_s: 0.0,
                gamma: 0.0,
                zeta1: self.controller.idle_zeta1(),
                u1_law_v: 0.0,
                u2_law_v: 0.0,
            },
        }
    }

    /// Builds the command and the telemetry of `sample` from `out`, counting it as
    /// answered unless `answer` is silent.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn answer(
        &mut self,
        sample: &PositionSample,
        answer: Answer,
        out: ControlOutput,
        y_used: f64,
        flags: u32,
        on_track: bool,
        received_ns: u64,
        now_ns: impl Fn() -> u64,
    ) -> ServoStep {
        let seq = sample.seq;
        let sent_ns = now_ns();
        let compute_ns = sent_ns.saturating_sub(received_ns);
        let c = &mut self.counts;
        if answer != Answer::Silent {
            // Every seq of this plant since the last answered one (or since the first
            // seen) went unanswered.
            let link = &mut self.link;
            let from = link
                .last_answered
                .map_or(link.first_seen.unwrap_or(seq), |l| l + 1);
            c.skipped += seq.saturating_sub(from);
            link.last_answered = Some(seq);
            c.answered += 1;
            c.first_seq.get_or_insert(seq);
            c.last_seq = Some(seq);
        }
        let command = Command {
            seq,
            u_vcm_v: out.u_vcm_v,
            u_pzt_v: out.u_pzt_v,
            received_ns,
            sent_ns,
            skipped_total: c.skipped,
            flags,
            reserved: 0,
        };
        let t = &out.telemetry;
        let telemetry = ServoTelemetry {
            seq,
            yr_um: t.yr_um,
            y_meas_um: y_used,
            yv_hat_um: t.yv_hat_um,
            vv_hat_um_per_s: t.vv_hat_um_per_s,
            yp_hat_um: t.yp_hat_um,
            vp_hat_um_per_s: t.vp_hat_um_per_s,
            gamma: t.gamma,
            zeta1: t.zeta1,
            u1_law_v: t.u1_law_v,
            u2_law_v: t.u2_law_v,
            u_vcm_v: out.u_vcm_v,
            u_pzt_v: out.u_pzt_v,
            sample_published_ns: sample.published_ns,
            received_ns,
            sent_ns,
            compute_ns,
            skipped_total: c.skipped,
            seeks_applied: c.seeks_applied,
            seeks_rejected: c.seeks_rejected,
            samples_refused_total: c.refused,
            plant_restarts_total: c.plant_restarts,
            mode: self.wire_mode,
            on_track: u32::from(on_track),
        };
        ServoStep {
            command,
            telemetry,
            output: out,
            answer,
        }
    }

    /// A seek applied at once (the in-process runner's [`ControlLaw::seek`], counted as a
    /// request that was due now).
    pub fn seek_now(&mut self, yr_um: f64) -> Result<(), crate::SeekError> {
        match self.controller.seek(yr_um) {
            Ok(()) => {
                self.counts.seeks_applied += 1;
                Ok(())
            }
            Err(e) => {
                self.counts.seeks_rejected += 1;
                Err(e)
            }
        }
    }

    /// The control law.
    pub fn controller(&self) -> &L {
        &self.controller
    }

    /// The control law, mutable (analysis hooks of a law of your own).
    pub fn controller_mut(&mut self) -> &mut L {
        &mut self.controller
    }
}
