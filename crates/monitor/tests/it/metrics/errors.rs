//! Every input check: the variant, and a message that names the argument and the range.

use monitor::{
    pes_stats, rro_nrro_split, seek_metrics, try_settling_time_abs_s, welch_psd, MetricsError,
};

/// The error's message, checked to mention each of `needles`.
fn says(err: MetricsError, needles: &[&str]) -> MetricsError {
    let msg = err.to_string();
    for n in needles {
        assert!(msg.contains(n), "`{msg}` should mention `{n}`");
    }
    err
}

const Y: [f64; 4] = [0.0, 1.0, 2.0, 2.0];

#[test]
fn seek_metrics_rejects_each_bad_argument_by_name() {
    let e = seek_metrics(&[], None, 1.0, 0.0, 2.0, 0.05).unwrap_err();
    assert_eq!(
        says(e, &["y_um", "empty"]),
        MetricsError::Empty {
            argument: "y_um",
            min: 1
        }
    );

    let e = seek_metrics(&Y, Some(&[0.0; 3]), 1.0, 0.0, 2.0, 0.05).unwrap_err();
    assert_eq!(
        says(e, &["yp_um", "3", "y_um", "4"]),
        MetricsError::LengthMismatch {
            argument: "yp_um",
            reference: "y_um",
            expected: 4,
            actual: 3
        }
    );

    let e = seek_metrics(&[0.0, f64::NAN], None, 1.0, 0.0, 2.0, 0.05).unwrap_err();
    assert!(matches!(
        says(e, &["y_um[1]", "NaN", "finite"]),
        MetricsError::NonFiniteSample { index: 1, .. }
    ));

    let e = seek_metrics(
        &Y,
        Some(&[0.0, 0.0, f64::INFINITY, 0.0]),
        1.0,
        0.0,
        2.0,
        0.05,
    )
    .unwrap_err();
    says(e, &["yp_um[2]", "inf"]);

    for ts_s in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = seek_metrics(&Y, None, ts_s, 0.0, 2.0, 0.05).unwrap_err();
        says(e, &["ts_s", "> 0"]);
    }
    for band in [0.0, 1.0, -0.1, 1.5, f64::NAN] {
        let e = seek_metrics(&Y, None, 1.0, 0.0, 2.0, band).unwrap_err();
        says(e, &["band_fraction", "0 < band_fraction < 1"]);
    }
    let e = seek_metrics(&Y, None, 1.0, 2.0, 2.0, 0.05).unwrap_err();
    assert_eq!(
        says(e, &["zero-length", "y_target_um", "y_start_um"]),
        MetricsError::ZeroLengthSeek {
            y_start_um: 2.0,
            y_target_um: 2.0
        }
    );
    let e = seek_metrics(&Y, None, 1.0, f64::NAN, 2.0, 0.05).unwrap_err();
    says(e, &["y_start_um", "finite"]);
}

#[test]
fn the_checked_absolute_settling_rejects_each_bad_argument_by_name() {
    says(
        try_settling_time_abs_s(&[], 1.0, 0.0, 0.1).unwrap_err(),
        &["y_um"],
    );
    says(
        try_settling_time_abs_s(&Y, 0.0, 0.0, 0.1).unwrap_err(),
        &["ts_s", "> 0"],
    );
    says(
        try_settling_time_abs_s(&Y, 1.0, f64::NAN, 0.1).unwrap_err(),
        &["y_target_um"],
    );
    says(
        try_settling_time_abs_s(&Y, 1.0, 2.0, -0.1).unwrap_err(),
        &["half_width_um", ">= 0"],
    );
    assert_eq!(try_settling_time_abs_s(&Y, 1.0, 2.0, 0.0), Ok(Some(2.0)));
}

#[test]
fn pes_stats_rejects_empty_and_non_finite_input() {
    says(pes_stats(&[]).unwrap_err(), &["pes", "empty"]);
    says(
        pes_stats(&[0.0, 0.0, f64::NEG_INFINITY]).unwrap_err(),
        &["pes[2]", "-inf"],
    );
}

#[test]
fn welch_psd_rejects_each_bad_argument_by_name() {
    let x = [0.0; 8];
    says(welch_psd(&[], 1.0, 2).unwrap_err(), &["`x`", "empty"]);
    says(welch_psd(&[0.0, f64::NAN], 1.0, 2).unwrap_err(), &["x[1]"]);
    says(welch_psd(&x, 0.0, 4).unwrap_err(), &["fs_hz", "> 0"]);
    for nperseg in [0, 1, 9] {
        let e = welch_psd(&x, 1.0, nperseg).unwrap_err();
        assert_eq!(
            says(e, &["nperseg", "2 <= nperseg <= 8"]),
            MetricsError::CountOutOfRange {
                argument: "nperseg",
                value: nperseg,
                min: 2,
                max: 8,
                why: "a segment needs two samples and must fit in `x`",
            }
        );
    }
    assert!(welch_psd(&x, 1.0, 8).is_ok() && welch_psd(&x, 1.0, 2).is_ok());
}

#[test]
fn rro_nrro_split_rejects_each_bad_argument_by_name() {
    says(rro_nrro_split(&[], 2).unwrap_err(), &["pes", "empty"]);
    says(
        rro_nrro_split(&[0.0; 3], 2).unwrap_err(),
        &["pes", "3", "at least 4"],
    );
    says(
        rro_nrro_split(&[0.0, f64::NAN, 0.0, 0.0], 2).unwrap_err(),
        &["pes[1]"],
    );
    for spr in [0, 1, 6] {
        let e = rro_nrro_split(&[0.0; 10], spr).unwrap_err();
        says(
            e,
            &[
                "samples_per_rev",
                "2 <= samples_per_rev <= 5",
                "two whole revolutions",
            ],
        );
    }
    assert!(rro_nrro_split(&[0.0; 10], 5).is_ok());
}
