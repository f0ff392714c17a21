//! The plots are well-formed SVG with one polyline per data series, in the series'
//! colour, and a legend entry naming each.

use monitor::metrics::welch_psd;
use monitor::plot::{
    hex, latency_svg, pes_svg, seek_response_svg, PesSeries, SeekPlot, COLOR_BAND, COLOR_MARK,
    COLOR_U_PZT, COLOR_Y, COLOR_YP, COLOR_YV, SERIES_COLORS,
};
use monitor::recorder::new_timing_histogram;
use plotters::style::RGBColor;

/// Parses `svg` (panics if it is not well-formed XML with an `<svg>` root) and returns
/// it for queries.
fn parse(svg: &str) -> roxmltree::Document<'_> {
    let doc = roxmltree::Document::parse(svg).expect("well-formed XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    doc
}

/// Polylines drawn in `color` with more than `min_points` points.
fn polylines(doc: &roxmltree::Document<'_>, color: RGBColor, min_points: usize) -> usize {
    doc.descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .filter(|n| n.attribute("stroke") == Some(hex(color).as_str()))
        .filter(|n| {
            n.attribute("points")
                .map_or(0, |p| p.split_whitespace().count())
                > min_points
        })
        .count()
}

fn texts(doc: &roxmltree::Document<'_>) -> Vec<String> {
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").trim().to_string())
        .collect()
}

fn filled_rects(doc: &roxmltree::Document<'_>, color: RGBColor) -> usize {
    doc.descendants()
        .filter(|n| n.has_tag_name("rect") && n.attribute("fill") == Some(hex(color).as_str()))
        .count()
}

#[test]
fn a_seek_plot_has_y_yv_yp_the_pzt_command_the_band_and_the_settling_marks() {
    let n = 200;
    let y: Vec<f64> = (0..n)
        .map(|k| 2.0 * (1.0 - (-(k as f64) / 6.0).exp()))
        .collect();
    let yp: Vec<f64> = (0..n).map(|k| 0.2 * (-(k as f64) / 10.0).exp()).collect();
    let yv: Vec<f64> = y.iter().zip(&yp).map(|(a, b)| a - b).collect();
    let u: Vec<f64> = yp.iter().map(|v| 5.0 * v).collect();
    let svg = seek_response_svg(&SeekPlot {
        title: "Seek 0 of 2.000 µm",
        ts_s: 25e-6,
        y_um: &y,
        yv_um: &yv,
        yp_um: &yp,
        u_pzt_v: &u,
        y_target_um: 2.0,
        band_half_width_um: 0.1,
        settling_s: Some(19.0 * 25e-6),
        track_settling_s: Some(30.0 * 25e-6),
    })
    .unwrap();
    let doc = parse(&svg);
    for c in [COLOR_Y, COLOR_YV, COLOR_YP, COLOR_U_PZT] {
        assert_eq!(polylines(&doc, c, 100), 1, "one data line in {}", hex(c));
        assert_eq!(filled_rects(&doc, c), 1, "one legend mark in {}", hex(c));
    }
    // The band is a filled rectangle (plus its legend mark); both settling instants are
    // vertical two-point lines.
    assert_eq!(filled_rects(&doc, COLOR_BAND), 2);
    assert_eq!(polylines(&doc, COLOR_MARK, 1), 2);
    let t = texts(&doc);
    for name in [
        "y (head)",
        "yV (VCM)",
        "yP (PZT)",
        "u_PZT",
        "±5 % band",
        "position, µm",
        "PZT command, V",
    ] {
        assert!(
            t.iter().any(|s| s == name),
            "legend/axis text {name:?} in {t:?}"
        );
    }
    assert!(t.iter().any(|s| s == "settled (±5 %) at 0.475 ms"), "{t:?}");
    assert!(
        t.iter().any(|s| s == "settled (track window) at 0.750 ms"),
        "{t:?}"
    );
    assert!(t.iter().any(|s| s == "Seek 0 of 2.000 µm"));
}

#[test]
fn a_pes_plot_puts_vcm_only_beside_dual_stage_with_both_psds() {
    let fs = 40_000.0;
    let a: Vec<f64> = (0..8000)
        .map(|k| 0.05 * (k as f64 * 0.01).sin() + 0.01 * ((k * 7919) % 13) as f64 / 13.0)
        .collect();
    let b: Vec<f64> = a.iter().map(|v| 0.7 * v).collect();
    let pa = welch_psd(&a, fs, 1024).unwrap();
    let pb = welch_psd(&b, fs, 1024).unwrap();
    let series = [
        PesSeries {
            label: "VCM only".to_string(),
            ts_s: 25e-6,
            pes_um: &a,
            psd: Some(&pa),
        },
        PesSeries {
            label: "dual stage (proposed)".to_string(),
            ts_s: 25e-6,
            pes_um: &b,
            psd: Some(&pb),
        },
    ];
    let svg = pes_svg("Track following", &series).unwrap();
    let doc = parse(&svg);
    for c in &SERIES_COLORS[..2] {
        assert_eq!(
            polylines(&doc, *c, 100),
            2,
            "the PES and the PSD in {}",
            hex(*c)
        );
    }
    assert_eq!(polylines(&doc, SERIES_COLORS[2], 1), 0);
    let t = texts(&doc);
    for name in [
        "PES VCM only",
        "PES dual stage (proposed)",
        "PSD VCM only",
        "PSD dual stage (proposed)",
    ] {
        assert!(t.iter().any(|s| s == name), "{name:?} in {t:?}");
    }
    assert!(t.iter().any(|s| s.contains("dB re 1 µm²/Hz")));
}

#[test]
fn a_latency_plot_has_one_line_per_figure_and_the_bar() {
    let mut rt = new_timing_histogram();
    let mut wake = new_timing_histogram();
    for v in 1..=10_000_u64 {
        rt.record(1000 + v).unwrap();
        wake.record(500 + v / 2).unwrap();
    }
    let empty = new_timing_histogram();
    let svg = latency_svg(
        "latency",
        &[
            ("round_trip", &rt),
            ("servo_wakeup", &wake),
            ("servo_compute", &empty),
        ],
        Some(("LinuxCNC bar", 20.0)),
    )
    .unwrap();
    let doc = parse(&svg);
    assert_eq!(polylines(&doc, SERIES_COLORS[0], 10), 1);
    assert_eq!(polylines(&doc, SERIES_COLORS[1], 10), 1);
    assert_eq!(
        polylines(&doc, SERIES_COLORS[2], 0),
        0,
        "an empty histogram draws nothing"
    );
    assert_eq!(polylines(&doc, COLOR_MARK, 1), 1, "the bar");
    let t = texts(&doc);
    for name in ["round_trip", "servo_wakeup", "LinuxCNC bar", "99%", "99.9%"] {
        assert!(t.iter().any(|s| s == name), "{name:?} in {t:?}");
    }
    assert!(!t.iter().any(|s| s == "servo_compute"));
}

#[test]
fn plots_without_data_are_refused_not_drawn_empty() {
    let none: [f64; 0] = [];
    let e = seek_response_svg(&SeekPlot {
        title: "x",
        ts_s: 25e-6,
        y_um: &none,
        yv_um: &none,
        yp_um: &none,
        u_pzt_v: &none,
        y_target_um: 1.0,
        band_half_width_um: 0.05,
        settling_s: None,
        track_settling_s: None,
    })
    .unwrap_err();
    assert!(e.to_string().contains("no samples"), "{e}");
    assert!(pes_svg("x", &[]).is_err());
    let empty = new_timing_histogram();
    assert!(latency_svg("x", &[("a", &empty)], None).is_err());
}
