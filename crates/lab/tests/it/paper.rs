//! The paper's results on the full emulated drive (resonances, notches, estimator,
//! computation delay, sensor quantization): what `launch paper` prints, checked.

use lab::paper::{
    reproduce, run_seek, PaperReport, PaperSetup, PAPER_CONVENTIONAL_MS, PAPER_PROPOSED_MS,
    TABLE1_LENGTHS_UM,
};
use servo_node::Mode;
use std::sync::OnceLock;

/// One sample at 40 kHz, ms: the resolution of every settling time.
const SAMPLE_MS: f64 = 0.025;

fn report() -> &'static PaperReport {
    static R: OnceLock<PaperReport> = OnceLock::new();
    R.get_or_init(|| reproduce(&PaperSetup::default()).expect("the default setup runs"))
}

fn settled(v: Option<f64>, what: &str) -> f64 {
    v.unwrap_or_else(|| panic!("{what} never settled within the 5 ms record"))
}

#[test]
fn proposed_is_never_slower_than_conventional_by_more_than_one_sample() {
    // Every row of Table I, the 0.5 µm seek included (the paper: 0.25 ms for both there,
    // since within the PZT stroke the PZT loop dominates whatever the VCM's ζ1).
    for row in &report().seek {
        let c = settled(row.conventional_ms, "conventional");
        let p = settled(row.proposed_ms, "proposed");
        assert!(
            p <= c + SAMPLE_MS + 1e-9,
            "{} µm: proposed {p} ms vs conventional {c} ms",
            row.length_um
        );
    }
}

#[test]
fn predicting_over_the_computation_delay_makes_short_seeks_faster() {
    // Without the prediction to t_k + Td the PZT loop loses about 20° at 5 kHz; the
    // short seeks, which the PZT dominates, show it.
    for row in report().seek.iter().filter(|r| r.length_um <= 2.0) {
        let with = settled(row.proposed_ms, "proposed");
        let without = settled(
            row.proposed_no_delay_prediction_ms,
            "proposed w/o prediction",
        );
        assert!(
            without >= with + 4.0 * SAMPLE_MS,
            "{} µm: {without} ms without prediction vs {with} ms with",
            row.length_um
        );
    }
}

#[test]
fn proposed_is_at_least_ten_percent_faster_at_two_three_and_five_micrometres() {
    for row in report()
        .seek
        .iter()
        .filter(|r| [2.0, 3.0, 5.0].contains(&r.length_um))
    {
        let c = settled(row.conventional_ms, "conventional");
        let p = settled(row.proposed_ms, "proposed");
        assert!(
            p <= 0.9 * c + 1e-9,
            "{} µm: proposed {p} ms is not 10 % faster than conventional {c} ms",
            row.length_um
        );
    }
}

#[test]
fn proposed_and_conventional_agree_within_five_percent_at_ten_micrometres() {
    let row = report().seek.iter().find(|r| r.length_um == 10.0).unwrap();
    let c = settled(row.conventional_ms, "conventional");
    let p = settled(row.proposed_ms, "proposed");
    // 5 % of 0.45 ms is 0.9 samples: allow the sample quantization on top.
    assert!(
        (p - c).abs() <= 0.05 * c + SAMPLE_MS + 1e-9,
        "10 µm: proposed {p} ms vs conventional {c} ms"
    );
}

#[test]
fn every_settling_time_is_within_fifty_percent_of_the_papers() {
    for (i, row) in report().seek.iter().enumerate() {
        assert_eq!(row.length_um, TABLE1_LENGTHS_UM[i]);
        for (ours, paper, what) in [
            (
                row.conventional_ms,
                PAPER_CONVENTIONAL_MS[i],
                "conventional",
            ),
            (row.proposed_ms, PAPER_PROPOSED_MS[i], "proposed"),
        ] {
            let ours = settled(ours, what);
            assert!(
                (ours - paper).abs() <= 0.5 * paper,
                "{} µm {what}: {ours} ms against the paper's {paper} ms",
                row.length_um
            );
        }
    }
}

#[test]
fn vcm_only_track_following_pes_is_calibrated_to_the_papers_167_nm() {
    let t = &report().track_following;
    assert!(
        (t.pes_3sigma_vcm_only_nm - 167.1).abs() <= 0.1 * 167.1,
        "VCM-only PES 3σ {} nm",
        t.pes_3sigma_vcm_only_nm
    );
}

#[test]
fn both_stages_lower_the_track_following_pes_by_at_least_ten_percent() {
    let t = &report().track_following;
    assert!(
        t.pes_3sigma_dual_nm <= 0.9 * t.pes_3sigma_vcm_only_nm,
        "dual {} nm vs VCM only {} nm",
        t.pes_3sigma_dual_nm,
        t.pes_3sigma_vcm_only_nm
    );
}

#[test]
fn the_pzt_stays_inside_its_stroke_while_track_following() {
    // The paper's stroke is ±0.5 µm (docs/paper-notes.md: 1.25 V × 0.43 µm/V = 0.54 µm).
    let t = &report().track_following;
    assert!(
        t.pzt_stroke_used_um < 0.5,
        "PZT used {} µm",
        t.pzt_stroke_used_um
    );
}

#[test]
fn a_seek_in_the_opposite_direction_is_the_mirror_image_of_the_forward_one() {
    let setup = PaperSetup::default();
    for mode in [Mode::Proposed, Mode::Conventional, Mode::VcmOnly] {
        let (fwd, mf) = run_seek(&setup, mode, true, 3.0).unwrap();
        let (back, mb) = run_seek(&setup, mode, true, -3.0).unwrap();
        // Every block is odd-symmetric (linear plant, symmetric clips, round-to-nearest
        // quantization, PTOS and γ use |e|): IEEE arithmetic negates exactly.
        for k in 0..fwd.len() {
            assert_eq!(fwd.y_um[k], -back.y_um[k], "{mode:?} y at sample {k}");
            assert_eq!(fwd.u_vcm_v[k], -back.u_vcm_v[k], "{mode:?} u_vcm at {k}");
            assert_eq!(fwd.u_pzt_v[k], -back.u_pzt_v[k], "{mode:?} u_pzt at {k}");
        }
        assert_eq!(mf.settling_time_s, mb.settling_time_s);
    }
}
