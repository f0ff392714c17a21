//! What a servo run did: the `--summary` JSON, and one line on stdout.

use host_doctor::DoctorVerdict;
use node_runtime::fmt::fmt_ns;
use node_runtime::{LatencyStats, RtReport, WaitMode};
use serde::{Deserialize, Serialize};

use crate::task::ServoCounts;

/// Why the loop ended (exit 0 in every case).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndedBy {
    /// The plant's sample carrying `FLAG_LAST` was answered.
    LastSample,
    /// SIGINT/SIGTERM (the stop flag).
    Signal,
    /// The plant was lost with `--plant-loss stop`: no sample for
    /// [`super::PLANT_GONE_AFTER`] and the sample service has no publisher any more (the
    /// plant ended without a last sample, or died and was reaped), or no sample for
    /// `--plant-timeout-ms` at all (hung, stopped, or killed and not yet reaped).
    PlantGone,
}

/// What a run did: the `--summary` JSON, and one line on stdout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoSummary {
    /// The instance served.
    pub instance: String,
    /// The law that ran, by its name in the contract's mode table (`wire::MODES`):
    /// `proposed`, `conventional`, `vcm-only`, or `user` for a law of your own.
    pub mode: String,
    /// How the servo waited for samples.
    pub wait: WaitMode,
    /// Samples answered with a command.
    pub answered: u64,
    /// Samples never answered, counted from the seq gaps between answered ones: passed
    /// over for a newer one, or dropped from the subscriber's buffer while this node
    /// was descheduled.
    pub skipped: u64,
    /// Samples ignored because their seq was not newer than the last answered one.
    pub stale_ignored: u64,
    /// Seek requests applied.
    pub seeks_applied: u64,
    /// Seek requests refused (non-finite target, or the pending queue was full).
    pub seeks_rejected: u64,
    /// Seek requests still pending when the run ended (their `at_seq` never came).
    pub seeks_pending: u64,
    /// The first sample answered.
    pub first_seq: Option<u64>,
    /// The last sample answered.
    pub last_seq: Option<u64>,
    /// Why the run ended.
    pub ended_by: EndedBy,
    /// Telemetry rows not in the trace because it was full.
    pub trace_dropped: u64,
    /// From the first sample to the end of the loop, s (0 if no sample came).
    pub wall_s: f64,
    /// Sample published → servo has it, ns.
    pub wake_latency_ns: LatencyStats,
    /// Servo has the sample → seeks handled and the law computed, ns.
    pub compute_ns: LatencyStats,
    /// Which real-time knobs took effect.
    pub rt: RtReport,
    /// What failing safely did.
    pub safety: SafetyCounts,
    /// What the doctor said of this host: the launcher's quick doctor (`--doctor`), or
    /// the node's own static checks (`scope: static_only`).
    pub doctor: DoctorVerdict,
}

/// What failing safely did in a run (the `safety` object of the summary).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyCounts {
    /// Samples refused at the edge (non-finite, beyond `edge.max_abs_y_um`, another
    /// timing): none reached the law or the estimator.
    pub samples_refused: u64,
    /// Of those, answered with the held previous command.
    pub refused_held: u64,
    /// Of those, not answered (the drive's watchdog took over).
    pub refused_unanswered: u64,
    /// Plant restarts detected (another run id, or seq going back).
    pub plant_restarts: u64,
    /// Estimator resynchronisations to a measurement (restarts, safe outputs, a running
    /// plant joined, outages too long to coast over).
    pub resyncs: u64,
    /// Samples at which the drive applied a safe output instead of the commands.
    pub safe_state_samples: u64,
    /// Commands sent with `CMD_RESET` (`--release-retract`).
    pub reset_commands: u64,
    /// Times the plant was lost (`--plant-timeout-ms`, or its publisher gone).
    pub plant_losses: u64,
    /// Samples seen, answered or not.
    pub samples_seen: u64,
    /// Samples with writes inhibited (`on_track` = 0).
    pub write_inhibited_samples: u64,
    /// Their share of the samples seen, 0..=1 (0 if none was seen).
    pub write_inhibited_share: f64,
}

impl SafetyCounts {
    /// The summary's counts from the task's, and the node's plant losses.
    pub fn of(c: &ServoCounts, plant_losses: u64) -> Self {
        let inhibited = c.write_inhibited();
        Self {
            samples_refused: c.refused,
            refused_held: c.refused_held,
            refused_unanswered: c.refused_silent,
            plant_restarts: c.plant_restarts,
            resyncs: c.resyncs,
            safe_state_samples: c.safe_state_samples,
            reset_commands: c.reset_commands,
            plant_losses,
            samples_seen: c.seen,
            write_inhibited_samples: inhibited,
            write_inhibited_share: if c.seen == 0 {
                0.0
            } else {
                inhibited as f64 / c.seen as f64
            },
        }
    }
}

impl ServoSummary {
    /// The line printed at the end of a run.
    pub fn line(&self) -> String {
        let w = &self.wake_latency_ns;
        let c = &self.compute_ns;
        format!(
            "servo-node[{}] {}: {} answered, {} skipped, {} seeks applied, {} rejected; \
             wake-up p50 {} p99 {} p99.9 {} max {}; compute p50 {} p99 {} max {}; rt {}; \
             {} refused, {} plant restarts, {} resyncs, writes inhibited {:.1} %; {}",
            self.instance,
            self.mode,
            self.answered,
            self.skipped,
            self.seeks_applied,
            self.seeks_rejected,
            fmt_ns(w.p50_ns),
            fmt_ns(w.p99_ns),
            fmt_ns(w.p999_ns),
            fmt_ns(w.max_ns),
            fmt_ns(c.p50_ns),
            fmt_ns(c.p99_ns),
            fmt_ns(c.max_ns),
            self.rt.summary(),
            self.safety.samples_refused,
            self.safety.plant_restarts,
            self.safety.resyncs,
            100.0 * self.safety.write_inhibited_share,
            self.doctor.short(),
        )
    }
}
