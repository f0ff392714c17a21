//! Drive families: what a family file expands to, and how a bad one is refused.

use plant_node::family::{DriveFamily, FamilyError};
use plant_node::DriveConfig;

fn family(text: &str) -> Result<DriveFamily, FamilyError> {
    DriveFamily::from_toml_str(text, None)
}

#[test]
fn a_grid_family_is_every_combination_with_the_last_axis_fastest() {
    let f = family(
        r#"
        expansion = "grid"
        [resonance_shift_pct]
        min = -4.0
        max = 4.0
        points = 3
        [resonance_damping_factor]
        min = 0.5
        max = 2.0
        points = 3
        "#,
    )
    .unwrap();
    let v = f.variations();
    assert_eq!(v.len(), 9);
    assert_eq!(v[0].vcm_resonance_shift_pct, -4.0);
    assert_eq!(v[0].resonance_damping_factor, 0.5);
    // The damping factor is spaced geometrically: 0.5, 1, 2 (1 to rounding of powf).
    assert!((v[1].resonance_damping_factor - 1.0).abs() < 1e-12);
    assert_eq!(v[2].resonance_damping_factor, 2.0);
    assert_eq!(v[3].vcm_resonance_shift_pct, 0.0);
    let m = f.members().unwrap();
    // 4 % below 6800 Hz, and the pole damping halved; the zeros untouched.
    let r = &m[0].drive.pzt.resonances[0];
    assert!((r.freq_hz - 6528.0).abs() < 1e-9, "{}", r.freq_hz);
    assert_eq!(r.damping, 0.002);
    assert_eq!(r.zero_damping, 0.05);
}

#[test]
fn a_random_family_repeats_with_its_seed_and_stays_in_its_ranges() {
    let text = r#"
        expansion = "random"
        samples = 50
        seed = 7
        [vcm_gain_pct]
        min = -10.0
        max = 10.0
        [td_us]
        min = 8.0
        max = 12.0
        "#;
    let a = family(text).unwrap().variations();
    let b = family(text).unwrap().variations();
    assert_eq!(a, b);
    // include_nominal defaults to true: member 0 changes nothing.
    assert_eq!(a[0], plant_node::family::Variation::default());
    for v in &a[1..] {
        assert!((-10.0..=10.0).contains(&v.vcm_gain_pct), "{v:?}");
        let td = v.td_s.unwrap();
        assert!((8e-6..=12e-6).contains(&td), "{v:?}");
        assert_eq!(v.pzt_gain_pct, 0.0);
    }
    let other = family(&text.replace("seed = 7", "seed = 8"))
        .unwrap()
        .variations();
    assert_ne!(a[1..], other[1..]);
}

#[test]
fn the_nominal_member_is_the_base_drive_bit_for_bit() {
    let f = family("expansion = \"grid\"\n[pzt_gain_pct]\nmin = 0.0\nmax = 0.0\n").unwrap();
    let m = f.members().unwrap();
    assert_eq!(m.len(), 1);
    assert_eq!(m[0].drive, DriveConfig::default());
}

#[test]
fn a_bad_family_is_refused_naming_the_key_the_value_and_the_range() {
    for (text, needle) in [
        (
            "expansion = \"grid\"\n[resonance_shift_pct]\nmin = -60.0\nmax = 0.0\npoints = 2\n",
            "resonance_shift_pct.min = -60 is out of range: allowed -50 ..= 50 %",
        ),
        (
            "expansion = \"grid\"\n[vcm_gain_pct]\nmin = -5.0\nmax = 5.0\n",
            "vcm_gain_pct.points: missing",
        ),
        ("expansion = \"random\"\nseed = 1\n", "samples: missing"),
        (
            "expansion = \"random\"\nsamples = 3\nseed = 1\n[td_us]\nmin = 8.0\nmax = 30.0\n",
            "td_us.max = 30",
        ),
        ("expansion = \"grid\"\nshift = 3\n", "unknown field `shift`"),
    ] {
        let e = family(text)
            .and_then(|f| f.members().map(|_| ()))
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle), "{text:?}: {e}");
    }
}

#[test]
fn an_independent_family_moves_each_resonance_on_its_own_within_its_ranges() {
    let f = DriveFamily::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("drives/family-independent.toml"),
    )
    .unwrap();
    let m = f.members().unwrap();
    assert!(m.len() >= 500, "{}", m.len());
    // Member 0 is the default drive itself, bit for bit.
    assert_eq!(m[0].drive, DriveConfig::default());
    let base = DriveConfig::default();
    let resonances = |d: &DriveConfig| -> Vec<(f64, f64, f64)> {
        d.vcm
            .resonances
            .iter()
            .chain(&d.pzt.resonances)
            .map(|r| (r.freq_hz, r.damping, r.zero_damping))
            .collect()
    };
    let nominal = resonances(&base);
    let mut spread = [(f64::MAX, f64::MIN); 3];
    let mut together = 0;
    for member in &m[1..] {
        let r = resonances(&member.drive);
        for (i, ((f, z, zz), (f0, z0, zz0))) in r.iter().zip(&nominal).enumerate() {
            let shift = (f / f0 - 1.0) * 100.0;
            assert!((-6.0 - 1e-9..=6.0 + 1e-9).contains(&shift), "{shift}");
            let factor = z / z0;
            assert!((0.5 - 1e-12..=2.0 + 1e-12).contains(&factor), "{factor}");
            // The zeros move with their resonance and keep their damping.
            assert_eq!(zz, zz0);
            spread[i] = (spread[i].0.min(shift), spread[i].1.max(shift));
        }
        // Each resonance draws its own shift: two alike to 0.5 % would be a coincidence.
        let s: Vec<f64> = r.iter().zip(&nominal).map(|(a, b)| a.0 / b.0).collect();
        if (s[0] - s[1]).abs() < 0.005 && (s[1] - s[2]).abs() < 0.005 {
            together += 1;
        }
        // The gains and Td are the base drive's.
        assert_eq!(member.drive.vcm.nominal, base.vcm.nominal);
        assert_eq!(member.drive.pzt.nominal, base.pzt.nominal);
        assert_eq!(member.drive.timing, base.timing);
    }
    // The draws fill their range (each resonance reaches within 0.5 % of both ends).
    for (lo, hi) in spread {
        assert!(lo < -5.5 && hi > 5.5, "{lo} .. {hi}");
    }
    assert!(together < 10, "{together} members moved all three together");
}

#[test]
fn the_one_by_one_axes_are_for_random_families_only() {
    let e = family(
        "expansion = \"grid\"\n[each_resonance_shift_pct]\nmin = -1.0\nmax = 1.0\npoints = 2\n",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("each_resonance_shift_pct"), "{e}");
    // A family without the one-by-one axes varies no resonance on its own; one with the
    // damping axis alone gives each resonance its own factor and no shift of its own.
    let text =
        "expansion = \"random\"\nsamples = 20\nseed = 3\n[vcm_gain_pct]\nmin = -10.0\nmax = 10.0\n";
    let plain = family(text).unwrap().variations();
    let each = family(&format!(
        "{text}[each_resonance_damping_factor]\nmin = 0.5\nmax = 2.0\n"
    ))
    .unwrap()
    .variations();
    assert_eq!(plain[1].each.len, 0);
    assert_eq!(each[1].each.len, 3);
    assert!(each[1]
        .each
        .iter()
        .all(|(s, f)| s == 0.0 && (0.5..=2.0).contains(&f)));
}
