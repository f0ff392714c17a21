//! Configuration: defaults, the shipped file, and every rejection naming its field.

use std::path::Path;

use servo_node::decoupled::DecoupledLaw;
use servo_node::{Controller, ControllerConfig, ControllerConfigError, Mode, NotchDiscretization};

fn shipped() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("controllers/paper.toml")
}

#[test]
fn the_shipped_paper_toml_equals_the_default() {
    let cfg = ControllerConfig::load(&shipped()).unwrap();
    assert_eq!(cfg, ControllerConfig::default());
}

#[test]
fn every_builtin_controller_is_its_shipped_file_and_valid() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("controllers");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    // Every shipped file is built in, under its stem.
    let mut names: Vec<_> = ControllerConfig::BUILTIN.iter().map(|(n, _)| *n).collect();
    names.sort_unstable();
    let stems: Vec<_> = files
        .iter()
        .map(|p| p.file_stem().unwrap().to_str().unwrap().to_owned())
        .collect();
    assert_eq!(names, stems);
    for (name, file) in stems.iter().zip(&files) {
        let built_in = ControllerConfig::from_source(&name.parse().unwrap()).unwrap();
        assert_eq!(built_in, ControllerConfig::load(file).unwrap(), "{name}");
        built_in
            .validate()
            .unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    let e = ControllerConfig::from_source(&"adaptiv".parse().unwrap()).unwrap_err();
    assert!(matches!(e, ControllerConfigError::UnknownBuiltin(_)), "{e}");
    assert!(
        e.to_string().starts_with(
            "`adaptiv` is no built-in controller (built in: paper, tuned, adaptive, \
             robust-notch, decoupled)"
        ),
        "{e}"
    );
}

#[test]
fn the_shipped_tuned_and_robust_notch_files_change_only_what_they_say() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("controllers");
    // tuned.toml: the paper's controller plus a schedule table.
    let mut tuned = ControllerConfig::load(&dir.join("tuned.toml")).unwrap();
    assert!(Controller::new(&tuned).is_ok());
    assert!(
        tuned.schedule.table.len() >= 24,
        "{}",
        tuned.schedule.table.len()
    );
    tuned.schedule.table.clear();
    assert_eq!(tuned, ControllerConfig::default());
    // robust-notch.toml: the paper's controller with split notches.
    let mut robust = ControllerConfig::load(&dir.join("robust-notch.toml")).unwrap();
    assert!(Controller::new(&robust).is_ok());
    assert!(robust
        .notches
        .vcm
        .iter()
        .chain(&robust.notches.pzt)
        .all(|n| n.split_pct > 0.0));
    robust.notches = ControllerConfig::default().notches;
    assert_eq!(robust, ControllerConfig::default());
    // adaptive.toml: the tuned schedule with robust notches until the spin-up has
    // identified the resonances, and the identification on.
    let mut adaptive = ControllerConfig::load(&dir.join("adaptive.toml")).unwrap();
    assert!(Controller::new(&adaptive).is_ok());
    assert!(adaptive.adaptive.enabled);
    let tuned = ControllerConfig::load(&dir.join("tuned.toml")).unwrap();
    assert_eq!(adaptive.schedule, tuned.schedule);
    adaptive.adaptive = ControllerConfig::default().adaptive;
    adaptive.notches = tuned.notches.clone();
    assert_eq!(adaptive, tuned);
    // Off by default, and absent from a file that does not use it.
    assert!(!ControllerConfig::default().adaptive.enabled);
    let text = toml::to_string(&ControllerConfig::default()).unwrap();
    assert!(!text.contains("adaptive"), "{text}");
    let e = ControllerConfig::from_toml_str("[adaptive]\nenable = true").unwrap_err();
    assert!(e.to_string().contains("unknown field"), "{e}");
}

#[test]
fn an_empty_toml_is_the_papers_controller() {
    let cfg = ControllerConfig::from_toml_str("").unwrap();
    assert_eq!(cfg, ControllerConfig::default());
    assert_eq!(cfg.mode, Mode::Proposed);
    assert!(cfg.predict_delay);
    assert!(Controller::new(&cfg).is_ok());
}

#[test]
fn the_default_round_trips_through_toml() {
    let text = toml::to_string(&ControllerConfig::default()).unwrap();
    assert_eq!(
        ControllerConfig::from_toml_str(&text).unwrap(),
        ControllerConfig::default()
    );
}

#[test]
fn modes_and_methods_parse_in_kebab_case() {
    let cfg = ControllerConfig::from_toml_str(
        "mode = \"vcm-only\"\npredict_delay = false\n[notches]\nmethod = \"matched-pole-zero\"",
    )
    .unwrap();
    assert_eq!(cfg.mode, Mode::VcmOnly);
    assert!(!cfg.predict_delay);
    assert_eq!(cfg.notches.method, NotchDiscretization::MatchedPoleZero);
    assert!(Controller::new(&cfg).is_ok());
}

#[test]
fn unknown_fields_and_bad_values_are_rejected_by_the_parser_naming_them() {
    for (text, name) in [
        ("[ptos]\nomega_hz = 1200.0", "omega_hz"),
        ("gain = 1.0", "gain"),
        ("mode = \"fast\"", "fast"),
        (
            "[notches]\nvcm = [{ freq_hz = 4200.0, zeta1 = 0.02 }]",
            "zeta2",
        ),
        (
            "[notches]\nvcm = [{ freq_hz = 4200.0, zeta1 = 0.02, zeta2 = 0.2, q = 1.0 }]",
            "q",
        ),
        ("[decoupled]\nvcm_gain = 0.02", "vcm_gain"),
        ("[decoupled]\nseek = \"ramp\"", "ramp"),
    ] {
        let err = ControllerConfig::from_toml_str(text).unwrap_err();
        assert!(
            matches!(err, ControllerConfigError::Parse(_)),
            "{text}: {err}"
        );
        assert!(err.to_string().contains(name), "{text}: {err}");
    }
}

#[test]
fn a_missing_file_is_an_io_error_naming_the_path() {
    let err = ControllerConfig::load(Path::new("/nonexistent/servo.toml")).unwrap_err();
    assert!(matches!(err, ControllerConfigError::Io { .. }));
    assert!(err.to_string().contains("/nonexistent/servo.toml"));
}

/// Every validation path: the TOML that triggers it and the field it must name.
const REJECTIONS: &[(&str, &str)] = &[
    ("[timing]\nts_s = 0.0", "timing.ts_s"),
    ("[timing]\nts_s = nan", "timing.ts_s"),
    ("[timing]\ntd_s = -1e-6", "timing.td_s"),
    ("[timing]\ntd_s = 25e-6", "timing.td_s"),
    ("[timing]\ntd_s = inf", "timing.td_s"),
    ("[plant]\nb1_um_per_v_s2 = -1.7e8", "plant.b1_um_per_v_s2"),
    ("[plant]\na1_per_s2 = 1.0e9", "plant.a1_per_s2"),
    ("[plant]\na1_per_s2 = -2.0e10", "plant.a1_per_s2"),
    ("[plant]\na2_per_s = 0.0", "plant.a2_per_s"),
    ("[plant]\nb2_um_per_v_s2 = 0.0", "plant.b2_um_per_v_s2"),
    ("[ptos]\nomega1_hz = 0.0", "ptos.omega1_hz"),
    ("[ptos]\nomega1_hz = 20000.0", "ptos.omega1_hz"),
    ("[ptos]\nu1_max_v = 0.0", "ptos.u1_max_v"),
    ("[cnf]\nq1 = 0.0", "cnf.q1"),
    ("[cnf]\nq2 = -1e-9", "cnf.q2"),
    ("[cnf]\nu2_max_v = -1.25", "cnf.u2_max_v"),
    ("[cnf]\nbeta_small_per_um = -0.5", "cnf.beta_small_per_um"),
    ("[cnf]\nbeta_large_per_um = nan", "cnf.beta_large_per_um"),
    ("[cnf]\nbeta_switch_um = -0.5", "cnf.beta_switch_um"),
    ("[schedule]\nzeta1_small = 0.0", "schedule.zeta1_small"),
    ("[schedule]\novershoot_factor = -1.3", "schedule.overshoot_factor"),
    ("[schedule]\nlog_offset = inf", "schedule.log_offset"),
    ("[schedule]\nswitch_um = 0.4", "schedule.switch_um"),
    ("[schedule]\nconventional_zeta1 = 0.0", "schedule.conventional_zeta1"),
    ("[schedule]\ntrack_following_zeta1 = -0.9", "schedule.track_following_zeta1"),
    ("[estimator]\nl_continuous = [5.7e4, 5.1e8, nan, 3.7e8]", "estimator.l_continuous[2]"),
    ("[estimator]\nl_continuous = [0.0, 0.0, 0.0, 0.0]", "estimator.l_continuous"),
    ("[estimator]\nl_continuous = [-5.7e4, 5.1e8, 1.3e4, 3.7e8]", "estimator.l_continuous"),
    (
        "[notches]\nvcm = [{freq_hz = 1e3, zeta1 = 0.0, zeta2 = 0.1}, {freq_hz = 2e3, zeta1 = 0.0, zeta2 = 0.1}, {freq_hz = 3e3, zeta1 = 0.0, zeta2 = 0.1}, {freq_hz = 4e3, zeta1 = 0.0, zeta2 = 0.1}, {freq_hz = 5e3, zeta1 = 0.0, zeta2 = 0.1}]",
        "notches.vcm",
    ),
    ("[notches]\nvcm = [{ freq_hz = 0.0, zeta1 = 0.02, zeta2 = 0.25 }]", "notches.vcm[0].freq_hz"),
    (
        "[notches]\npzt = [{ freq_hz = 6800.0, zeta1 = 0.01, zeta2 = 0.12 }, { freq_hz = 20000.0, zeta1 = 0.01, zeta2 = 0.12 }]",
        "notches.pzt[1].freq_hz",
    ),
    ("[notches]\nvcm = [{ freq_hz = 4200.0, zeta1 = -0.02, zeta2 = 0.25 }]", "notches.vcm[0].zeta1"),
    ("[notches]\npzt = [{ freq_hz = 6800.0, zeta1 = 0.12, zeta2 = 0.12 }]", "notches.pzt[0].zeta2"),
    ("[notches]\npzt = [{ freq_hz = 6800.0, zeta1 = 0.3, zeta2 = 0.12 }]", "notches.pzt[0].zeta2"),
    (
        "[notches]\npzt = [{ freq_hz = 6800.0, zeta1 = 0.004, zeta2 = 0.05, split_pct = 25.0 }]",
        "notches.pzt[0].split_pct",
    ),
    (
        "[notches]\npzt = [{ freq_hz = 19000.0, zeta1 = 0.004, zeta2 = 0.05, split_pct = 10.0 }]",
        "notches.pzt[0].split_pct",
    ),
    // Three split notches are six stages of a four-stage cascade.
    (
        "[notches]\nvcm = [{freq_hz = 1e3, zeta1 = 0.0, zeta2 = 0.1, split_pct = 3.0}, {freq_hz = 2e3, zeta1 = 0.0, zeta2 = 0.1, split_pct = 3.0}, {freq_hz = 3e3, zeta1 = 0.0, zeta2 = 0.1, split_pct = 3.0}]",
        "notches.vcm",
    ),
    (
        "[schedule]\ntable = [{ length_um = 1.0, zeta1 = 0.5, beta_per_um = 1.0 }, { length_um = 1.0, zeta1 = 0.6, beta_per_um = 1.0 }]",
        "schedule.table[1].length_um",
    ),
    (
        "[schedule]\ntable = [{ length_um = 0.0, zeta1 = 0.5, beta_per_um = 1.0 }]",
        "schedule.table[0].length_um",
    ),
    (
        "[schedule]\ntable = [{ length_um = 1.0, zeta1 = 0.0, beta_per_um = 1.0 }]",
        "schedule.table[0].zeta1",
    ),
    (
        "[schedule]\ntable = [{ length_um = 1.0, zeta1 = 0.5, beta_per_um = -1.0 }]",
        "schedule.table[0].beta_per_um",
    ),
    ("[edge]\nmax_abs_y_um = 0.0", "edge.max_abs_y_um"),
    ("[edge]\nmax_abs_y_um = nan", "edge.max_abs_y_um"),
    ("[edge]\nhold_refused_samples = 41", "edge.hold_refused_samples"),
    ("[write_gate]\ntrack_pitch_um = 0.0", "write_gate.track_pitch_um"),
    ("[write_gate]\ntrack_pitch_um = 101.0", "write_gate.track_pitch_um"),
    ("[write_gate]\nwindow_fraction = 0.0", "write_gate.window_fraction"),
    ("[write_gate]\nwindow_fraction = 0.51", "write_gate.window_fraction"),
    ("[write_gate]\nwindow_fraction = inf", "write_gate.window_fraction"),
    ("[write_gate]\non_track_samples = 0", "write_gate.on_track_samples"),
    ("[write_gate]\non_track_samples = 1001", "write_gate.on_track_samples"),
    ("[decoupled]\nvcm_crossover_hz = 0.0", "decoupled.vcm_crossover_hz"),
    ("[decoupled]\nvcm_crossover_hz = 6000.0", "decoupled.vcm_crossover_hz"),
    ("[decoupled]\nvcm_lead_ratio = 1.0", "decoupled.vcm_lead_ratio"),
    ("[decoupled]\nvcm_lead_ratio = 25.0", "decoupled.vcm_lead_ratio"),
    ("[decoupled]\nvcm_integrator_hz = -1.0", "decoupled.vcm_integrator_hz"),
    ("[decoupled]\nvcm_integrator_hz = 820.0", "decoupled.vcm_integrator_hz"),
    ("[decoupled]\nvcm_lowpass_hz = 4000.0", "decoupled.vcm_lowpass_hz"),
    ("[decoupled]\nvcm_lowpass_hz = 20000.0", "decoupled.vcm_lowpass_hz"),
    ("[decoupled]\npzt_dc_gain_v_per_um = 0.0", "decoupled.pzt_dc_gain_v_per_um"),
    ("[decoupled]\npzt_zero_hz = nan", "decoupled.pzt_zero_hz"),
    ("[decoupled]\npzt_pole_hz = 25000.0", "decoupled.pzt_pole_hz"),
    ("[decoupled]\npzt_lowpass_hz = 0.0", "decoupled.pzt_lowpass_hz"),
    ("[decoupled]\npzt_lowpass_zeta = 0.0", "decoupled.pzt_lowpass_zeta"),
    ("[decoupled]\npzt_lowpass_zeta = 2.5", "decoupled.pzt_lowpass_zeta"),
    ("[decoupled]\nvcm_limit_v = -3.0", "decoupled.vcm_limit_v"),
    ("[decoupled]\npzt_limit_v = inf", "decoupled.pzt_limit_v"),
    ("[adaptive]\nspin_up_id_ms = 1001.0", "adaptive.spin_up_id_ms"),
    ("[adaptive]\nspin_up_quiet_ms = -1.0", "adaptive.spin_up_quiet_ms"),
    ("[adaptive]\nexcitation_vcm_v = 1.5", "adaptive.excitation_vcm_v"),
    ("[adaptive]\nexcitation_pzt_v = nan", "adaptive.excitation_pzt_v"),
    ("[adaptive]\nband_pct = 0.5", "adaptive.band_pct"),
    ("[adaptive]\nzeta2 = 0.0", "adaptive.zeta2"),
    ("[adaptive]\nzeta_range = [0.0, 0.05]", "adaptive.zeta_range[0]"),
    ("[adaptive]\nzeta_range = [0.01, 0.005]", "adaptive.zeta_range[1]"),
    ("[adaptive]\nforgetting = 0.9", "adaptive.forgetting"),
    ("[adaptive]\ntrigger_nm = 0.0", "adaptive.trigger_nm"),
    ("[adaptive]\nhold_ms = 2000.0", "adaptive.hold_ms"),
];

#[test]
fn every_invalid_value_is_rejected_naming_its_field_value_and_range() {
    for (text, field) in REJECTIONS {
        let cfg = ControllerConfig::from_toml_str(text).unwrap_or_else(|e| panic!("{text}: {e}"));
        let err = Controller::new(&cfg).expect_err(text);
        assert_eq!(err.field(), Some(*field), "{text}: {err}");
        let msg = err.to_string();
        assert!(
            msg.contains(field),
            "{text}: message {msg:?} does not name {field}"
        );
        assert!(
            msg.contains("allowed"),
            "{text}: message {msg:?} gives no range"
        );
        // validate() alone catches all but the estimator's stability.
        if !msg.contains("unstable estimator") {
            assert!(cfg.validate().is_err(), "{text}");
        }
    }
}

#[test]
fn the_decoupled_law_rejects_every_invalid_value_as_the_papers_controller_does() {
    // The same validation for both laws; the estimator's stability only matters to the
    // paper's controller (the decoupled law has no estimator).
    for (text, field) in REJECTIONS {
        if *field == "estimator.l_continuous" {
            continue;
        }
        let text = format!("mode = \"decoupled\"\n{text}");
        let cfg = ControllerConfig::from_toml_str(&text).unwrap_or_else(|e| panic!("{text}: {e}"));
        let err = DecoupledLaw::new(&cfg).expect_err(&text);
        assert_eq!(err.field(), Some(*field), "{text}: {err}");
    }
    let cfg = ControllerConfig::from_toml_str(
        "mode = \"decoupled\"\n[estimator]\nl_continuous = [0.0, 0.0, 0.0, 0.0]",
    )
    .unwrap();
    assert!(DecoupledLaw::new(&cfg).is_ok());
}

#[test]
fn the_decoupled_keys_name_their_range() {
    for (text, msg) in [
        (
            "[decoupled]\nvcm_lowpass_hz = 4000.0",
            "decoupled.vcm_lowpass_hz = 4000 is out of range (allowed: \
             vcm_crossover_hz·vcm_lead_ratio = 4920 < vcm_lowpass_hz < Nyquist 20000 Hz)",
        ),
        (
            "[decoupled]\nvcm_crossover_hz = 6000.0",
            "decoupled.vcm_crossover_hz = 6000 is out of range (allowed: \
             0 < vcm_crossover_hz < Nyquist/4 = 5000 Hz)",
        ),
        (
            "[decoupled]\npzt_limit_v = inf",
            "decoupled.pzt_limit_v = inf is not finite (allowed: > 0)",
        ),
    ] {
        let cfg = ControllerConfig::from_toml_str(text).unwrap();
        assert_eq!(cfg.validate().unwrap_err().to_string(), msg);
    }
}

#[test]
fn the_shipped_decoupled_toml_is_the_default_with_the_decoupled_mode() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("controllers/decoupled.toml");
    let cfg = ControllerConfig::load(&path).unwrap();
    assert_eq!(
        cfg,
        ControllerConfig {
            mode: Mode::Decoupled,
            ..ControllerConfig::default()
        }
    );
    assert!(DecoupledLaw::new(&cfg).is_ok());
    // The paper's controller refuses it, naming the mode.
    let e = Controller::new(&cfg).unwrap_err();
    assert_eq!(e.field(), Some("mode"));
}

#[test]
fn rejection_messages_carry_the_offending_value() {
    let cfg = ControllerConfig::from_toml_str("[timing]\ntd_s = 3e-5").unwrap();
    let msg = Controller::new(&cfg).unwrap_err().to_string();
    assert!(msg.contains("0.00003") || msg.contains("3e-5"), "{msg}");
    assert!(msg.contains("2.5e-5"), "{msg}");
    let cfg = ControllerConfig::from_toml_str("[estimator]\nl_continuous = [0.0, 0.0, 0.0, 0.0]")
        .unwrap();
    let err = Controller::new(&cfg).unwrap_err();
    assert!(
        matches!(err, ControllerConfigError::UnstableEstimator { .. }),
        "{err}"
    );
}

#[test]
fn the_boundaries_themselves_are_accepted() {
    // Td = 0 (no delay), ζ1 = 0 (zeros on the unit circle), q2 = 0, β = 0: all allowed.
    let cfg = ControllerConfig::from_toml_str(
        "[timing]\ntd_s = 0.0\n[cnf]\nq2 = 0.0\nbeta_large_per_um = 0.0\n\
         [notches]\nvcm = [{ freq_hz = 4200.0, zeta1 = 0.0, zeta2 = 0.25 }]",
    )
    .unwrap();
    assert!(Controller::new(&cfg).is_ok());
    // Holding no refused sample, a window of half a pitch, one sample on track: allowed.
    let cfg = ControllerConfig::from_toml_str(
        "[edge]\nhold_refused_samples = 0\n\
         [write_gate]\ntrack_pitch_um = 100.0\nwindow_fraction = 0.5\non_track_samples = 1",
    )
    .unwrap();
    assert!(Controller::new(&cfg).is_ok());
    let cfg = ControllerConfig::from_toml_str(
        "[edge]\nhold_refused_samples = 40\n[write_gate]\non_track_samples = 1000",
    )
    .unwrap();
    assert!(Controller::new(&cfg).is_ok());
}

#[test]
fn the_safety_keys_name_their_range_and_unknown_ones_are_refused() {
    let cfg = ControllerConfig::from_toml_str("[edge]\nhold_refused_samples = 41").unwrap();
    assert_eq!(
        cfg.validate().unwrap_err().to_string(),
        "edge.hold_refused_samples = 41 is out of range (allowed: 0..=40)"
    );
    let cfg = ControllerConfig::from_toml_str("[write_gate]\nwindow_fraction = 0.6").unwrap();
    assert_eq!(
        cfg.validate().unwrap_err().to_string(),
        "write_gate.window_fraction = 0.6 is out of range (allowed: 0 < window_fraction <= 0.5 (of the track pitch))"
    );
    for text in ["[edge]\nmax_y_um = 1.0", "[write_gate]\npitch_um = 1.0"] {
        let e = ControllerConfig::from_toml_str(text).unwrap_err();
        assert!(e.to_string().contains("unknown field"), "{text}: {e}");
    }
    let d = ControllerConfig::default();
    assert_eq!(
        (d.edge.max_abs_y_um, d.edge.hold_refused_samples),
        (50_000.0, 4)
    );
    assert_eq!(
        (
            d.write_gate.track_pitch_um,
            d.write_gate.window_fraction,
            d.write_gate.on_track_samples
        ),
        (0.25, 0.1, 5)
    );
}
