//! `summary.json`: what a run did, counted.

use std::net::SocketAddr;

use dsa_protocol::RejectReason;
use serde::Serialize;
use wire::trace::TraceBuffer;
use wire::{PlantTruth, SafeStateCode, SAFE_NONE};

use crate::board::{Board, BoardCounts, FaultRecord, Refusal};
use crate::config::{BoardClock, Plan};

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// The configured `samples` ticks ran.
    Completed,
    /// A bounded run's host sent `Disarm`.
    Disarmed,
    /// SIGINT/SIGTERM (or the caller's stop flag).
    StoppedBySignal,
}

/// The pin filter's classes, counted over the whole run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct PinSummary {
    /// Accepted.
    pub accepted: u64,
    /// From another address than the pinned host.
    pub foreign_peer: u64,
    /// From the pinned host, naming another session.
    pub foreign_session: u64,
    /// Refused by decode.
    pub undecodable: u64,
}

/// A refusal with its reason's name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct RefusalSummary {
    /// The refusal.
    #[serde(flatten)]
    pub refusal: Refusal,
    /// `ts-unsupported`, `major-mismatch`, ...
    pub reason: &'static str,
}

fn reason_name(code: u16) -> &'static str {
    match RejectReason::from_code(code) {
        Some(RejectReason::MajorMismatch) => "major-mismatch",
        Some(RejectReason::SchemaMismatch) => "schema-mismatch",
        Some(RejectReason::TsUnsupported) => "ts-unsupported",
        Some(RejectReason::TdUnsupported) => "td-unsupported",
        Some(RejectReason::DelayUnsupported) => "delay-unsupported",
        Some(RejectReason::Busy) => "busy",
        Some(RejectReason::UnknownSession) => "unknown-session",
        None => "unknown",
    }
}

/// The run's summary (`summary.json`). Invariant: `ticks == answered + missed + priming`.
#[derive(Debug, Clone, Serialize)]
pub struct BoardSummary {
    /// The board id, as text.
    pub board_id: String,
    /// The bound address.
    pub listen: SocketAddr,
    /// `realtime` or `virtual`.
    pub clock: BoardClock,
    /// Ts, ns.
    pub ts_ns: u32,
    /// Td, ns.
    pub td_ns: u32,
    /// D of the armed session, periods (none: never armed).
    pub delay_periods: Option<u32>,
    /// M, the amplifier watchdog's trip count.
    pub trip_after_misses: u32,
    /// The drive's safe output.
    pub safe_output: node_runtime::safety::SafeOutput,
    /// W, the link watchdog's ticks.
    pub watchdog_ticks: u32,
    /// The seed.
    pub seed: u64,
    /// The board tick of the first armed tick.
    pub first_tick: u32,
    /// The session of the first `Arm` (none: never armed).
    pub session_id: Option<u64>,
    /// The configured bound, ticks.
    pub samples_requested: Option<u64>,
    /// How it ended.
    pub outcome: Outcome,
    /// Ticks run.
    pub ticks: u64,
    /// Ticks whose command was applied.
    pub answered: u64,
    /// Ticks without a command to apply.
    pub missed: u64,
    /// The first D ticks (nothing due yet).
    pub priming: u64,
    /// Commands after their instant, dropped.
    pub late: u64,
    /// Commands for a tick not sampled yet, or a repeat, dropped.
    pub unexpected: u64,
    /// Non-finite commands, refused (each a miss).
    pub rejected: u64,
    /// Answered ticks not applied because a retract was latched.
    pub latched_commands: u64,
    /// Amplifier-watchdog trips (M misses, and the safe state taken at once).
    pub amplifier_trips: u64,
    /// Crash-stop impacts.
    pub crash_stops: u64,
    /// The safe state at the end.
    pub final_safe_state: SafeStateCode,
    /// The board's own counts (link watchdog trips among them).
    pub board: BoardCounts,
    /// The pin filter's counts per class.
    pub pin: PinSummary,
    /// The faults latched, with their ticks.
    pub faults: Vec<FaultRecord>,
    /// The frames refused with a `Reject`.
    pub refusals: Vec<RefusalSummary>,
    /// Truth rows written.
    pub trace_rows: u64,
    /// Truth rows that did not fit the buffer.
    pub trace_dropped: u64,
    /// Datagrams that could not be sent.
    pub send_errors: u64,
    /// Receive failures.
    pub recv_errors: u64,
    /// Replies that did not fit the outbox.
    pub outbox_overflow: u64,
    /// Wall time of the run, s.
    pub wall_s: f64,
}

impl BoardSummary {
    /// The summary of a run that ended.
    pub(crate) fn of(
        plan: &Plan,
        board: &Board,
        listen: SocketAddr,
        outcome: Outcome,
        trace: &TraceBuffer<PlantTruth>,
        (send_errors, recv_errors, outbox_overflow): (u64, u64, u64),
        wall_s: f64,
    ) -> BoardSummary {
        let c = board.plant_counts();
        let p = board.pin_counts();
        let id_len = plan.board_id.iter().position(|&b| b == 0).unwrap_or(16);
        BoardSummary {
            board_id: String::from_utf8_lossy(&plan.board_id[..id_len]).into_owned(),
            listen,
            clock: plan.config.clock,
            ts_ns: plan.timing.ts_ns,
            td_ns: plan.timing.td_ns,
            delay_periods: board.task().map(|t| t.delay_periods()),
            trip_after_misses: plan.drive.protection.trip_after_misses,
            safe_output: plan.drive.protection.safe_output,
            watchdog_ticks: plan.config.watchdog_ticks,
            seed: plan.config.seed,
            first_tick: board.first_tick(),
            session_id: board.first_session(),
            samples_requested: plan.config.samples,
            outcome,
            ticks: c.ticks,
            answered: c.answered,
            missed: c.missed,
            priming: c.priming,
            late: c.late,
            unexpected: c.unexpected,
            rejected: c.rejected,
            latched_commands: c.latched,
            amplifier_trips: c.watchdog_trips,
            crash_stops: c.crash_stops,
            final_safe_state: SafeStateCode(board.task().map_or(SAFE_NONE, |t| t.safe_state())),
            board: board.counts(),
            pin: PinSummary {
                accepted: p.accepted,
                foreign_peer: p.foreign_peer,
                foreign_session: p.foreign_session,
                undecodable: p.undecodable,
            },
            faults: board.faults().to_vec(),
            refusals: board
                .refusals()
                .iter()
                .map(|&refusal| RefusalSummary {
                    refusal,
                    reason: reason_name(refusal.reason_code),
                })
                .collect(),
            trace_rows: trace.rows().len() as u64,
            trace_dropped: trace.dropped(),
            send_errors,
            recv_errors,
            outbox_overflow,
            wall_s,
        }
    }

    /// The one line the binary prints.
    pub fn line(&self) -> String {
        format!(
            "board-emu: {} ticks (answered {}, missed {}, priming {}), late {}, unexpected {}, \
             foreign {}, faults {}, link watchdog trips {}, {:?} on {} ({})",
            self.ticks,
            self.answered,
            self.missed,
            self.priming,
            self.late,
            self.unexpected,
            self.pin.foreign_peer + self.pin.foreign_session,
            self.faults.len(),
            self.board.link_watchdog_trips,
            self.outcome,
            self.listen,
            self.clock.as_str(),
        )
    }
}
