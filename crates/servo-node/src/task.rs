//! The servo as a pure task: one [`PositionSample`] in, one [`Command`] and one
//! [`ServoTelemetry`] out, with no transport, no clock of its own and no allocation.
//!
//! As copper-rs does with its tasks, the algorithm (the [`Controller`]) sits behind a
//! thin adapter, and every runner calls the same adapter: the `servo-node` process over
//! iceoryx2, the in-process closed loop of `launch`, and the tests. What the servo does
//! with a sample (which seeks are due, how many samples went unanswered, the estimator
//! coasting over them, the plant's timing check, the conversion into the wire
//! messages and every counter in them) therefore exists once, and lockstep over IPC
//! equals the in-process run in every column but the wall-clock stamps.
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

use node_runtime::timing::{check_timing, TimingMismatch};
use wire::{Command, PositionSample, SeekRequest, ServoTelemetry};

use crate::seeks::SeekQueue;
use crate::{ControlOutput, Controller, ControllerConfig, ControllerConfigError, Mode};

/// Pending seeks a servo holds unless told otherwise (allocated before the loop): the
/// node's and the in-process runner's queue.
pub const SEEK_QUEUE_CAPACITY: usize = 256;

/// Most unanswered samples the estimator is advanced over before the next answer
/// (1 ms at 40 kHz); a longer gap is an outage the estimator cannot bridge by prediction.
pub const MAX_COAST_SAMPLES: u64 = 40;

/// What one sample produced: the command to send first, then the telemetry, and the
/// controller's own output (for in-process traces).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoStep {
    /// The command that answers the sample.
    pub command: Command,
    /// What the controller did with it.
    pub telemetry: ServoTelemetry,
    /// The law's output as the controller gave it.
    pub output: ControlOutput,
}

/// The servo's counters (all of them also travel in the messages or the summary).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServoCounts {
    /// Samples answered.
    pub answered: u64,
    /// Samples left unanswered: the seq gaps between answered samples (passed over for
    /// a newer one, or dropped from the transport's buffer while the node was
    /// descheduled), and the seqs before the first answered sample.
    pub skipped: u64,
    /// Seek requests applied.
    pub seeks_applied: u64,
    /// Seek requests refused (non-finite target, or the pending queue was full).
    pub seeks_rejected: u64,
    /// The first sample answered.
    pub first_seq: Option<u64>,
    /// The last sample answered.
    pub last_seq: Option<u64>,
}

/// The servo: the controller, its pending seeks and its counters.
#[derive(Debug)]
pub struct ServoTask {
    controller: Controller,
    mode: Mode,
    seeks: SeekQueue,
    counts: ServoCounts,
}

impl ServoTask {
    /// A servo running the controller of `cfg`, holding up to `seek_capacity` pending
    /// seeks (allocated now).
    pub fn new(
        cfg: &ControllerConfig,
        seek_capacity: usize,
    ) -> Result<Self, ControllerConfigError> {
        Ok(Self {
            controller: Controller::new(cfg)?,
            mode: cfg.mode,
            seeks: SeekQueue::with_capacity(seek_capacity),
            counts: ServoCounts::default(),
        })
    }

    /// The controller's mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The counters so far.
    pub fn counts(&self) -> ServoCounts {
        self.counts
    }

    /// Seek requests still waiting for their `at_seq`.
    pub fn seeks_pending(&self) -> usize {
        self.seeks.len()
    }

    /// Whether a sample with this seq would be answered: only samples newer than the
    /// last answered one are (a repeated or older one is stale).
    #[inline]
    pub fn is_new(&self, seq: u64) -> bool {
        self.counts.last_seq.map_or(true, |l| seq > l)
    }

    /// Queues a seek request; it takes effect at the first sample with seq ≥ `at_seq`.
    /// A non-finite target, or a full queue, is refused and counted in `seeks_rejected`.
    #[inline]
    pub fn request_seek(&mut self, r: &SeekRequest) {
        if self.seeks.push(r.at_seq, r.yr_um).is_err() {
            self.counts.seeks_rejected += 1;
        }
    }

    /// Answers `sample` (which must be new: [`ServoTask::is_new`]); `received_ns` is
    /// when the adapter had it, `now_ns` reads the clock (after the law, for the compute
    /// time and the command's send stamp).
    ///
    /// In order: on the first sample, the plant's Ts and Td must be the controller's
    /// (else [`TimingMismatch`], and nothing is counted); the seq gap since the last
    /// answered sample is counted as skipped; the seeks due are applied; the estimator
    /// coasts over the unanswered samples (at most [`MAX_COAST_SAMPLES`]); the law runs;
    /// the command and the telemetry are built. No allocation, no lock, no system call
    /// but what `now_ns` does.
    #[inline]
    pub fn on_sample(
        &mut self,
        sample: &PositionSample,
        received_ns: u64,
        now_ns: impl Fn() -> u64,
    ) -> Result<ServoStep, TimingMismatch> {
        let seq = sample.seq;
        let c = &mut self.counts;
        if c.first_seq.is_none() {
            let t = &self.controller.config().timing;
            check_timing(
                sample.ts_ns as f64 * 1e-9,
                sample.td_ns as f64 * 1e-9,
                t.ts_s,
                t.td_s,
            )?;
            c.first_seq = Some(seq);
        }
        // Every seq between the last answered sample and this one goes unanswered:
        // counting the gap counts both the ones passed over and the ones the transport
        // dropped while the node was descheduled.
        let gap = match c.last_seq {
            Some(l) => seq - l - 1,
            None => seq,
        };
        c.skipped += gap;

        while let Some(yr_um) = self.seeks.pop_due(seq) {
            match self.controller.seek(yr_um) {
                Ok(()) => c.seeks_applied += 1,
                Err(_) => c.seeks_rejected += 1,
            }
        }
        // The plant held the previous command through the unanswered samples: advance
        // the estimator over them so that the law acts on where the actuators are now.
        if c.last_seq.is_some() {
            for _ in 0..gap.min(MAX_COAST_SAMPLES) {
                self.controller.coast();
            }
        }
        let out = self.controller.step(sample.y_meas_um);
        let sent_ns = now_ns();
        let compute_ns = sent_ns.saturating_sub(received_ns);
        c.answered += 1;
        c.last_seq = Some(seq);

        let command = Command {
            seq,
            u_vcm_v: out.u_vcm_v,
            u_pzt_v: out.u_pzt_v,
            received_ns,
            sent_ns,
            skipped_total: c.skipped,
            flags: 0,
            reserved: 0,
        };
        let t = &out.telemetry;
        let telemetry = ServoTelemetry {
            seq,
            yr_um: t.yr_um,
            y_meas_um: sample.y_meas_um,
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
            samples_refused_total: 0,
            plant_restarts_total: 0,
            mode: self.mode.wire_code(),
            on_track: 0,
        };
        Ok(ServoStep {
            command,
            telemetry,
            output: out,
        })
    }

    /// A seek applied at once (the in-process runner's [`Controller::seek`], counted as a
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

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seq: u64) -> PositionSample {
        PositionSample {
            seq,
            ts_ns: 25_000,
            td_ns: 10_000,
            ..Default::default()
        }
    }

    #[test]
    fn gaps_are_skipped_and_counted_in_every_message() {
        let mut t = ServoTask::new(&ControllerConfig::default(), 4).unwrap();
        assert!(t.is_new(0));
        t.on_sample(&sample(2), 0, || 0).unwrap();
        assert!(!t.is_new(2) && !t.is_new(1) && t.is_new(3));
        let s = t.on_sample(&sample(7), 0, || 0).unwrap();
        assert_eq!(s.command.skipped_total, 2 + 4);
        assert_eq!(s.telemetry.skipped_total, 6);
        assert_eq!(t.counts().answered, 2);
        assert_eq!(t.counts().first_seq, Some(2));
    }

    #[test]
    fn seeks_wait_for_their_sample_and_bad_ones_are_counted() {
        let mut t = ServoTask::new(&ControllerConfig::default(), 2).unwrap();
        t.request_seek(&SeekRequest {
            request_id: 0,
            yr_um: 1.0,
            at_seq: 3,
        });
        t.request_seek(&SeekRequest {
            request_id: 1,
            yr_um: f64::NAN,
            at_seq: 0,
        });
        assert_eq!(t.counts().seeks_rejected, 1);
        for k in 0..3 {
            assert_eq!(
                t.on_sample(&sample(k), 0, || 0).unwrap().telemetry.yr_um,
                0.0
            );
        }
        let s = t.on_sample(&sample(3), 0, || 0).unwrap();
        assert_eq!((s.telemetry.yr_um, s.telemetry.seeks_applied), (1.0, 1));
        assert_eq!(t.seeks_pending(), 0);
    }

    #[test]
    fn a_plant_of_another_timing_is_refused_on_its_first_sample() {
        let mut t = ServoTask::new(&ControllerConfig::default(), 1).unwrap();
        let bad = PositionSample {
            ts_ns: 20_000,
            ..sample(0)
        };
        let e = t.on_sample(&bad, 0, || 0).unwrap_err();
        assert!(
            e.to_string().starts_with("the plant runs Ts = 20 µs"),
            "{e}"
        );
        assert_eq!(t.counts(), ServoCounts::default());
    }

    #[test]
    fn the_injected_clock_stamps_the_command() {
        let mut t = ServoTask::new(&ControllerConfig::default(), 1).unwrap();
        let s = t.on_sample(&sample(0), 1_000, || 1_250).unwrap();
        assert_eq!((s.command.received_ns, s.command.sent_ns), (1_000, 1_250));
        assert_eq!(s.telemetry.compute_ns, 250);
        assert_eq!(s.telemetry.mode, wire::MODE_PROPOSED);
    }
}
