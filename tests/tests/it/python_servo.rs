//! The Python servo example (`examples/python/pd_servo.py`, on PyPI's iceoryx2 0.10.0)
//! against plant-node in lockstep, over a run with seeks and runout: its commands equal
//! the Rust implementation of the same law (`examples/pd-law`, in process:
//! `lab::inproc::run_schedule_with`, same drive, seed and schedule) to 1e-12 V, sample by
//! sample, and so do the voltages the drive applied.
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
use wire::trace::read_csv;
use wire::{PlantTruth, ServoTelemetry};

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
