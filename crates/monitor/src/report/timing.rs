//! The timing figures of a recording as the summary gives them, and LinuxCNC's bar.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

use super::LINUXCNC_VERY_NICE_MAX_JITTER_US;
use crate::recorder::TimingFigure;

/// Statistics of one timing figure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingStats {
    /// What it measures ([`TimingFigure::definition`]).
    pub definition: String,
    /// The message it is taken from (`truth` or `telemetry`).
    pub source_topic: String,
    /// Values recorded.
    pub count: u64,
    /// Smallest, ns.
    pub min_ns: Option<u64>,
    /// Mean, ns.
    pub mean_ns: Option<f64>,
    /// Standard deviation, ns.
    pub stddev_ns: Option<f64>,
    /// Median, ns.
    pub p50_ns: Option<u64>,
    /// 90th percentile, ns.
    pub p90_ns: Option<u64>,
    /// 99th percentile, ns.
    pub p99_ns: Option<u64>,
    /// 99.9th percentile, ns.
    pub p99_9_ns: Option<u64>,
    /// 99.99th percentile, ns.
    pub p99_99_ns: Option<u64>,
    /// Largest (top of its bucket), ns.
    pub max_ns: Option<u64>,
    /// The `.hgrm` file of the figure (its values in µs: ns divided by 1000).
    pub hgrm_file: String,
}

impl TimingStats {
    /// The statistics of `h`, a histogram of figure `t`.
    pub fn of(t: TimingFigure, h: &Histogram<u64>) -> Self {
        let some = !h.is_empty();
        let q = |p: f64| some.then(|| h.value_at_quantile(p));
        Self {
            definition: t.definition().to_string(),
            source_topic: t.source_topic().to_string(),
            count: h.len(),
            min_ns: some.then(|| h.min()),
            mean_ns: some.then(|| h.mean()),
            stddev_ns: some.then(|| h.stdev()),
            p50_ns: q(0.5),
            p90_ns: q(0.9),
            p99_ns: q(0.99),
            p99_9_ns: q(0.999),
            p99_99_ns: q(0.9999),
            max_ns: some.then(|| h.max()),
            hgrm_file: hgrm_file_name(t),
        }
    }
}

/// `tick_lateness.hgrm`, ….
pub fn hgrm_file_name(t: TimingFigure) -> String {
    format!("{}.hgrm", t.name())
}

/// Our figures beside LinuxCNC's bar.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinuxCncBar {
    /// What the bar is.
    pub definition: String,
    /// The bar, µs.
    pub very_nice_max_jitter_us: f64,
    /// Our max period jitter (LinuxCNC's own definition), µs.
    pub period_jitter_max_us: Option<f64>,
    /// Our max tick lateness (cyclictest's definition), µs.
    pub tick_lateness_max_us: Option<f64>,
    /// Whether our max period jitter is under the bar; None in lockstep or without data.
    pub period_jitter_under_bar: Option<bool>,
}

pub(super) fn linuxcnc_bar(totals: &[Histogram<u64>], lockstep: Option<bool>) -> LinuxCncBar {
    let max_us = |t: TimingFigure| {
        let h = &totals[t.index()];
        (!h.is_empty()).then(|| h.max() as f64 / 1e3)
    };
    let jitter = max_us(TimingFigure::PeriodJitter);
    LinuxCncBar {
        definition:
            "LinuxCNC's latency-test judges a 40 kHz (25 us) base thread 'very nice' when its \
                     max jitter (|interval - period|) stays under 20 us; period_jitter is that \
                     definition. Not applicable in lockstep."
                .to_string(),
        very_nice_max_jitter_us: LINUXCNC_VERY_NICE_MAX_JITTER_US,
        period_jitter_max_us: jitter,
        tick_lateness_max_us: max_us(TimingFigure::TickLateness),
        period_jitter_under_bar: match lockstep {
            Some(true) => None,
            _ => jitter.map(|j| j < LINUXCNC_VERY_NICE_MAX_JITTER_US),
        },
    }
}
