//! The timing figures the monitor records, and the histogram each is recorded into.

use hdrhistogram::Histogram;
use serde::Serialize;

/// Lowest value of the timing histograms, ns.
pub const TIMING_LOW_NS: u64 = 1;
/// Highest value of the timing histograms, ns (60 s; larger values saturate there).
pub const TIMING_HIGH_NS: u64 = 60_000_000_000;
/// Significant digits of the timing histograms.
pub const TIMING_SIGFIG: u8 = 3;

/// A histogram of the monitor's timing figures: 1 ns … 60 s, 3 significant digits.
pub fn new_timing_histogram() -> Histogram<u64> {
    Histogram::<u64>::new_with_bounds(TIMING_LOW_NS, TIMING_HIGH_NS, TIMING_SIGFIG)
        .expect("constant bounds are valid")
}

/// The timing figures the monitor records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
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

impl Timing {
    /// Every figure, in the order of the summary.
    pub const ALL: [Timing; 5] = [
        Timing::TickLateness,
        Timing::PeriodJitter,
        Timing::RoundTrip,
        Timing::ServoWakeup,
        Timing::ServoCompute,
    ];

    /// Position in [`Timing::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The name used in file names, tags and JSON keys: `tick_lateness`, ….
    pub fn name(self) -> &'static str {
        match self {
            Timing::TickLateness => "tick_lateness",
            Timing::PeriodJitter => "period_jitter",
            Timing::RoundTrip => "round_trip",
            Timing::ServoWakeup => "servo_wakeup",
            Timing::ServoCompute => "servo_compute",
        }
    }

    /// The figure named `name` ([`Timing::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// What the figure measures, in words, with its source fields.
    pub fn definition(self) -> &'static str {
        match self {
            Timing::TickLateness => {
                "plant wake-up minus the tick's deadline, PlantTruth.wake_ns - deadline_ns \
                 (lateness_ns), ns: cyclictest's latency definition. An early wake-up counts \
                 as 0. Lockstep runs have no deadline: 0 by definition."
            }
            Timing::PeriodJitter => {
                "|wake_k - wake_(k-1) - Ts| over consecutive ticks k-1, k that both reached the \
                 monitor (PlantTruth.wake_ns; Ts from the plant's samples), ns: LinuxCNC's \
                 jitter definition (latency-test). Meaningless in lockstep."
            }
            Timing::RoundTrip => {
                "command k reached the plant minus sample k was published, \
                 PlantTruth.round_trip_ns, ns, over answered ticks only (a miss has no arrival)"
            }
            Timing::ServoWakeup => {
                "the servo had sample k minus the plant published it, ServoTelemetry.received_ns \
                 - sample_published_ns, ns: the transport plus the servo's wake-up"
            }
            Timing::ServoCompute => {
                "the controller's computation for sample k (seek handling and the law), \
                 ServoTelemetry.compute_ns, ns"
            }
        }
    }

    /// The message the figure is taken from (`truth` or `telemetry`).
    pub fn source_topic(self) -> &'static str {
        match self {
            Timing::TickLateness | Timing::PeriodJitter | Timing::RoundTrip => "truth",
            Timing::ServoWakeup | Timing::ServoCompute => "telemetry",
        }
    }
}

/// A timing histogram with its counts array written once, so that its pages are
/// resident before the first record.
pub(super) fn touched_histogram() -> Histogram<u64> {
    let mut h = new_timing_histogram();
    h.record(TIMING_HIGH_NS)
        .expect("the highest value is in range");
    h.reset();
    h
}
