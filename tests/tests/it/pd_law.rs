//! A law of your own, end to end: the pd-law example (`examples/pd-law`) run by its one
//! executable in process and in lockstep over iceoryx2, against the same law called in
//! this process, to the bit; and its `sweep` and `paper`, against the same seek run
//! here by the one protocol (`lab::seek::run_seek_with`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common::*;
use lab::seek::{run_seek_with, SeekProtocol};
use lab::sweep::run::s_to_ms;
use launch::scenario::Scenario;
use pd_law::PdLaw;
use plant_node::DriveConfig;
use servo_node::law::BuildLaw;
use servo_node::ControllerConfig;

fn pd_exe() -> &'static str {
    env!("CARGO_BIN_EXE_hil-pd-law")
}

fn pd(args: &[&str]) -> Output {
    Command::new(pd_exe())
        .args(args)
        .output()
        .expect("hil-pd-law starts")
}

/// The example's own scenario, shortened to `samples` (its seeks kept: they all come
/// before 0.5 s), on instance `inst`, with its controller file beside it.
fn short_scenario(dir: &Scratch, inst: &str, samples: u64) -> PathBuf {
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pd-law");
    let text = std::fs::read_to_string(example.join("scenario.toml"))
        .unwrap()
        .replace(
            "samples = 120000",
            &format!("samples = {samples}\ninstance = \"{inst}\""),
        )
        .replace(
            "disturbances_from_sample = 40000",
            "disturbances_from_sample = 18000",
        )
        .replace("from_sample = 48000", "from_sample = 19000")
        .replace("to_sample = 120000", &format!("to_sample = {samples}"))
        .replace("enabled = true ", "enabled = false ");
    std::fs::copy(example.join("pd.toml"), dir.path("pd.toml")).unwrap();
    scenario(dir, "scenario", &text)
}

/// The same scenario run in this process with the law built here: what both runs of
/// the executable must equal.
fn in_this_process(file: &Path) -> (Vec<wire::PlantTruth>, Vec<wire::ServoTelemetry>) {
    let s = Scenario::load(file).unwrap();
    let law = PdLaw::build(&s.controller).unwrap();
    let seeks = launch::scenario::seek_requests(&s);
    let f = &s.file;
    lab::inproc::run_schedule_with(
        &s.drive,
        law,
        &s.controller,
        f.seed,
        f.disturbances_from_sample,
        f.samples,
        &seeks,
    )
    .unwrap()
}

#[test]
fn the_pd_law_example_runs_in_process_and_in_lockstep_to_the_bit() {
    let _serial = serial();
    let dir = Scratch::new("pd");
    let inst = unique("pd");
    let file = short_scenario(&dir, &inst, 24_000);
    let expected = in_this_process(&file);

    let inp = dir.path("inproc");
    let o = pd(&[
        "run",
        file.to_str().unwrap(),
        "--transport",
        "inproc",
        "--out",
        inp.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", explain(&o));
    assert_same_run(&traces(&inp), &expected);

    let ipc = dir.path("lockstep");
    let o = pd(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        ipc.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", explain(&o));
    let run = traces(&ipc);
    assert_eq!(run.0.len(), 24_000);
    assert_same_run(&run, &expected);
    assert!(
        run.1.iter().all(|t| t.mode == wire::MODE_USER),
        "the servo ran the user's law"
    );
    assert!(!services_exist(&inst));

    // The report names the law, and every seek of Table I's lengths settles: 0.5, 2, 5
    // and 10 µm within 1.3 ms (measured 1.250–1.275 ms on the default drive).
    let r = report(&ipc);
    assert_eq!(r["mode"], "pd-law");
    assert_eq!(report(&inp)["seeks"], r["seeks"]);
    let seeks = r["seeks"].as_array().unwrap();
    assert_eq!(seeks.len(), 4);
    for s in seeks {
        let ms = s["settling_time_ms"].as_f64().unwrap_or(f64::INFINITY);
        assert!(ms > 0.5 && ms <= 1.3, "{s}");
    }
}

#[test]
fn a_misspelt_parameter_of_the_law_is_refused_before_anything_starts() {
    let _serial = serial();
    let dir = Scratch::new("pd-bad");
    let inst = unique("pdbad");
    let file = short_scenario(&dir, &inst, 20_000);
    let ctl = std::fs::read_to_string(dir.path("pd.toml")).unwrap();
    std::fs::write(
        dir.path("pd.toml"),
        ctl.replace("kp_pzt_v_per_um", "kp_pzt"),
    )
    .unwrap();
    let out = dir.path("run");
    let o = pd(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success(), "{}", explain(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("user_law.kp_pzt is not a parameter of pd-law (allowed: kp_v_per_um"),
        "{err}"
    );
    assert!(!out.exists(), "nothing was started: no run directory");
    assert!(!services_exist(&inst));
}

/// The example's controller file, as the executable loads it.
fn pd_controller() -> (PathBuf, ControllerConfig) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pd-law/pd.toml");
    let cfg = ControllerConfig::load(&p).unwrap();
    (p, cfg)
}

/// Settling into ±5 %, ms, of the PD law's seek of `length_um` on the default drive
/// (seed 1) by `protocol`, run in this process.
fn pd_settling_ms(cfg: &ControllerConfig, length_um: f64, protocol: &SeekProtocol) -> Option<f64> {
    let run = run_seek_with::<PdLaw>(&DriveConfig::default(), cfg, 1, length_um, protocol).unwrap();
    run.metrics.settling_time_s.map(s_to_ms)
}

#[test]
fn the_pd_law_example_sweeps_with_its_own_law() {
    let dir = Scratch::new("pd-sweep");
    let (ctl, cfg) = pd_controller();
    let out = dir.path("sweep");
    let o = pd(&[
        "sweep",
        "--lengths-um",
        "0.5,2,5",
        "--table1",
        "false",
        "--directions",
        "forward",
        "--mode",
        "proposed",
        "--controller",
        ctl.to_str().unwrap(),
        "--jobs",
        "1",
        "--no-progress",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", explain(&o));
    let (manifest, rows) = lab::sweep::shard::read_dir(&out).unwrap();
    assert_eq!(rows.len(), 3);
    let protocol = SeekProtocol {
        pre_seek_samples: manifest.grid.pre_seek_samples,
        record_samples: manifest.grid.record_samples,
        disturbances: false,
    };
    for r in &rows {
        assert_eq!(r.controller, PdLaw::label(&cfg), "the rows name the law");
        let direct = pd_settling_ms(&cfg, r.length_um, &protocol);
        assert!(direct.is_some(), "{} µm settles", r.length_um);
        assert_eq!(r.settling_5pct_ms, direct, "{} µm", r.length_um);
    }
    // The PD law, not the paper's proposed control (0.175–0.525 ms on these lengths).
    assert!(
        rows.iter().all(|r| r.settling_5pct_ms.unwrap() > 1.0),
        "{rows:?}"
    );
}

#[test]
fn the_pd_law_examples_paper_adds_its_table1_row() {
    let (ctl, cfg) = pd_controller();
    let o = pd(&["paper", "--json", "--controller", ctl.to_str().unwrap()]);
    assert!(o.status.success(), "{}", explain(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let u = &r["user_law"];
    assert_eq!(u["label"], PdLaw::label(&cfg).as_str());
    let seek = u["seek"].as_array().unwrap();
    let lengths: Vec<f64> = seek
        .iter()
        .map(|s| s["length_um"].as_f64().unwrap())
        .collect();
    assert_eq!(lengths, lab::paper::TABLE1_LENGTHS_UM);
    let two = seek.iter().find(|s| s["length_um"] == 2.0).unwrap();
    let direct = pd_settling_ms(&cfg, 2.0, &SeekProtocol::default()).unwrap();
    assert_eq!(two["settling_ms"].as_f64(), Some(direct), "{two}");
    // Its track following: 167.1 nm by the paper's protocol (2 s from yr = 0; the
    // example's README gives 166.9 nm for its scenario's run), within 5 nm.
    let pes = u["pes_3sigma_nm"].as_f64().unwrap();
    assert!((pes - 167.1).abs() < 5.0, "{pes}");
    // The paper's own rows are still there, and still the built-in laws'.
    assert_eq!(r["seek"].as_array().unwrap().len(), 6);
    assert_eq!(
        r["seek"][1]["proposed_ms"].as_f64(),
        Some(0.3),
        "as `launch paper`"
    );
    assert!(r["decoupled"]["seek"].is_array());
}
