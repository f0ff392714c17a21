//! What a bridge run reports: the link test, the counts, the board's faults and
//! statistics, the servo's answer times.

use node_runtime::stats::LatencyStats;
use serde::Serialize;

use crate::forward::LinkCounts;

/// How the run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BridgeOutcome {
    /// Not armed yet.
    NotStarted,
    /// The bounded run's last sample was answered; the board was disarmed.
    Completed,
    /// SIGINT/SIGTERM; the board was disarmed.
    StoppedBySignal,
    /// The board stopped sending samples.
    BoardStopped,
    /// The servo vanished; the board was asked for its safe state.
    ServoVanished,
    /// The leaky error counter tripped; the board was asked for its safe state.
    LinkFaulted,
}

/// The link test before arming.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkTestSummary {
    /// Pings sent.
    pub sent: u32,
    /// Pings unanswered within the timeout.
    pub lost: u32,
    /// Round trips of the answered ones, ns.
    pub round_trip_ns: LatencyStats,
    /// The smallest D that fits (u32::MAX: none).
    pub required_delay_periods: u32,
    /// The verdict on the asked D, with its numbers.
    pub verdict: String,
    /// Whether the asked D fits.
    pub fits: bool,
}

/// One `Fault` the board sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct BoardFault {
    /// `Fault.code` (1 command misses, 2 watchdog, 3 error counter, 4 host request).
    pub code: u16,
    /// The board tick it happened at.
    pub tick: u32,
}

/// The newest `Stats` of the board (its counts of what it received, since `Arm`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BoardStats {
    /// The board tick of the report.
    pub tick: u32,
    /// Datagrams received.
    pub received: u32,
    /// Dropped: foreign or undecodable.
    pub dropped: u32,
    /// Commands that came after their instant.
    pub late: u32,
    /// Second commands for one tick.
    pub duplicate: u32,
    /// Commands older than one already received.
    pub out_of_order: u32,
    /// Frames that failed decoding.
    pub bad: u32,
    /// Round-trip mean, ns.
    pub rtt_mean_ns: u32,
    /// Round-trip max, ns.
    pub rtt_max_ns: u32,
    /// Clock offset host − board, ns.
    pub clock_offset_ns: i64,
}

impl From<dsa_protocol::Stats> for BoardStats {
    fn from(s: dsa_protocol::Stats) -> Self {
        Self {
            tick: s.tick,
            received: s.received,
            dropped: s.dropped,
            late: s.late,
            duplicate: s.duplicate,
            out_of_order: s.out_of_order,
            bad: s.bad,
            rtt_mean_ns: s.rtt_mean_ns,
            rtt_max_ns: s.rtt_max_ns,
            clock_offset_ns: s.clock_offset_ns,
        }
    }
}

/// The summary of a bridge run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BridgeSummary {
    /// The instance.
    pub instance: String,
    /// The board's address.
    pub board: String,
    /// The board's id (its `HelloAck`), as text.
    pub board_id: String,
    /// The session.
    pub session_id: u64,
    /// `realtime` or `lockstep`.
    pub clock: String,
    /// Ts, Td (ns) and D.
    pub ts_ns: u32,
    /// Td, ns.
    pub td_ns: u32,
    /// D, periods.
    pub delay_periods: u32,
    /// The link test.
    pub link_test: Option<LinkTestSummary>,
    /// How the run ended.
    pub outcome: BridgeOutcome,
    /// The forwarder's counts.
    pub counts: LinkCounts,
    /// Datagrams refused by pinning or decoding, by class.
    pub refused_foreign_peer: u64,
    /// Of another session.
    pub refused_foreign_session: u64,
    /// Undecodable.
    pub refused_undecodable: u64,
    /// Frames of a kind the bridge does not expect while armed (a late HelloAck, say).
    pub unexpected_frames: u64,
    /// The board's faults, in order.
    pub faults: Vec<BoardFault>,
    /// The board's newest statistics.
    pub board_stats: Option<BoardStats>,
    /// Sample published → servo command seen by the bridge, ns (the IPC round trip, as
    /// plant-node measures it).
    pub servo_round_trip_ns: LatencyStats,
    /// The real-time knobs as applied.
    pub rt: String,
    /// Truths not kept in the `--trace` file because its buffer was full.
    pub trace_dropped: u64,
}

impl BridgeSummary {
    /// The run in one line: `bridge-node: Completed: 40000 samples, 40000 commands (0
    /// late), 0 lost, board held 0 ticks, 0 datagrams refused`.
    pub fn line(&self) -> String {
        let c = &self.counts;
        format!(
            "bridge-node: {:?}: {} samples, {} commands ({} late), {} lost, board held {} ticks, {} datagrams refused",
            self.outcome,
            c.samples,
            c.commands_forwarded,
            c.commands_late,
            c.lost_samples,
            c.board_held,
            c.refused_datagrams
        )
    }
}
