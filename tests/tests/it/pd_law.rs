//! A law of your own, end to end: the pd-law example (`examples/pd-law`) run by its one
//! executable in process and in lockstep over iceoryx2, against the same law called in
//! this process, to the bit.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common::*;
use launch::scenario::Scenario;
use pd_law::PdLaw;
use servo_node::law::BuildLaw;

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
