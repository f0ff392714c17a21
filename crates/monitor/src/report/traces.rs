//! The analysis of a run from its complete traces, as the nodes write them (`truth.csv`,
//! `telemetry.csv`) or the in-process runner produces them: the traces joined into the
//! monitor's trace rows and analysed by [`analyze_tracking`](super::analyze_tracking)'s
//! code (the same seek finding, windows, settling and PES as a recording's), and the
//! loop's timing from every tick.

use node_runtime::stats::LatencyStats;
use serde::{Deserialize, Serialize};
use wire::{PlantTruth, SeekRequest, ServoTelemetry, CLOCK_REALTIME};

use super::outages::{explain_outages, HostRun, Outage};
use super::tracking::{analyze, Stretches};
use super::{ReportError, ReportOptions, SeqRange, Tracking, DEFAULT_TRACK_WINDOW_FRACTION};
use crate::position::PositionSource;
use crate::recorder::TimingFigure;
use crate::trace::{SeekRecord, TraceRow};
use node_runtime::host::sched::HostSample;

/// A run's complete traces and what they are analysed with.
#[derive(Debug, Clone, Copy)]
pub struct RunTraces<'a> {
    /// The plant's truth of every tick, in increasing seq.
    pub truth: &'a [PlantTruth],
    /// The servo's telemetry of every sample it answered, in increasing seq.
    pub telemetry: &'a [ServoTelemetry],
    /// The seek schedule as it was sent to the servo (a launcher numbers its requests
    /// 0, 1, …): each is matched to the change of the servo's reference it caused.
    pub seeks: &'a [SeekRequest],
    /// The track-following stretches, exactly these (none: no stretch); a stretch that
    /// runs past the end of the traces is cut there, one that starts past it is left out.
    pub track_following: &'a [SeqRange],
    /// The sample from which the drive's runout and noise act (`None` or 0: all along):
    /// the record of a seek that starts before it ends there.
    pub quiet_until_seq: Option<u64>,
    /// The sample period, ns.
    pub ts_ns: u64,
    /// Track pitch, nm, for the track-pitch settling window (±10 % of it).
    pub track_pitch_nm: f64,
    /// The launcher's host samples of a real-time run, in increasing time (empty: not
    /// sampled), for where each outage's time went ([`Outage::host`]).
    pub host: &'a [HostSample],
}

/// What a run's complete traces show.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceAnalysis {
    /// Every seek and track-following stretch, as a recording of the run reports them.
    pub tracking: Tracking,
    /// The loop's timing, from every tick.
    pub timing: LoopTiming,
}

/// Analyses a run's complete traces: [`Tracking`] as the monitor's own recording of the
/// run gives it, and the loop's timing ([`LoopTiming::of_traces`]). A truth trace without
/// physics (the bridge's link trace, for a board that writes no truth) is analysed from
/// the measured position ([`Tracking::position`], [`PositionSource`]).
///
/// # Errors
/// [`ReportError::Order`] when a trace is not in increasing seq, [`ReportError::Option`]
/// when the period or the track pitch is out of range.
pub fn analyze_traces(run: &RunTraces<'_>) -> Result<TraceAnalysis, ReportError> {
    let rows = join(run.truth, run.telemetry)?;
    let end_seq = rows.last().map_or(0, |r| r.seq + 1);
    let track_following = run
        .track_following
        .iter()
        .filter(|r| r.from_seq < end_seq)
        .map(|r| SeqRange {
            from_seq: r.from_seq,
            to_seq: r.to_seq.min(end_seq),
        })
        .collect();
    let opts = ReportOptions {
        ts_ns: run.ts_ns,
        track_pitch_nm: run.track_pitch_nm,
        track_window_fraction: DEFAULT_TRACK_WINDOW_FRACTION,
        track_following,
        samples_per_rev: None,
        quiet_until_seq: run.quiet_until_seq.filter(|&q| q > 0),
    };
    opts.validate()?;
    let seeks: Vec<SeekRecord> = run.seeks.iter().map(|r| SeekRecord::new(r, None)).collect();
    let tracking = analyze(&rows, &seeks, &opts, Stretches::Given).report;
    Ok(TraceAnalysis {
        tracking,
        timing: LoopTiming::of_traces(run.truth, run.telemetry, run.host),
    })
}

/// The trace rows of the two traces, joined by seq as the recorder joins the messages.
fn join(truth: &[PlantTruth], telemetry: &[ServoTelemetry]) -> Result<Vec<TraceRow>, ReportError> {
    fn ordered(trace: &'static str, seqs: impl Iterator<Item = u64>) -> Result<(), ReportError> {
        let mut prev: Option<u64> = None;
        for (index, seq) in seqs.enumerate() {
            if let Some(previous) = prev.filter(|&p| seq <= p) {
                return Err(ReportError::Order {
                    trace,
                    index,
                    seq,
                    previous,
                });
            }
            prev = Some(seq);
        }
        Ok(())
    }
    ordered("truth", truth.iter().map(|t| t.seq))?;
    ordered("telemetry", telemetry.iter().map(|m| m.seq))?;
    let mut rows = Vec::with_capacity(truth.len().max(telemetry.len()));
    let (mut t, mut m) = (truth.iter().peekable(), telemetry.iter().peekable());
    loop {
        let row = match (t.peek(), m.peek()) {
            (Some(a), Some(b)) if a.seq == b.seq => {
                let mut row = TraceRow::empty(a.seq);
                row.set_truth(t.next().expect("peeked"));
                row.set_telemetry(m.next().expect("peeked"));
                row
            }
            (Some(a), b) if b.is_none_or(|b| a.seq < b.seq) => {
                let mut row = TraceRow::empty(a.seq);
                row.set_truth(t.next().expect("peeked"));
                row
            }
            (_, Some(b)) => {
                let mut row = TraceRow::empty(b.seq);
                row.set_telemetry(m.next().expect("peeked"));
                row
            }
            (_, None) => break,
        };
        rows.push(row);
    }
    Ok(rows)
}

/// The loop's timing from a run's complete traces: every tick's truth, every answer's
/// telemetry (the figures of [`TimingFigure`], percentiles by the runtime's
/// [`LatencyStats`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopTiming {
    /// Ticks the plant made.
    pub ticks: u64,
    /// Ticks whose command came by t_k + Td.
    pub answered: u64,
    /// Ticks whose command did not (held), including refused commands.
    pub missed: u64,
    /// missed / ticks, %.
    pub miss_pct: f64,
    /// Samples the servo skipped (a newer one was waiting), its last telemetry's count.
    pub skipped: u64,
    /// The longest run of consecutive misses, ticks: an outage of the servo (or of the
    /// machine under it) during which the plant held one command.
    pub longest_miss_run: u64,
    /// Every run of at least [`OUTAGE_MIN_TICKS`](super::OUTAGE_MIN_TICKS) consecutive misses, in order: when,
    /// how long, the safe state the drive took, what it did to the head.
    pub outages: Vec<Outage>,
    /// [`TimingFigure::RoundTrip`]: sample published → command at the plant, answered
    /// ticks.
    pub round_trip: Option<LatencyStats>,
    /// [`TimingFigure::TickLateness`]: plant wake-up minus its deadline (cyclictest's
    /// latency); a real-time run with the plant's truth only (absent in lockstep, which
    /// has no deadline, and for a board without truth, whose wake-ups only it knows).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lateness: Option<LatencyStats>,
    /// [`TimingFigure::ServoWakeup`]: sample published → servo has it.
    pub servo_wake: Option<LatencyStats>,
    /// [`TimingFigure::ServoCompute`]: the servo's computation per sample.
    pub servo_compute: Option<LatencyStats>,
    /// The round trip's last leg: the servo's stamp before it sends the command → the
    /// command seen by the plant (the command's loan and send, the crossing, the plant's
    /// poll), answered ticks. With [`Self::servo_wake`] and [`Self::servo_compute`] it
    /// splits the round trip into its three legs.
    #[serde(default)]
    pub command_return: Option<LatencyStats>,
    /// Where each node's time went over the run, from the launcher's host samples
    /// (`None`: not sampled).
    #[serde(default)]
    pub host: Option<HostRun>,
}

impl LoopTiming {
    /// The timing of the complete traces `truth` (every tick) and `telemetry` (every
    /// answer). The lateness is given when the plant ran on the wall clock
    /// ([`CLOCK_REALTIME`] in its truth) and the truth is the plant's
    /// ([`PositionSource::Truth`]: a bridge's link trace has no wake-ups of the board).
    /// `host`: the host samples of the run, for [`Outage::host`] (empty: not sampled).
    pub fn of_traces(
        truth: &[PlantTruth],
        telemetry: &[ServoTelemetry],
        host: &[HostSample],
    ) -> Self {
        let ticks = truth.len() as u64;
        let missed = truth.iter().filter(|t| t.miss != 0).count() as u64;
        let realtime = truth.first().is_some_and(|t| t.clock == CLOCK_REALTIME)
            && !PositionSource::of_truth(truth).is_measured();
        let of_truth =
            |f: TimingFigure| LatencyStats::of_values(truth.iter().filter_map(|t| f.of_truth(t)));
        let of_telemetry = |f: TimingFigure| {
            LatencyStats::of_values(telemetry.iter().filter_map(|m| f.of_telemetry(m)))
        };
        Self {
            ticks,
            answered: ticks - missed,
            missed,
            miss_pct: if ticks > 0 {
                100.0 * missed as f64 / ticks as f64
            } else {
                0.0
            },
            skipped: telemetry.last().map_or(0, |t| t.skipped_total),
            longest_miss_run: truth
                .iter()
                .scan(0u64, |run, t| {
                    *run = if t.miss != 0 { *run + 1 } else { 0 };
                    Some(*run)
                })
                .max()
                .unwrap_or(0),
            outages: explain_outages(truth, telemetry, host),
            round_trip: of_truth(TimingFigure::RoundTrip),
            lateness: realtime
                .then(|| of_truth(TimingFigure::TickLateness))
                .flatten(),
            servo_wake: of_telemetry(TimingFigure::ServoWakeup),
            servo_compute: of_telemetry(TimingFigure::ServoCompute),
            command_return: LatencyStats::of_values(command_return_ns(truth, telemetry)),
            host: HostRun::of(host),
        }
    }
}

/// Per answered tick: the plant saw the command this long after the servo's stamp before
/// sending it, ns (both traces in increasing seq).
fn command_return_ns<'a>(
    truth: &'a [PlantTruth],
    telemetry: &'a [ServoTelemetry],
) -> impl Iterator<Item = u64> + 'a {
    let mut tel = telemetry.iter().peekable();
    truth.iter().filter_map(move |t| {
        while tel.next_if(|m| m.seq < t.seq).is_some() {}
        let m = tel.peek().filter(|m| m.seq == t.seq)?;
        (t.miss == 0 && t.command_arrival_ns >= m.sent_ns && m.sent_ns > 0)
            .then(|| t.command_arrival_ns - m.sent_ns)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::outages::tests::trace;

    #[test]
    fn the_pes_untouched_by_outages_leaves_out_each_and_the_millisecond_after_it() {
        let (truth, tele) = trace(&[(10, 3), (50, 4), (120, 20)]);
        let a = analyze_traces(&RunTraces {
            truth: &truth,
            telemetry: &tele,
            seeks: &[],
            track_following: &[crate::report::SeqRange {
                from_seq: 0,
                to_seq: 200,
            }],
            quiet_until_seq: None,
            ts_ns: 25_000,
            track_pitch_nm: 250.0,
            host: &[],
        })
        .unwrap();
        let st = &a.tracking.track_following[0];
        let u = st.untouched.expect("an untouched PES");
        // 50..94 and 120..180 are touched; the 3-miss gap is no outage.
        assert_eq!((u.outages, u.excluded_samples), (2, 44 + 60));
        assert_eq!(u.pes.count, 200 - 104);
        // Untouched, the head sits 0.1 µm off the track; the drift is in the outages.
        assert!(
            (u.pes.mean_nm - 100.0).abs() < 1e-6 && u.pes.sigma_nm < 1e-6,
            "{u:?}"
        );
        assert!(st.pes.unwrap().sigma_nm > 10.0);
    }
}
