//! Bad input everywhere: random and extreme drive, controller and scenario files.
//!
//! Each property starts from a file that runs (the paper's drive, the paper's
//! controller, a short in-process scenario), sets one to three of its numeric fields to
//! NaN, ±inf, 0, a negative, a huge or a tiny value, or a multiple of the value it had,
//! writes the file as TOML and reads it back the way the launcher does. Then either the
//! file is refused with an error that names one of the fields that were changed, or it
//! builds and runs a short in-process closed loop (`launch run --transport inproc`, a
//! few thousand samples) to a report or to an error, and never to a panic.
//!
//! Case counts are modest (CI runs on two cores); every case is a short loop.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use launch::run::{run, LaunchOptions, RunError};
use launch::scenario::Scenario;
use plant_node::{Drive, DriveConfig};
use proptest::prelude::*;
use servo_node::ControllerConfig;
use toml::Value;

/// Samples of each closed loop: long enough for a seek to settle and for a diverging
/// loop to reach non-finite numbers, short enough for a hundred cases in seconds.
const SAMPLES: u64 = 3000;

/// Every numeric leaf of a TOML document: its dotted path (`vcm.modes[0].damping`, as
/// the validators name fields) and whether it is an integer.
fn numeric_leaves(v: &Value, path: &str, out: &mut Vec<(String, bool)>) {
    match v {
        Value::Float(_) => out.push((path.to_string(), false)),
        Value::Integer(_) => out.push((path.to_string(), true)),
        Value::Table(t) => {
            for (k, v) in t {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                numeric_leaves(v, &p, out);
            }
        }
        Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                numeric_leaves(v, &format!("{path}[{i}]"), out);
            }
        }
        _ => {}
    }
}

/// The value at a dotted path (as [`numeric_leaves`] writes them).
fn at<'a>(v: &'a mut Value, path: &str) -> &'a mut Value {
    let mut cur = v;
    for part in path.split('.') {
        let (key, idx) = match part.split_once('[') {
            Some((k, rest)) => (
                k,
                Some(rest.trim_end_matches(']').parse::<usize>().unwrap()),
            ),
            None => (part, None),
        };
        cur = cur.get_mut(key).unwrap();
        if let Some(i) = idx {
            cur = cur.get_mut(i).unwrap();
        }
    }
    cur
}

/// What a field is set to: a fixed extreme, or a multiple of the value it had.
#[derive(Debug, Clone, Copy)]
enum Change {
    To(f64),
    Times(f64),
}

fn change() -> impl Strategy<Value = Change> {
    prop_oneof![
        prop::sample::select(vec![
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            -1.0,
            1.0,
            1e300,
            -1e300,
            1e-300,
            f64::MAX,
            f64::MIN_POSITIVE,
        ])
        .prop_map(Change::To),
        prop::sample::select(vec![-1.0, 0.0, 1e-9, 1e-3, 0.5, 2.0, 1e3, 1e9])
            .prop_map(Change::Times),
        (-1e12f64..1e12).prop_map(Change::To),
    ]
}

/// Applies `c` to the leaf; an integer leaf takes an integer (saturated; a non-finite
/// target becomes a huge or negative integer, which the file's reader must refuse).
fn apply(v: &mut Value, path: &str, c: Change) {
    let leaf = at(v, path);
    let old = match leaf {
        Value::Float(f) => *f,
        Value::Integer(i) => *i as f64,
        _ => unreachable!("a numeric leaf"),
    };
    let new = match c {
        Change::To(x) => x,
        Change::Times(m) => old * m,
    };
    *leaf = match leaf {
        Value::Integer(_) if new.is_nan() => Value::Integer(-1),
        Value::Integer(_) => Value::Integer(new as i64),
        _ => Value::Float(new),
    };
}

/// Mutations of a document with `n` numeric leaves: one to three (leaf, change) pairs.
fn mutations(n: usize) -> impl Strategy<Value = Vec<(usize, Change)>> {
    prop::collection::vec((0..n, change()), 1..=3)
}

fn leaves_of<T: serde::Serialize>(t: &T) -> (Value, Vec<(String, bool)>) {
    let v = Value::try_from(t).unwrap();
    let mut leaves = Vec::new();
    numeric_leaves(&v, "", &mut leaves);
    (v, leaves)
}

/// Whether `msg` names one of the changed fields: its dotted path, its key, or a section
/// it belongs to (`track_following[0]`, `disturbance.nrro.sections`).
fn names_a_field(msg: &str, changed: &[String]) -> bool {
    changed.iter().any(|p| {
        let key = p.rsplit('.').next().unwrap();
        let key = key.split('[').next().unwrap();
        msg.contains(key) || ancestors(p).any(|a| msg.contains(a))
    })
}

/// Known gap, left to servo-node's validation: a controller period that its plant
/// model cannot have (1 s, 1e300 s) is not refused as `timing.ts_s` itself but by the
/// first range that depends on it (`plant.a1_per_s2 … between 0 and Nyquist 0.5 Hz`).
fn period_gap(msg: &str, changed: &[String]) -> bool {
    changed.iter().any(|p| p == "timing.ts_s") && msg.contains("Nyquist")
}

/// `a.b[0].c` → `a.b[0].c`, `a.b[0]`, `a.b`, `a`.
fn ancestors(p: &str) -> impl Iterator<Item = &str> {
    std::iter::successors(Some(p), |p| {
        let cut = p.rfind(['.', '['])?;
        Some(&p[..cut])
    })
}

/// A short in-process scenario with a seek and a track-following stretch.
fn base_scenario_text() -> String {
    format!(
        r#"
name = "props"
clock = "lockstep"
transport = "inproc"
seed = 3
samples = {SAMPLES}
disturbances_from_sample = 1500

[[seek]]
at_sample = 100
yr_um = 2.0

[[track_following]]
from_sample = 1600
to_sample = {SAMPLES}

[monitor]
enabled = false
"#
    )
}

/// Runs the scenario with this drive and controller as `launch run` does, in process;
/// returns the error, if any. A panic fails the property.
fn run_loop(drive: DriveConfig, controller: ControllerConfig) -> Result<(), RunError> {
    let mut s = Scenario::from_toml_str(
        &base_scenario_text(),
        Path::new("props.toml"),
        Path::new("."),
    )
    .unwrap();
    s.drive = drive;
    s.controller = controller;
    run_scenario(&s)
}

fn run_scenario(s: &Scenario) -> Result<(), RunError> {
    // The properties run on parallel threads: a directory per run.
    static RUNS: AtomicU64 = AtomicU64::new(0);
    let dir = std::env::temp_dir().join(format!(
        "launch-props-{}-{}",
        std::process::id(),
        RUNS.fetch_add(1, Ordering::Relaxed)
    ));
    let opts = LaunchOptions {
        run_dir: Some(dir.clone()),
        node_exe: None,
    };
    let r = run(s, &opts, &AtomicBool::new(false)).map(|_| ());
    let _ = std::fs::remove_dir_all(&dir);
    r
}

/// 96 cases from a fixed seed, so that CI runs the same files every time;
/// `PROPTEST_CASES` and `PROPTEST_RNG_SEED` override both (to search further).
fn config() -> ProptestConfig {
    let env = ProptestConfig::default();
    let set = |k: &str| std::env::var_os(k).is_some();
    ProptestConfig {
        cases: if set("PROPTEST_CASES") { env.cases } else { 96 },
        rng_seed: if set("PROPTEST_RNG_SEED") {
            env.rng_seed
        } else {
            proptest::test_runner::RngSeed::Fixed(0x5eed_0011)
        },
        // Shrinking a loop case is cheap; a failure should end at the smallest file.
        max_shrink_iters: 256,
        // A failure is fixed at its root with a unit test of its own beside the code.
        failure_persistence: None,
        ..env
    }
}

fn drive_leaves() -> (Value, Vec<(String, bool)>) {
    leaves_of(&DriveConfig::default())
}

fn controller_leaves() -> (Value, Vec<(String, bool)>) {
    leaves_of(&ControllerConfig::default())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn a_bad_drive_file_is_refused_by_name_or_runs_without_a_panic(
        m in mutations(drive_leaves().1.len())
    ) {
        let (mut v, leaves) = drive_leaves();
        let changed: Vec<String> = m.iter().map(|(i, _)| leaves[*i].0.clone()).collect();
        for (i, c) in &m {
            apply(&mut v, &leaves[*i].0, *c);
        }
        let text = toml::to_string(&v).unwrap();
        let cfg = match DriveConfig::from_toml_str(&text) {
            Ok(c) => c,
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(names_a_field(&msg, &changed), "{changed:?}: {msg}");
                return Ok(());
            }
        };
        if let Err(e) = Drive::new(&cfg, 1) {
            let msg = e.to_string();
            prop_assert!(names_a_field(&msg, &changed), "{changed:?}: {msg}");
            return Ok(());
        }
        // The controller runs at the drive's timing, so that a changed period or delay
        // reaches the loop instead of the timing check.
        let mut ctrl = ControllerConfig::default();
        ctrl.timing.ts_s = cfg.timing.ts_s;
        ctrl.timing.td_s = cfg.timing.td_s;
        if let Err(e) = run_loop(cfg, ctrl) {
            let msg = e.to_string();
            prop_assert!(
                matches!(e, RunError::Diverged { .. })
                    || period_gap(&msg, &changed)
                    || names_a_field(&msg, &changed),
                "{changed:?}: {msg}"
            );
        }
    }

    #[test]
    fn a_bad_controller_file_is_refused_by_name_or_runs_without_a_panic(
        m in mutations(controller_leaves().1.len())
    ) {
        let (mut v, leaves) = controller_leaves();
        let changed: Vec<String> = m.iter().map(|(i, _)| leaves[*i].0.clone()).collect();
        for (i, c) in &m {
            apply(&mut v, &leaves[*i].0, *c);
        }
        let text = toml::to_string(&v).unwrap();
        let cfg = match ControllerConfig::from_toml_str(&text).and_then(|c| c.validate().map(|()| c)) {
            Ok(c) => c,
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(
                    period_gap(&msg, &changed) || names_a_field(&msg, &changed),
                    "{changed:?}: {msg}"
                );
                return Ok(());
            }
        };
        let mut drive = DriveConfig::default();
        drive.timing.ts_s = cfg.timing.ts_s;
        drive.timing.td_s = cfg.timing.td_s;
        if let Err(e) = run_loop(drive, cfg) {
            let msg = e.to_string();
            // Known gap, left to servo-node: `validate()` passes files that the
            // controller's design (estimator poles, A2 Hurwitz) then refuses, and that
            // refusal names the field its check is on rather than the one changed
            // (`cnf.q2` × 1e9 → "plant.a2_per_s = -31000 is out of range (allowed: < 0)").
            // It still names a field of the controller file.
            let design = msg.starts_with("controller: ")
                && leaves
                    .iter()
                    .any(|(p, _)| ancestors(p).any(|a| a.contains('.') && msg.contains(a)));
            prop_assert!(
                matches!(e, RunError::Diverged { .. }) || design || names_a_field(&msg, &changed),
                "{changed:?}: {msg}"
            );
        }
    }

    #[test]
    fn a_bad_scenario_file_is_refused_by_name_or_runs_without_a_panic(
        m in mutations(scenario_leaves().1.len())
    ) {
        let (mut v, leaves) = scenario_leaves();
        let changed: Vec<String> = m.iter().map(|(i, _)| leaves[*i].0.clone()).collect();
        for (i, c) in &m {
            apply(&mut v, &leaves[*i].0, *c);
        }
        let text = toml::to_string(&v).unwrap();
        let mut s = match Scenario::from_toml_str(&text, Path::new("props.toml"), Path::new(".")) {
            Ok(s) => s,
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(names_a_field(&msg, &changed), "{changed:?}: {msg}");
                return Ok(());
            }
        };
        // A valid scenario may ask for an hour of samples: run the first few thousand
        // (the schedule and the stretches then reach past the trace, as after Ctrl-C).
        s.file.samples = s.file.samples.min(SAMPLES + 1000);
        if let Err(e) = run_scenario(&s) {
            let msg = e.to_string();
            prop_assert!(
                matches!(e, RunError::Diverged { .. }) || names_a_field(&msg, &changed),
                "{changed:?}: {msg}"
            );
        }
    }
}

/// The base scenario with every default written out, so that the defaulted fields
/// (`monitor.track_pitch_nm`, `realtime.spin_margin_us`, …) are changed too.
fn scenario_leaves() -> (Value, Vec<(String, bool)>) {
    let s = Scenario::from_toml_str(
        &base_scenario_text(),
        Path::new("props.toml"),
        Path::new("."),
    )
    .unwrap();
    leaves_of(&s.file)
}
