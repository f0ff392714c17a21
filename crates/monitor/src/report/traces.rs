//! The analysis of a run from its complete traces, as the nodes write them (`truth.csv`,
//! `telemetry.csv`) or the in-process runner produces them: the traces joined into the
//! monitor's trace rows and analysed by [`analyze_tracking`](super::analyze_tracking)'s
//! code (the same seek finding, windows, settling and PES as a recording's), and the
//! loop's timing from every tick.

use node_runtime::stats::LatencyStats;
use serde::{Deserialize, Serialize};
use wire::{PlantTruth, SafeStateCode, SeekRequest, ServoTelemetry, CLOCK_REALTIME, SAFE_NONE};

use super::tracking::{analyze, Stretches};
use super::{ReportError, ReportOptions, SeqRange, Tracking, DEFAULT_TRACK_WINDOW_FRACTION};
use crate::recorder::TimingFigure;
use crate::trace::{SeekRecord, TraceRow};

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
/// run gives it, and the loop's timing ([`LoopTiming::of_traces`]).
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
        timing: LoopTiming::of_traces(run.truth, run.telemetry),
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
            (Some(a), b) if b.map_or(true, |b| a.seq < b.seq) => {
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

/// The shortest run of consecutive misses reported as an outage, ticks: the default trip
/// count of the drive's amplifier watchdog (100 µs at 40 kHz), so that every outage that
/// could have made the drive take its safe state is listed.
pub const OUTAGE_MIN_TICKS: u64 = node_runtime::safety::DEFAULT_TRIP_AFTER_MISSES as u64;
/// How long after an outage its effect on the head is still counted, ticks (1 ms at
/// 40 kHz: the servo's recovery from the drift).
pub const OUTAGE_RECOVERY_TICKS: u64 = 40;

/// One outage: consecutive ticks whose command did not come in time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Outage {
    /// The first missed tick.
    pub from_seq: u64,
    /// Its time t_k, s.
    pub at_s: f64,
    /// Consecutive missed ticks.
    pub ticks: u64,
    /// Their duration, ms (ticks · Ts).
    pub duration_ms: f64,
    /// The safe state the drive took during it (`none`: it held the last command for the
    /// whole outage: shorter than its watchdog's trip count, or `hold` configured).
    pub safe_state: SafeStateCode,
    /// The tick at which the drive took it, if it did.
    pub safe_from_seq: Option<u64>,
    /// The largest |PES| = |y − d − yr| of the true head, µm, over the outage and the
    /// [`OUTAGE_RECOVERY_TICKS`] after it (yr: the servo's last reference before it).
    pub peak_abs_pes_um: f64,
}

/// The outages among `ticks` ((seq, missed), in order): every run of at least
/// [`OUTAGE_MIN_TICKS`] consecutive misses, as (index of its first tick, its length). The
/// one definition of an outage: the report's list and the PES "untouched by an outage"
/// both use it.
pub fn outage_spans(ticks: impl IntoIterator<Item = bool>) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut run_from = None;
    let mut n = 0;
    for (i, missed) in ticks.into_iter().enumerate() {
        n = i + 1;
        match (missed, run_from) {
            (true, None) => run_from = Some(i),
            (false, Some(from)) => {
                if (i - from) as u64 >= OUTAGE_MIN_TICKS {
                    out.push((from, i - from));
                }
                run_from = None;
            }
            _ => {}
        }
    }
    if let Some(from) = run_from {
        if (n - from) as u64 >= OUTAGE_MIN_TICKS {
            out.push((from, n - from));
        }
    }
    out
}

/// The outages of `truth` (every tick, in order), with the references of `telemetry`.
pub fn outages(truth: &[PlantTruth], telemetry: &[ServoTelemetry]) -> Vec<Outage> {
    let ts_s = match truth {
        [a, b, ..] => b.t_s - a.t_s,
        _ => 0.0,
    };
    let mut out = Vec::new();
    let mut tel = telemetry.iter().peekable();
    let mut yr_um = 0.0;
    for (start, ticks) in outage_spans(truth.iter().map(|t| t.miss != 0)) {
        // The servo's last reference before the outage.
        while let Some(m) = tel.peek() {
            if m.seq >= truth[start].seq {
                break;
            }
            yr_um = m.yr_um;
            tel.next();
        }
        let k = start + ticks;
        let run = &truth[start..k];
        let safe = run.iter().find(|t| t.safe_state != SAFE_NONE);
        let until = (k + OUTAGE_RECOVERY_TICKS as usize).min(truth.len());
        let peak_abs_pes_um = truth[start..until]
            .iter()
            .map(|t| (t.y_um - t.d_um - yr_um).abs())
            .fold(0.0, f64::max);
        out.push(Outage {
            from_seq: truth[start].seq,
            at_s: truth[start].t_s,
            ticks: ticks as u64,
            duration_ms: ticks as f64 * ts_s * 1e3,
            safe_state: SafeStateCode(safe.map_or(SAFE_NONE, |t| t.safe_state)),
            safe_from_seq: safe.map(|t| t.seq),
            peak_abs_pes_um,
        });
    }
    out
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
    /// Every run of at least [`OUTAGE_MIN_TICKS`] consecutive misses, in order: when,
    /// how long, the safe state the drive took, what it did to the head.
    pub outages: Vec<Outage>,
    /// [`TimingFigure::RoundTrip`]: sample published → command at the plant, answered
    /// ticks.
    pub round_trip: Option<LatencyStats>,
    /// [`TimingFigure::TickLateness`]: plant wake-up minus its deadline (cyclictest's
    /// latency); a real-time run only (`None` in lockstep, which has no deadline).
    pub lateness: Option<LatencyStats>,
    /// [`TimingFigure::ServoWakeup`]: sample published → servo has it.
    pub servo_wake: Option<LatencyStats>,
    /// [`TimingFigure::ServoCompute`]: the servo's computation per sample.
    pub servo_compute: Option<LatencyStats>,
}

impl LoopTiming {
    /// The timing of the complete traces `truth` (every tick) and `telemetry` (every
    /// answer). The lateness is given when the plant ran on the wall clock
    /// ([`CLOCK_REALTIME`] in its truth).
    pub fn of_traces(truth: &[PlantTruth], telemetry: &[ServoTelemetry]) -> Self {
        let ticks = truth.len() as u64;
        let missed = truth.iter().filter(|t| t.miss != 0).count() as u64;
        let realtime = truth.first().is_some_and(|t| t.clock == CLOCK_REALTIME);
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
            outages: outages(truth, telemetry),
            round_trip: of_truth(TimingFigure::RoundTrip),
            lateness: realtime
                .then(|| of_truth(TimingFigure::TickLateness))
                .flatten(),
            servo_wake: of_telemetry(TimingFigure::ServoWakeup),
            servo_compute: of_telemetry(TimingFigure::ServoCompute),
        }
    }
}

#[cfg(test)]
mod outage_tests {
    use super::*;
    use wire::{SAFE_COAST, SAFE_NONE};

    /// 200 ticks at 25 µs, the head 0.1 µm off a track at yr = 2 µm, with misses over
    /// `gaps` (from, len); the watchdog coasting from the 4th miss, and the head drifting
    /// 0.01 µm per coasting tick.
    fn trace(gaps: &[(usize, usize)]) -> (Vec<PlantTruth>, Vec<ServoTelemetry>) {
        let mut truth = Vec::new();
        let mut tele = Vec::new();
        let mut drift = 0.0;
        for k in 0..200usize {
            let gap = gaps.iter().find(|(f, n)| (*f..f + n).contains(&k));
            let miss = gap.is_some();
            let safe = gap.is_some_and(|(f, _)| k >= f + 3);
            if safe {
                drift += 0.01;
            } else if !miss {
                drift = 0.0;
            }
            truth.push(PlantTruth {
                seq: k as u64,
                t_s: k as f64 * 25e-6,
                y_um: 2.1 + drift,
                miss: u32::from(miss),
                safe_state: if safe { SAFE_COAST } else { SAFE_NONE },
                ..Default::default()
            });
            if !miss {
                tele.push(ServoTelemetry {
                    seq: k as u64,
                    yr_um: 2.0,
                    ..Default::default()
                });
            }
        }
        (truth, tele)
    }

    #[test]
    fn every_run_of_four_or_more_misses_is_an_outage_with_its_safe_state() {
        let (truth, tele) = trace(&[(10, 3), (50, 4), (120, 20)]);
        let o = outages(&truth, &tele);
        assert_eq!(o.len(), 2, "3 misses are not an outage: {o:?}");
        assert_eq!((o[0].from_seq, o[0].ticks), (50, 4));
        assert_eq!((o[1].from_seq, o[1].ticks), (120, 20));
        assert!((o[1].duration_ms - 0.5).abs() < 1e-12);
        assert!((o[1].at_s - 120.0 * 25e-6).abs() < 1e-15);
        assert_eq!(o[0].safe_state, SafeStateCode(SAFE_COAST));
        assert_eq!(
            (o[0].safe_from_seq, o[1].safe_from_seq),
            (Some(53), Some(123))
        );
        // 17 (and 1) coasting ticks of 0.01 µm on top of the 0.1 µm offset.
        assert!(
            (o[1].peak_abs_pes_um - 0.27).abs() < 1e-9,
            "{}",
            o[1].peak_abs_pes_um
        );
        assert!(
            (o[0].peak_abs_pes_um - 0.11).abs() < 1e-9,
            "{}",
            o[0].peak_abs_pes_um
        );
        let t = LoopTiming::of_traces(&truth, &tele);
        assert_eq!((t.outages.len(), t.longest_miss_run), (2, 20));
        assert!(outages(&trace(&[]).0, &trace(&[]).1).is_empty());
        // A run at the very end counts too.
        let m = |v: &[u8]| outage_spans(v.iter().map(|&b| b == 1));
        assert_eq!(m(&[0, 1, 1, 1, 1]), [(1, 4)]);
        assert_eq!(m(&[1, 1, 1, 0, 1, 1, 1, 1, 0]), [(4, 4)]);
    }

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
