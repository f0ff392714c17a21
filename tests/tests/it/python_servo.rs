//! The Python servo example (`examples/python/pd_servo.py`, on PyPI's iceoryx2 0.10.0)
//! against plant-node in lockstep, over a run with seeks and runout: its commands equal
//! the Rust implementation of the same law (`examples/pd-law`, in process:
//! `lab::inproc::run_schedule_with`, same drive, seed and schedule) to 1e-12 V, sample by
//! sample, and so do the voltages the drive applied.
//!
//! And the Python servo shell (`examples/python/hdd_servo.py`) answers a sequence of
//! samples that takes every path of the servo's edge (stale, refused, unseen, an outage,
//! a safe state, a restart, seeks) exactly as servo-node's `ServoTask` does, replayed on
//! fake ports (`tests/python/replay_servo.py`).
//!
//! The Python is `$CONTRACT_TEST_PYTHON` (`.ci/run` points it at its venv, which has
//! iceoryx2 0.10.0 and flatbuffers), else `python3`. Under `CI=true` a Python without the
//! package fails the test; elsewhere it says `SKIPPED`.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::{explain, launch, services_exist, unique, Scratch};
use launch::scenario::{seek_requests, Scenario};
use pd_law::PdLaw;
use servo_node::law::BuildLaw;
use servo_node::task::{ServoTask, SEEK_QUEUE_CAPACITY};
use servo_node::ControllerConfig;
use wire::trace::{read_csv, write_csv};
use wire::{PlantTruth, PositionSample, SeekRequest, ServoTelemetry, FLAG_LAST, SAFE_COAST};

/// The agreement the two implementations must reach, V.
const TOLERANCE_V: f64 = 1e-12;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A Python with iceoryx2 0.10.0 and tomllib, or `None` (SKIPPED, or a failure under CI).
fn python() -> Option<String> {
    let python = std::env::var("CONTRACT_TEST_PYTHON").unwrap_or_else(|_| "python3".into());
    let probe = "import tomllib, flatbuffers\nfrom importlib.metadata import version\n\
                 assert version('iceoryx2') == '0.10.0', version('iceoryx2')\nimport iceoryx2";
    let ok = Command::new(&python)
        .args(["-c", probe])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return Some(python);
    }
    let ci = std::env::var("CI").is_ok_and(|v| v == "true" || v == "1");
    assert!(
        !ci,
        "`{python}` lacks iceoryx2 0.10.0 (or is older than Python 3.11) and CI is set: \
         .ci/run installs it in target/ci-venv (CONTRACT_TEST_PYTHON)"
    );
    eprintln!(
        "SKIPPED: `{python}` lacks iceoryx2 0.10.0 (pip install iceoryx2==0.10.0 \
         flatbuffers==25.12.19; set CONTRACT_TEST_PYTHON); under CI=true this fails"
    );
    None
}

/// A lockstep run of 0.3 s: two seeks on a quiet drive, then the runout and the sensor
/// noise from sample 5000 on, and a track-following stretch.
fn scenario(dir: &Scratch, inst: &str, python: &str) -> PathBuf {
    let pd_toml = repo().join("examples/pd-law/pd.toml");
    let servo = repo().join("examples/python/pd_servo.py");
    let text = format!(
        r#"name = "py"
instance = "{inst}"
clock = "lockstep"
seed = 7
samples = 12000
controller = {pd:?}
disturbances_from_sample = 5000
output_dir = {out:?}

[[seek]]
at_sample = 1000
yr_um = 0.5

[[seek]]
at_sample = 3000
yr_um = 2.5

[[track_following]]
from_sample = 6000
to_sample = 12000

[servo]
command = [{python:?}, {servo:?}, "--instance", "{{instance}}", "--controller", {pd:?}]
"#,
        pd = pd_toml.display().to_string(),
        out = dir.0.join("runs").display().to_string(),
        servo = servo.display().to_string(),
    );
    crate::common::scenario(dir, "py", &text)
}

#[test]
fn the_python_servo_commands_equal_the_rust_law_to_1e_12_v() {
    let Some(python) = python() else {
        return;
    };
    let _g = crate::common::serial();
    let dir = Scratch::new("py");
    let inst = unique("py");
    let path = scenario(&dir, &inst, &python);
    let run_dir = dir.path("run");
    let o = launch(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", explain(&o));
    let truth: Vec<PlantTruth> = read_csv(&run_dir.join("truth.csv")).unwrap();
    let tele: Vec<ServoTelemetry> = read_csv(&run_dir.join("telemetry.csv")).unwrap();

    let s = Scenario::load(&path).unwrap();
    let f = &s.file;
    let (rust_truth, rust_tele) = lab::inproc::run_schedule_with(
        &s.drive,
        PdLaw::build(&s.controller).unwrap(),
        &s.controller,
        f.seed,
        f.disturbances_from_sample,
        f.samples,
        &seek_requests(&s),
    )
    .unwrap();

    assert_eq!(truth.len(), 12000);
    assert_eq!(tele.len(), 12000, "the Python servo answered every sample");
    assert_eq!(rust_tele.len(), 12000);
    let mut worst = 0.0f64;
    for ((py, rs), (pt, rt)) in tele
        .iter()
        .zip(&rust_tele)
        .zip(truth.iter().zip(&rust_truth))
    {
        assert_eq!((py.seq, pt.seq), (rs.seq, rt.seq));
        assert_eq!(pt.miss, 0, "lockstep never misses (sample {})", pt.seq);
        for (what, a, b) in [
            ("u_vcm_v", py.u_vcm_v, rs.u_vcm_v),
            ("u_pzt_v", py.u_pzt_v, rs.u_pzt_v),
            ("u_vcm_applied_v", pt.u_vcm_applied_v, rt.u_vcm_applied_v),
            ("u_pzt_applied_v", pt.u_pzt_applied_v, rt.u_pzt_applied_v),
        ] {
            let d = (a - b).abs();
            assert!(
                d <= TOLERANCE_V,
                "sample {}: {what} Python {a:e} V, Rust {b:e} V: {d:e} V apart",
                py.seq
            );
            worst = worst.max(d);
        }
        assert_eq!(py.yr_um, rs.yr_um, "the reference at sample {}", py.seq);
        // The rest of the telemetry as servo-node's task fills it around the Rust law.
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + b.abs());
        assert!(
            close(py.yv_hat_um, rs.yv_hat_um) && close(py.vv_hat_um_per_s, rs.vv_hat_um_per_s),
            "sample {}: the law's estimates",
            py.seq
        );
        assert_eq!(
            (py.on_track, py.skipped_total, py.seeks_applied, py.mode),
            (rs.on_track, rs.skipped_total, rs.seeks_applied, rs.mode),
            "sample {}: the write gate and the counters",
            py.seq
        );
    }
    // The run had what it must have: both seeks, and the runout.
    let last = tele.last().unwrap();
    assert_eq!((last.seeks_applied, last.seeks_rejected), (2, 0));
    assert!(truth[6000..].iter().any(|t| t.d_um != 0.0), "runout on");
    assert!(
        tele.iter().any(|t| t.u_pzt_v != 0.0) && tele.iter().any(|t| t.u_vcm_v != 0.0),
        "both stages driven"
    );
    eprintln!("Python against Rust over 12000 samples: largest difference {worst:e} V");
    assert!(!services_exist(&inst));
}

#[test]
fn the_example_scenario_names_the_python_servo_and_the_rust_laws_file() {
    // Needs a `python3` on PATH, as the example does.
    let s = Scenario::load(&repo().join("examples/python/scenario.toml")).unwrap();
    let servo = s.servo.as_ref().expect("a [servo] table");
    assert!(
        servo.program.ends_with("python3"),
        "{}",
        servo.program.display()
    );
    let args = servo.args_for(Path::new("/r"));
    assert!(Path::new(&args[0]).is_file(), "{}", args[0]);
    assert!(args[0].ends_with("pd_servo.py"));
    assert_eq!(&args[1..3], ["--instance", s.instance.as_str()]);
    // The servo reads the controller file that the scenario names for the loop's timing.
    let pd = std::fs::canonicalize(repo().join("examples/pd-law/pd.toml")).unwrap();
    assert_eq!(std::fs::canonicalize(&args[4]).unwrap(), pd);
    assert_eq!(s.controller.user_law.len(), 6, "pd.toml's parameters");
}

/// Samples that take every path of the servo's edge: a repeat (stale), NaN and
/// out-of-range measurements (held, then silent), unseen samples (coasted over), an
/// outage longer than the coast (resynchronised), a safe state (resynchronised with a
/// velocity), a restarted plant (another run id, seq from 0), and the last sample.
fn hard_samples() -> Vec<PositionSample> {
    let y = |k: u64| {
        if k < 60 {
            0.05 * (k as f64 * 0.01).sin()
        } else {
            0.7 + 0.01 * (k as f64 * 0.3).sin()
        }
    };
    let mut v = Vec::new();
    let mut push = |seq: u64, y_meas_um: f64, run_id: u64, safe_state: u32, flags: u32| {
        v.push(PositionSample {
            seq,
            t_s: seq as f64 * 25e-6,
            y_meas_um,
            ts_ns: 25_000,
            td_ns: 10_000,
            flags,
            safe_state,
            plant_run_id: run_id,
            ..Default::default()
        })
    };
    let (a, b) = (0xA11CE, 0xB0B);
    for k in 0..100 {
        push(k, y(k), a, 0, 0);
    }
    push(99, y(99), a, 0, 0);
    for k in 100..107 {
        push(k, f64::NAN, a, 0, 0);
    }
    push(107, 1e6, a, 0, 0);
    for k in (108..120).chain(130..140).chain(200..230) {
        let safe = if (200..210).contains(&k) {
            SAFE_COAST
        } else {
            0
        };
        push(k, y(k), a, safe, 0);
    }
    for k in 0..50 {
        push(k, y(k) + 0.3, b, 0, 0);
    }
    push(50, y(50) + 0.3, b, 0, FLAG_LAST);
    v
}

fn hard_seeks() -> Vec<SeekRequest> {
    [(10, 0.5), (10, 0.7), (60, f64::NAN), (215, 1.0), (20, 0.2)]
        .iter()
        .enumerate()
        .map(|(i, &(at_seq, yr_um))| SeekRequest {
            request_id: i as u64,
            yr_um,
            at_seq,
        })
        .collect()
}

#[test]
fn the_python_shell_answers_every_edge_case_as_servo_task_does() {
    let Some(python) = python() else {
        return;
    };
    let dir = Scratch::new("py-replay");
    let (samples, seeks) = (hard_samples(), hard_seeks());
    write_csv(&dir.path("samples.csv"), &samples).unwrap();
    write_csv(&dir.path("seeks.csv"), &seeks).unwrap();
    let pd_toml = repo().join("examples/pd-law/pd.toml");
    let out = dir.path("answers.csv");
    let o = Command::new(&python)
        .arg(repo().join("tests/python/replay_servo.py"))
        .args([
            &dir.path("samples.csv"),
            &dir.path("seeks.csv"),
            &pd_toml,
            &out,
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", explain(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), samples.len());

    let cfg = ControllerConfig::load(&pd_toml).unwrap();
    let mut task = ServoTask::with_law(PdLaw::build(&cfg).unwrap(), &cfg, SEEK_QUEUE_CAPACITY);
    for r in &seeks {
        task.request_seek(r);
    }
    let (mut held, mut on_track) = (0, 0);
    for (i, (s, row)) in samples.iter().zip(&rows).enumerate() {
        let step = task
            .is_new_sample(s)
            .then(|| task.on_sample(s, 0, || 0).unwrap())
            .filter(|st| st.sends());
        let sent = row[1] == "1";
        assert_eq!(sent, step.is_some(), "row {i} (seq {}): sent", s.seq);
        let Some(st) = step else {
            continue;
        };
        let (c, t) = (st.command, st.telemetry);
        let f = |k: usize| row[k].parse::<f64>().unwrap();
        let n = |k: usize| row[k].parse::<u64>().unwrap();
        let want = [
            (c.seq as f64, n(2) as f64, "seq"),
            (c.u_vcm_v, f(3), "u_vcm_v"),
            (c.u_pzt_v, f(4), "u_pzt_v"),
            (f64::from(c.flags), n(5) as f64, "flags"),
            (c.skipped_total as f64, n(6) as f64, "skipped_total"),
            (t.yr_um, f(7), "yr_um"),
            (t.y_meas_um, f(8), "y_meas_um"),
            (t.seeks_applied as f64, n(9) as f64, "seeks_applied"),
            (t.seeks_rejected as f64, n(10) as f64, "seeks_rejected"),
            (
                t.samples_refused_total as f64,
                n(11) as f64,
                "samples_refused_total",
            ),
            (
                t.plant_restarts_total as f64,
                n(12) as f64,
                "plant_restarts_total",
            ),
            (f64::from(t.on_track), n(13) as f64, "on_track"),
        ];
        for (rust, py, what) in want {
            assert_eq!(
                rust.to_bits(),
                py.to_bits(),
                "row {i} (seq {}): {what}: Rust {rust}, Python {py}",
                s.seq
            );
        }
        held += u32::from(st.answer == servo_node::task::Answer::Held);
        on_track += t.on_track;
    }
    // The sequence took every path it is meant to.
    let c = task.counts();
    assert_eq!(
        (held, c.refused, c.refused_silent),
        (4, 8, 4),
        "held, refused, silent"
    );
    assert_eq!(c.plant_restarts, 1);
    assert!(
        c.resyncs >= 10,
        "the outage and every safe-state sample: {}",
        c.resyncs
    );
    assert!(c.skipped > 60, "the unseen samples: {}", c.skipped);
    assert_eq!((c.seeks_applied, c.seeks_rejected), (4, 1));
    assert!(on_track > 0, "the write gate opened");
}
