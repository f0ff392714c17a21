//! The timing figures the monitor records, and the histogram each is recorded into.

use serde::{Deserialize, Serialize};
use wire::{PlantTruth, ServoTelemetry};

/// A histogram of a timing figure: the runtime's latency histogram (1 ns … 60 s, 3
/// significant digits, its counters touched), the one every node records into, so that
/// the monitor's `.hgrm` files and percentiles compare with the nodes' summaries.
pub use node_runtime::stats::latency_histogram as new_timing_histogram;

/// The timing figures the monitor records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimingFigure {
    /// Plant wake-up minus deadline (cyclictest).
    TickLateness,
    /// |interval between two wake-ups − Ts| (LinuxCNC).
    PeriodJitter,
    /// Sample published → command at the plant.
    RoundTrip,
    /// Sample published → servo has it.
    ServoWakeup,
    /// Controller computation per sample.
    ServoCompute,
}

impl TimingFigure {
    /// Every figure, in the order of the summary.
    pub const ALL: [TimingFigure; 5] = [
        TimingFigure::TickLateness,
        TimingFigure::PeriodJitter,
        TimingFigure::RoundTrip,
        TimingFigure::ServoWakeup,
        TimingFigure::ServoCompute,
    ];

    /// Position in [`TimingFigure::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The name used in file names, tags and JSON keys: `tick_lateness`, ….
    pub fn name(self) -> &'static str {
        match self {
            TimingFigure::TickLateness => "tick_lateness",
            TimingFigure::PeriodJitter => "period_jitter",
            TimingFigure::RoundTrip => "round_trip",
            TimingFigure::ServoWakeup => "servo_wakeup",
            TimingFigure::ServoCompute => "servo_compute",
        }
    }

    /// The figure named `name` ([`TimingFigure::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// What the figure measures, in words, with its source fields.
    pub fn definition(self) -> &'static str {
        match self {
            TimingFigure::TickLateness => {
                "plant wake-up minus the tick's deadline, PlantTruth.wake_ns - deadline_ns \
                 (lateness_ns), ns: cyclictest's latency definition. An early wake-up counts \
                 as 0. Lockstep runs have no deadline: 0 by definition."
            }
            TimingFigure::PeriodJitter => {
                "|wake_k - wake_(k-1) - Ts| over consecutive ticks k-1, k that both reached the \
                 monitor (PlantTruth.wake_ns; Ts from the plant's samples), ns: LinuxCNC's \
                 jitter definition (latency-test). Meaningless in lockstep."
            }
            TimingFigure::RoundTrip => {
                "command k reached the plant minus sample k was published, \
                 PlantTruth.round_trip_ns, ns, over answered ticks only (a miss has no arrival)"
            }
            TimingFigure::ServoWakeup => {
                "the servo had sample k minus the plant published it, ServoTelemetry.received_ns \
                 - sample_published_ns, ns: the transport plus the servo's wake-up"
            }
            TimingFigure::ServoCompute => {
                "the controller's computation for sample k (seek handling and the law), \
                 ServoTelemetry.compute_ns, ns"
            }
        }
    }

    /// This figure's value in one plant truth, ns: the tick lateness (an early wake-up
    /// counts as 0), or on an answered tick the round trip; `None` for a missed tick's
    /// round trip, for the period jitter (it takes two consecutive truths) and for the
    /// servo's figures.
    #[inline]
    pub fn of_truth(self, t: &PlantTruth) -> Option<u64> {
        match self {
            TimingFigure::TickLateness => Some(t.lateness_ns.max(0) as u64),
            TimingFigure::RoundTrip => (t.miss == 0).then_some(t.round_trip_ns),
            _ => None,
        }
    }

    /// This figure's value in one servo telemetry, ns (`None` for the plant's figures).
    #[inline]
    pub fn of_telemetry(self, m: &ServoTelemetry) -> Option<u64> {
        match self {
            TimingFigure::ServoWakeup => Some(m.received_ns.saturating_sub(m.sample_published_ns)),
            TimingFigure::ServoCompute => Some(m.compute_ns),
            _ => None,
        }
    }

    /// The message the figure is taken from (`truth` or `telemetry`).
    pub fn source_topic(self) -> &'static str {
        match self {
            TimingFigure::TickLateness | TimingFigure::PeriodJitter | TimingFigure::RoundTrip => {
                "truth"
            }
            TimingFigure::ServoWakeup | TimingFigure::ServoCompute => "telemetry",
        }
    }
}
