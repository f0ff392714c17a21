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
