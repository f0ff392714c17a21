//! What a plant run did: tick accounting, latency percentiles, the real-time knobs in
//! effect. Written as JSON (`--summary`) and as one line on stdout.

use host_doctor::DoctorVerdict;
use node_runtime::fmt::fmt_ns;
use node_runtime::safety::SafeOutput;
use node_runtime::{ClockMode, LatencyStats, RtReport, WaitMode};
use serde::{Deserialize, Serialize};
use wire::SafeStateCode;

use super::ServoLoss;
use crate::task::SafetyEvent;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// A bounded run published and applied all its samples.
    Completed,
    /// SIGINT/SIGTERM (the stop flag) ended it at a tick boundary.
    StoppedBySignal,
    /// Lockstep: the servo did not answer a sample within the peer timeout.
    ServoStoppedAnswering,
    /// The servo's command publisher disappeared without answering.
    ServoVanished,
}

/// The record of one plant run (`--summary FILE`, pretty JSON).
///
/// Invariant: `ticks == answered + missed`. A tick is answered when its command arrived in
/// time (realtime: by t_k + Td) with finite voltages; it was applied, unless a retract
/// was latched (`latched_commands`). Otherwise it is a miss: the previous command was
/// held, or, from the `trip_after_misses`-th miss in a row, the safe output applied.
/// Rejected (non-finite) commands are misses and are also counted in
/// `rejected_commands`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSummary {
    /// The instance name.
    pub instance: String,
    /// `realtime` or `lockstep`.
    pub clock: ClockMode,
    /// How the plant waited for commands: `spin` or `event`.
    pub wait: WaitMode,
    /// Sample period Ts, s.
    pub ts_s: f64,
    /// Computation delay Td, s (command k acts from t_k + Td).
    pub td_s: f64,
    /// Seed of the drive's disturbances.
    pub seed: u64,
    /// Samples asked for (null: run until a signal).
    pub samples_requested: Option<u64>,
    /// Ticks run (sample published, model stepped, truth published).
    pub ticks: u64,
    /// Ticks whose command was applied.
    pub answered: u64,
    /// Ticks that held the previous command (late, absent or rejected command).
    pub missed: u64,
    /// Commands that arrived after their deadline and were dropped.
    pub late_commands: u64,
    /// Commands refused for a non-finite voltage (each one also a miss).
    pub rejected_commands: u64,
    /// Commands for a sample not yet published, or a second answer to an answered one
    /// (a protocol error of the servo); dropped.
    pub unexpected_commands: u64,
    /// Whether SIGINT/SIGTERM ended the run.
    pub stopped_by_signal: bool,
    /// How the run ended.
    pub outcome: Outcome,
    /// Truths recorded in the trace (0 without `--trace`).
    pub trace_rows: u64,
    /// Truths that did not fit in the trace buffer and are not in the trace file.
    pub trace_dropped: u64,
    /// Wall-clock time from the first tick to the end of the last, s.
    pub wall_s: f64,
    /// Spin margin of the realtime pacing, µs.
    pub spin_margin_us: u64,
    /// Yield margin of the realtime pacing, µs (None: it never yielded).
    #[serde(default)]
    pub yield_margin_us: Option<u64>,
    /// Command arrival minus sample publication, ns, over answered ticks.
    pub round_trip_ns: LatencyStats,
    /// Wake-up minus deadline, ns, over all ticks (lockstep: all 0).
    pub lateness_ns: LatencyStats,
    /// The amplifier watchdog's safe output: `hold`, `coast` or `retract`.
    pub safe_output: SafeOutput,
    /// Missed commands in a row at which the watchdog trips.
    pub trip_after_misses: u32,
    /// What the plant does when the servo goes: `stop` or `keep-running`.
    pub servo_loss: ServoLoss,
    /// Answered ticks whose command was not applied: a retract was latched (they are
    /// in `answered`).
    pub latched_commands: u64,
    /// Amplifier-watchdog trips.
    pub watchdog_trips: u64,
    /// Crash-stop impacts.
    pub crash_stops: u64,
    /// The safe state at the end of the run (`none` … `parked`).
    pub final_safe_state: SafeStateCode,
    /// Every safety transition (watchdog tripped, recovered, parked, crash stop, reset)
    /// with its tick and cause, up to the task's log capacity.
    pub events: Vec<SafetyEvent>,
    /// Events beyond the log's capacity (they are in the truth trace).
    pub events_dropped: u64,
    /// Realtime: times the servo's command publisher was found gone.
    pub servo_losses: u64,
    /// Realtime: times a servo answered again after one was lost (a hot restart).
    pub servo_takeovers: u64,
    /// Which real-time knobs took effect.
    pub rt: RtReport,
    /// What the doctor said of this host: the launcher's quick doctor (`--doctor`), or
    /// the node's own static checks (`scope: static_only`).
    pub doctor: DoctorVerdict,
}

impl PlantSummary {
    /// Missed ticks as a percentage of all ticks (0 when no tick ran).
    pub fn miss_percent(&self) -> f64 {
        if self.ticks == 0 {
            0.0
        } else {
            100.0 * self.missed as f64 / self.ticks as f64
        }
    }

    /// The one-line summary printed on stdout:
    /// `plant-node[bench] realtime: 40000 ticks, 39990 answered, 10 missed (0.025 %), 0
    /// late dropped, 0 rejected, 0 unexpected; round trip p50 1.3 µs p99 2.9 µs p99.9 8.1 µs
    /// max 21 µs; lateness p50 … max …; rt cpu=off mlock=off fifo=off slack=1ns; host
    /// cannot hold 40 kHz (static checks only)`, with
    /// `; trace dropped N` and `; stopped by signal` / `; servo vanished` appended when
    /// they apply.
    pub fn line(&self) -> String {
        let rt = &self.round_trip_ns;
        let la = &self.lateness_ns;
        let mut s = format!(
            "plant-node[{}] {}: {} ticks, {} answered, {} missed ({:.3} %), {} late dropped, \
             {} rejected, {} unexpected; round trip p50 {} p99 {} p99.9 {} max {}; \
             lateness p50 {} p99 {} p99.9 {} max {}; rt {}; {}",
            self.instance,
            self.clock.as_str(),
            self.ticks,
            self.answered,
            self.missed,
            self.miss_percent(),
            self.late_commands,
            self.rejected_commands,
            self.unexpected_commands,
            fmt_ns(rt.p50_ns),
            fmt_ns(rt.p99_ns),
            fmt_ns(rt.p999_ns),
            fmt_ns(rt.max_ns),
            fmt_ns(la.p50_ns),
            fmt_ns(la.p99_ns),
            fmt_ns(la.p999_ns),
            fmt_ns(la.max_ns),
            self.rt.summary(),
            self.doctor.short(),
        );
        if self.watchdog_trips > 0
            || self.crash_stops > 0
            || self.final_safe_state.0 != wire::SAFE_NONE
        {
            s.push_str(&format!(
                "; watchdog trips {} ({} after {} misses), crash stops {}, ends in safe state {}",
                self.watchdog_trips,
                self.safe_output.as_str(),
                self.trip_after_misses,
                self.crash_stops,
                wire::safe_state_name(self.final_safe_state.0).unwrap_or("unknown"),
            ));
        }
        if self.servo_takeovers > 0 {
            s.push_str(&format!(
                "; servo taken over {} times",
                self.servo_takeovers
            ));
        }
        if self.trace_dropped > 0 {
            s.push_str(&format!("; trace dropped {}", self.trace_dropped));
        }
        match self.outcome {
            Outcome::Completed => {}
            Outcome::StoppedBySignal => s.push_str("; stopped by signal"),
            Outcome::ServoStoppedAnswering => s.push_str("; servo stopped answering"),
            Outcome::ServoVanished => s.push_str("; servo vanished"),
        }
        s
    }
}
