//! The recorder: percentiles of a known distribution, the monitor's own loss kept apart
//! from the loop's misses, the join of truth and telemetry, the interval histograms, and
//! the tracking figures against the metrics they come from.

use monitor::hlog::read_log;
use monitor::recorder::{Recorder, RecorderConfig, TimingFigure};
use monitor::report::{analyze_tracking, ReportOptions, SeekSource, SeqRange};
use monitor::trace::SeekRecord;
use monitor::{seek_metrics, settling_time_abs_s};
use wire::{Command, PositionSample, SeekRequest, FLAG_LAST, MODE_PROPOSED, MODE_VCM_ONLY};

use super::common::{telemetry, truth};

fn recorder(ts_s: f64) -> Recorder {
    Recorder::new(&RecorderConfig {
        ts_s,
        expected_samples: None,
        quiet_until_seq: None,
    })
    .unwrap()
}

#[test]
fn a_uniform_latency_distribution_comes_out_with_its_percentiles() {
    // Round trips of 1..=10000 ns, one per answered tick, and the same as compute times.
    let mut rec = recorder(25e-6);
    for seq in 0..10_000_u64 {
        let mut t = truth(seq, 25e-6, 0.0, false, 0);
        t.round_trip_ns = seq + 1;
        rec.on_truth(&t);
        let mut m = telemetry(seq, 0.0, MODE_PROPOSED);
        m.compute_ns = 10_000 - seq;
        rec.on_telemetry(&m);
    }
    rec.end_batch();
    for figure in [TimingFigure::RoundTrip, TimingFigure::ServoCompute] {
        let h = rec.total(figure);
        assert_eq!(h.len(), 10_000, "{figure:?}");
        // 3 significant digits: every value within 0.1 % (5000 lies in a bucket 4 wide).
        for (q, want) in [
            (0.5, 5000.0),
            (0.9, 9000.0),
            (0.99, 9900.0),
            (0.999, 9990.0),
        ] {
            let got = h.value_at_quantile(q) as f64;
            assert!(
                (got - want).abs() <= want * 1e-3,
                "{figure:?} q{q}: {got} vs {want}"
            );
        }
        assert_eq!(h.min(), 1);
        assert_eq!(h.max(), 10_007, "the top of 10000's bucket");
        assert!((h.mean() - 5000.5).abs() < 5.0);
    }
    // Every truth answered: no miss recorded, lateness and wake-up latency as sent.
    assert_eq!(
        rec.total(TimingFigure::TickLateness).value_at_quantile(0.5),
        700
    );
    assert_eq!(
        rec.total(TimingFigure::ServoWakeup).value_at_quantile(0.5),
        1200
    );
    // Wake-ups 25 µs apart exactly: zero period jitter, one per consecutive pair.
    let jitter = rec.total(TimingFigure::PeriodJitter);
    assert_eq!(jitter.len(), 9_999);
    assert_eq!(jitter.max(), 0);
}

#[test]
fn sequence_gaps_count_as_the_monitors_loss_not_as_loop_misses() {
    let mut rec = recorder(25e-6);
    // The loop ran 100 ticks; the servo skipped samples 20, 40, 60 (no command, no
    // telemetry: the plant missed those ticks). The monitor lost samples 10..=14, truths
    // 50 and 51, telemetry 70, and saw no command after 89.
    let (mut misses, mut skipped) = (0, 0);
    for seq in 0..100_u64 {
        let miss = matches!(seq, 20 | 40 | 60);
        misses += u64::from(miss);
        skipped += u64::from(miss);
        if !(10..15).contains(&seq) {
            rec.on_sample(&PositionSample {
                seq,
                ts_ns: 25_000,
                td_ns: 10_000,
                flags: if seq == 99 { FLAG_LAST } else { 0 },
                ..Default::default()
            });
        }
        if seq != 50 && seq != 51 {
            rec.on_truth(&truth(seq, 25e-6, 0.0, miss, misses));
        }
        if seq != 70 && !miss {
            let mut m = telemetry(seq, 0.0, MODE_PROPOSED);
            m.skipped_total = skipped;
            rec.on_telemetry(&m);
        }
        if seq < 90 && !miss {
            rec.on_command(&Command {
                seq,
                skipped_total: skipped,
                ..Default::default()
            });
        }
    }
    // A duplicate and a stale truth: out of order, not recorded twice.
    rec.on_truth(&truth(99, 25e-6, 0.0, false, misses));
    rec.on_truth(&truth(5, 25e-6, 0.0, false, misses));
    rec.end_batch();
    let c = *rec.counts();
    assert_eq!(c.sample.lost, 5);
    assert_eq!(c.truth.lost, 2);
    // The telemetry gaps at 20, 40, 60 are the servo's skips, the one at 70 the monitor's.
    assert_eq!((c.telemetry.lost, c.telemetry.not_sent), (1, 3));
    assert_eq!((c.command.lost, c.command.not_sent), (0, 3));
    assert_eq!(c.truth.out_of_order, 2);
    assert_eq!(c.monitor_lost_total(), 5 + 2 + 1);
    // The loop's own figures are untouched by the monitor's loss.
    assert_eq!(c.ticks, 100);
    assert_eq!(c.deadline_misses, 3);
    assert_eq!(c.servo_skipped_samples, 3);
    assert_eq!(c.missed_seen, 3);
    assert_eq!(c.answered_seen + c.missed_seen, c.truth.received);
    assert_eq!(c.truth.received, 98);
    assert!(rec.saw_last_sample());
    // Round trips only of the answered ticks the monitor saw.
    assert_eq!(rec.total(TimingFigure::RoundTrip).len(), c.answered_seen);
}

#[test]
fn ticks_before_the_first_received_are_lost_only_if_the_monitor_listened_from_the_start() {
    for listened in [false, true] {
        let mut rec = recorder(25e-6);
        rec.set_listened_from_start(listened);
        for seq in 10..20_u64 {
            rec.on_truth(&truth(seq, 25e-6, 0.0, false, 0));
            let mut m = telemetry(seq, 0.0, MODE_PROPOSED);
            m.skipped_total = 2; // two of the first ten samples were skipped by the servo
            rec.on_telemetry(&m);
        }
        let c = rec.finish().counts;
        assert_eq!(c.truth.first_seq, Some(10));
        if listened {
            assert_eq!(c.truth.lost, 10);
            assert_eq!((c.telemetry.lost, c.telemetry.not_sent), (8, 2));
        } else {
            assert_eq!(c.truth.lost, 0);
            assert_eq!(c.telemetry.lost, 0);
        }
    }
}

#[test]
fn truth_and_telemetry_join_by_seq_and_a_missing_side_is_nan() {
    let mut rec = recorder(25e-6);
    // Tick 3: telemetry lost; tick 5: truth lost; tick 7: neither.
    for seq in 0..10_u64 {
        if seq != 3 && seq != 7 {
            rec.on_telemetry(&telemetry(seq, 1.5, MODE_VCM_ONLY));
        }
        if seq != 5 && seq != 7 {
            rec.on_truth(&truth(
                seq,
                25e-6,
                0.25 * seq as f64,
                seq == 3,
                u64::from(seq >= 3),
            ));
        }
        // Joined a few at a time, as drains do.
        if seq % 4 == 0 {
            rec.end_batch();
        }
    }
    let rec = rec.finish();
    let seqs: Vec<u64> = rec.rows.iter().map(|r| r.seq).collect();
    assert_eq!(seqs, [0, 1, 2, 3, 4, 5, 6, 8, 9]);
    let both = rec.rows[2];
    assert_eq!((both.has_truth, both.has_telemetry), (1, 1));
    assert_eq!(both.y_um, 0.5);
    assert_eq!(both.yr_um, 1.5);
    assert_eq!(both.mode, i64::from(MODE_VCM_ONLY));
    assert_eq!(both.u_vcm_v, 0.125);
    assert_eq!(both.u_vcm_applied_v, 0.25);
    assert_eq!(both.t_s, 2.0 * 25e-6);
    let truth_only = rec.rows[3];
    assert_eq!((truth_only.has_truth, truth_only.has_telemetry), (1, 0));
    assert_eq!(truth_only.miss, 1);
    assert!(truth_only.yr_um.is_nan() && truth_only.gamma.is_nan() && truth_only.u_pzt_v.is_nan());
    assert_eq!(truth_only.mode, -1);
    let telemetry_only = rec.rows[5];
    assert_eq!(
        (telemetry_only.has_truth, telemetry_only.has_telemetry),
        (0, 1)
    );
    assert!(
        telemetry_only.y_um.is_nan() && telemetry_only.t_s.is_nan() && telemetry_only.d_um.is_nan()
    );
    assert_eq!(
        telemetry_only.y_meas_um, 0.5,
        "the servo's copy of the measurement"
    );
    assert_eq!(telemetry_only.miss, 0);
}

#[test]
fn a_side_that_arrives_after_its_row_was_written_is_merged_into_it() {
    let mut rec = recorder(25e-6);
    // 10 000 truths and no telemetry: the join stops waiting after 8192 and writes
    // truth-only rows; then the telemetry of tick 5 comes (a stalled servo publisher).
    for seq in 0..10_000_u64 {
        rec.on_truth(&truth(seq, 25e-6, 0.0, false, 0));
    }
    rec.end_batch();
    assert!(rec.rows().len() >= 10_000 - 8192, "{}", rec.rows().len());
    rec.on_telemetry(&telemetry(5, 3.0, MODE_PROPOSED));
    let rec = rec.finish();
    assert_eq!(rec.rows.len(), 10_000);
    assert_eq!(rec.rows[5].has_telemetry, 1);
    assert_eq!(rec.rows[5].yr_um, 3.0);
    assert_eq!(rec.counts.late_joins, 1);
    assert!(rec.rows.windows(2).all(|w| w[0].seq < w[1].seq));
}

#[test]
fn interval_histograms_cover_one_second_of_ticks_each() {
    // 1 kHz: 1000 ticks a second; 2.5 s of truths.
    let mut rec = recorder(1e-3);
    for seq in 0..2500_u64 {
        let mut t = truth(seq, 1e-3, 0.0, false, 0);
        t.round_trip_ns = 1000 + seq;
        t.wake_ns = t.deadline_ns + 700;
        rec.on_truth(&t);
        if seq % 300 == 0 {
            rec.end_batch();
        }
    }
    let rec = rec.finish();
    let log = read_log(&rec.hlog_body).unwrap();
    let rt: Vec<_> = log
        .intervals
        .iter()
        .filter(|i| i.tag.as_deref() == Some("round_trip"))
        .collect();
    assert_eq!(rt.len(), 3);
    let counts: Vec<u64> = rt.iter().map(|i| i.histogram.len()).collect();
    assert_eq!(counts, [1000, 1000, 500]);
    let starts: Vec<f64> = rt.iter().map(|i| i.start_s).collect();
    assert_eq!(starts, [0.0, 1.0, 2.0]);
    let lengths: Vec<f64> = rt.iter().map(|i| i.length_s).collect();
    assert_eq!(lengths, [1.0, 1.0, 0.5]);
    assert_eq!(rt[1].histogram.min(), 2000);
    // The intervals add up to the whole run.
    let totals = log.totals_by_tag().unwrap();
    for t in [
        TimingFigure::RoundTrip,
        TimingFigure::TickLateness,
        TimingFigure::PeriodJitter,
    ] {
        assert_eq!(totals[t.name()], rec.totals[t.index()], "{t:?}");
    }
}

/// A run of `n` ticks: rest at 0 until `seek_at`, then a first-order approach to 2 µm
/// with an overshoot, PZT share decaying; the reference from the servo's telemetry.
fn step_run(n: u64, seek_at: u64, with_request: bool) -> monitor::recorder::Recording {
    let ts = 25e-6;
    let mut rec = recorder(ts);
    if with_request {
        rec.on_seek(&SeekRequest {
            request_id: 7,
            yr_um: 2.0,
            at_seq: seek_at,
        });
    }
    for seq in 0..n {
        let y = if seq < seek_at {
            1e-4 * (seq % 3) as f64
        } else {
            let k = (seq - seek_at) as f64;
            2.0 * (1.0 - (-k / 5.0).exp() * (k / 3.0).cos())
        };
        let mut t = truth(seq, ts, y, false, 0);
        t.yp_um = if seq < seek_at {
            0.0
        } else {
            0.3 * (-((seq - seek_at) as f64) / 8.0).exp()
        };
        t.yv_um = y - t.yp_um;
        rec.on_truth(&t);
        rec.on_telemetry(&telemetry(
            seq,
            if seq < seek_at { 0.0 } else { 2.0 },
            MODE_PROPOSED,
        ));
    }
    rec.finish()
}

#[test]
fn the_settling_time_of_a_seek_is_seek_metrics_on_the_same_samples() {
    let rec = step_run(300, 40, true);
    let opts = ReportOptions::default();
    let a = analyze_tracking(&rec.rows, &rec.seeks, &opts);
    let seeks = &a.report.seeks;
    assert_eq!(seeks.len(), 1);
    let s = &seeks[0];
    assert_eq!(
        (s.source, s.request_id, s.effective_seq),
        (SeekSource::Request, Some(7), 40)
    );
    // The in-process runner's call, on the true position from sample 40 to the end,
    // y_start the true position at sample 39.
    let y: Vec<f64> = rec.rows[40..].iter().map(|r| r.y_um).collect();
    let yp: Vec<f64> = rec.rows[40..].iter().map(|r| r.yp_um).collect();
    let want = seek_metrics(&y, Some(&yp), 25e-6, rec.rows[39].y_um, 2.0, 0.05).unwrap();
    assert_eq!(s.paper_band, Some(want));
    assert!(want.settling_time_s.is_some() && want.overshoot_um > 0.0);
    assert_eq!(
        s.settling_time_track_window_s,
        settling_time_abs_s(&y, 25e-6, 2.0, 0.025),
        "±10 % of the default 250 nm pitch"
    );
    assert!(
        s.settling_time_track_window_s > want.settling_time_s,
        "the tighter window settles later"
    );
    assert_eq!(s.samples, 260);
    assert_eq!(s.missing_samples, 0);
    assert_eq!(s.mode, "proposed");
}

#[test]
fn a_reference_change_without_a_request_is_a_seek_too() {
    // The monitor joined after the request was sent: the trace's reference change is
    // the seek, with the same metrics.
    let with = analyze_tracking(
        &step_run(300, 40, true).rows,
        &step_run(300, 40, true).seeks,
        &ReportOptions::default(),
    );
    let rec = step_run(300, 40, false);
    let without = analyze_tracking(&rec.rows, &rec.seeks, &ReportOptions::default());
    assert_eq!(without.report.seeks.len(), 1);
    assert_eq!(without.report.seeks[0].source, SeekSource::Trace);
    assert_eq!(
        without.report.seeks[0].paper_band,
        with.report.seeks[0].paper_band
    );
}

#[test]
fn a_reference_other_than_zero_in_sample_0_is_a_seek_at_0() {
    // The servo starts at yr = 0; a schedule that seeks at sample 0 shows as yr = 2 in
    // the first telemetry. Without a request seen, that is still a seek (from y_0).
    let rec = step_run(300, 0, false);
    let a = analyze_tracking(&rec.rows, &rec.seeks, &ReportOptions::default());
    assert_eq!(a.report.seeks.len(), 1);
    let s = &a.report.seeks[0];
    assert_eq!((s.source, s.effective_seq), (SeekSource::Trace, 0));
    let y: Vec<f64> = rec.rows.iter().map(|r| r.y_um).collect();
    let yp: Vec<f64> = rec.rows.iter().map(|r| r.yp_um).collect();
    let want = seek_metrics(&y, Some(&yp), 25e-6, 0.0, 2.0, 0.05).unwrap();
    assert_eq!(
        s.paper_band,
        Some(want),
        "from rest at 0, as the launcher's in-process report"
    );
    // A run that rests at 0 has no seek.
    let mut rest = step_run(300, 0, false);
    for r in &mut rest.rows {
        r.yr_um = 0.0;
    }
    assert!(
        analyze_tracking(&rest.rows, &rest.seeks, &ReportOptions::default())
            .report
            .seeks
            .is_empty()
    );
}

#[test]
fn a_seek_with_lost_samples_gets_no_metrics_and_says_why() {
    let mut rec = step_run(300, 40, true);
    rec.rows.retain(|r| r.seq != 100);
    let a = analyze_tracking(&rec.rows, &rec.seeks, &ReportOptions::default());
    let s = &a.report.seeks[0];
    assert_eq!(s.missing_samples, 1);
    assert!(s.paper_band.is_none());
    assert!(
        s.note.as_deref().unwrap().contains("not recorded"),
        "{:?}",
        s.note
    );
}

#[test]
fn a_request_that_never_took_effect_is_listed_as_not_applied() {
    let mut rec = step_run(300, 40, true);
    rec.seeks.push(SeekRecord {
        request_id: 8,
        yr_um: 9.0,
        at_seq: 100,
        after_seq: -1,
    });
    let a = analyze_tracking(&rec.rows, &rec.seeks, &ReportOptions::default());
    assert_eq!(a.report.seeks.len(), 1);
    assert_eq!(a.report.unapplied_seek_requests.len(), 1);
    assert_eq!(a.report.unapplied_seek_requests[0].request_id, 8);
}

#[test]
fn track_following_reports_pes_psd_and_the_runout_split() {
    // PES = y − d: a 100-sample periodic part plus an alternating non-periodic part.
    let ts = 25e-6;
    let mut rec = recorder(ts);
    for seq in 0..4000_u64 {
        let periodic = 0.05 * (2.0 * std::f64::consts::PI * (seq % 100) as f64 / 100.0).sin();
        let rest = if (seq / 100) % 2 == 0 { 0.01 } else { -0.01 };
        let mut t = truth(seq, ts, periodic + rest, false, 0);
        t.d_um = 0.0;
        rec.on_truth(&t);
        rec.on_telemetry(&telemetry(seq, 0.0, MODE_VCM_ONLY));
    }
    let rec = rec.finish();
    let opts = ReportOptions {
        track_following: vec![SeqRange {
            from_seq: 0,
            to_seq: 4000,
        }],
        samples_per_rev: Some(100),
        ..ReportOptions::default()
    };
    let a = analyze_tracking(&rec.rows, &rec.seeks, &opts);
    let st = &a.report.track_following[0];
    assert_eq!(st.mode, "vcm-only");
    let pes: Vec<f64> = rec.rows.iter().map(|r| r.y_um - r.d_um).collect();
    let want = monitor::pes_stats(&pes).unwrap();
    let got = st.pes.unwrap();
    assert_eq!(got.count, 4000);
    assert_eq!(got.three_sigma_nm, want.three_sigma * 1e3);
    let psd = st.psd.as_ref().unwrap();
    assert_eq!(psd.nperseg, 2048, "the largest power of two that fits");
    assert_eq!(psd.freq_hz.len(), 1025);
    let split = st.runout.unwrap();
    assert_eq!(split.revolutions, 40);
    // The repeatable part is the sine (p-p 100 nm); the alternating ±10 nm is not.
    assert!((split.rpe_peak_to_peak_nm - 100.0).abs() < 1.0, "{split:?}");
    assert!((split.nrpe_three_sigma_nm - 30.0).abs() < 1.0, "{split:?}");
}

/// A seek to 2 µm at 400 that settles on the quiet drive; from 1000 on the head follows a
/// runout of ±0.3 µm (period 200 samples), out of the ±0.1 µm band but for ~21 samples
/// of each half period. Fed up to `end` (excluded), then the live status.
fn live_settling(end: u64, quiet_until_seq: Option<u64>) -> Option<f64> {
    let ts = 25e-6;
    let mut rec = Recorder::new(&RecorderConfig {
        ts_s: ts,
        expected_samples: None,
        quiet_until_seq,
    })
    .unwrap();
    rec.on_seek(&SeekRequest {
        request_id: 0,
        yr_um: 2.0,
        at_seq: 400,
    });
    for seq in 0..end {
        let yr = if seq < 400 { 0.0 } else { 2.0 };
        let y = match seq {
            0..=399 => 0.0,
            400..=999 => 2.0 - 2.0 * (-((seq - 400) as f64) / 4.0).exp(),
            _ => 2.0 + 0.3 * (2.0 * std::f64::consts::PI * (seq - 1000) as f64 / 200.0).sin(),
        };
        rec.on_truth(&truth(seq, ts, y, false, 0));
        rec.on_telemetry(&telemetry(seq, yr, MODE_PROPOSED));
    }
    rec.end_batch();
    rec.live_status().last_seek_settling_s
}

#[test]
fn the_live_status_line_prints_settling_only_for_a_seek_that_settled() {
    // The ±5 % settling of the quiet drive's seek, as the report has it.
    let y: Vec<f64> = (400..1000)
        .map(|k| 2.0 - 2.0 * (-((k - 400) as f64) / 4.0).exp())
        .collect();
    let settled = seek_metrics(&y, None, 25e-6, 0.0, 2.0, 0.05)
        .unwrap()
        .settling_time_s;
    assert!(settled.is_some_and(|s| s < 1e-3), "{settled:?}");
    // Moving toward its target: not settled yet.
    assert_eq!(live_settling(405, None), None);
    // Inside the band for 64 samples and more: settled.
    assert_eq!(live_settling(900, None), settled);
    // The head back inside the band for 16 samples after the runout took it out (at
    // 1205; it left at ~1189): the time since the seek is no settling time.
    assert_eq!(live_settling(1206, None), None);
    // With the quiet drive's end known (the scenario's disturbances_from_sample), the
    // seek's record ends there, as the report's does: its settling stays printed
    // through the track following.
    for end in [1206, 1300, 2000] {
        assert_eq!(live_settling(end, Some(1000)), settled, "fed to {end}");
    }
    let line = monitor::recorder::LiveStatus {
        ticks: 1206,
        deadline_misses: 0,
        round_trip_p50_ns: None,
        round_trip_p99_ns: None,
        round_trip_max_ns: None,
        last_seek_settling_s: live_settling(1206, None),
        pes_three_sigma_um: None,
        monitor_lost: 0,
        expected_samples: None,
    }
    .line();
    assert!(line.contains("last seek settle - |"), "{line}");
}
