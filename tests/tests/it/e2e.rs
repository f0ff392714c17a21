//! The hardware-in-the-loop setup end to end: real node processes over iceoryx2.

use std::path::Path;
use std::time::Duration;

use crate::common::*;
use launch::run::run_inproc;
use launch::scenario::Scenario;
use loop_ipc::services::{create_node, open_pubsub};
use node_runtime::procs::scan::of_instance;
use test_support::next::{CommandNext, PositionSampleNext};
use wire::Instance;

fn lockstep_text(instance: &str, seed: u64, samples: u64) -> String {
    format!(
        r#"
name = "lockstep-test"
instance = "{instance}"
clock = "lockstep"
transport = "ipc"
seed = {seed}
samples = {samples}
disturbances_from_sample = 3000

[[seek]]
at_sample = 200
yr_um = 2.0

[[seek]]
at_sample = 1600
yr_um = 1.5

[[track_following]]
from_sample = 4000
to_sample = {samples}
"#
    )
}

/// The in-process traces of the same scenario.
fn inproc(path: &Path) -> (Vec<wire::PlantTruth>, Vec<wire::ServoTelemetry>) {
    let s = Scenario::load(path).unwrap();
    run_inproc(&s).unwrap()
}

#[test]
fn lockstep_over_ipc_is_bit_identical_to_the_in_process_runner() {
    let _serial = serial();
    let dir = Scratch::new("lockstep");
    let inst = unique("ls");
    let file = scenario(&dir, "s", &lockstep_text(&inst, 5, 8000));
    let out = dir.path("run");
    let o = launch(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", explain(&o));
    let ipc = traces(&out);
    assert_eq!(ipc.0.len(), 8000);
    assert_same_run(&ipc, &inproc(&file));

    // The reports agree to the sample, and the in-process transport of the same file
    // says the same.
    let inp = dir.path("inproc");
    let o = launch(&[
        "run",
        file.to_str().unwrap(),
        "--transport",
        "inproc",
        "--out",
        inp.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", explain(&o));
    // Every column but the wall-clock stamps, the counters included: the two runners
    // call the same tasks (the servo's count of applied seeks was once 0 in process).
    let written = traces(&inp);
    assert_same_run(&ipc, &written);
    let last = ipc.1.last().unwrap();
    assert_eq!((last.seeks_applied, last.seeks_rejected), (2, 0));
    assert_eq!(written.1.last().unwrap().seeks_applied, 2);
    let (a, b) = (report(&out), report(&inp));
    assert_eq!(a["seeks"], b["seeks"]);
    assert_eq!(a["track_following"], b["track_following"]);
    let settled = a["seeks"][0]["settling_time_ms"]
        .as_f64()
        .expect("the 2 µm seek settles");
    assert!(settled > 0.1 && settled < 1.0, "{settled} ms");
    assert!(!services_exist(&inst));
}

#[test]
fn two_instances_run_side_by_side_without_cross_talk() {
    let _serial = serial();
    let dir = Scratch::new("pair");
    let (ia, ib) = (unique("a"), unique("b"));
    let fa = scenario(&dir, "a", &lockstep_text(&ia, 11, 6000));
    let fb = scenario(&dir, "b", &lockstep_text(&ib, 12, 6000));
    let (oa, ob) = (dir.path("ra"), dir.path("rb"));
    let run = |name: &str, f: &Path, o: &Path| {
        spawn(
            &dir,
            name,
            &["run", f.to_str().unwrap(), "--out", o.to_str().unwrap()],
        )
    };
    let (mut ca, mut cb) = (run("a", &fa, &oa), run("b", &fb, &ob));
    assert!(wait_for(&mut ca).success(), "{}", explain_child(&ca));
    assert!(wait_for(&mut cb).success(), "{}", explain_child(&cb));
    // Each run is exactly its own in-process run: a sample or command of the other
    // instance anywhere would break bit identity.
    let (ta, tb) = (traces(&oa), traces(&ob));
    assert_same_run(&ta, &inproc(&fa));
    assert_same_run(&tb, &inproc(&fb));
    assert_ne!(
        ta.0[5000].d_um, tb.0[5000].d_um,
        "different seeds, different runout"
    );
    assert!(!services_exist(&ia) && !services_exist(&ib));
}

#[test]
fn a_one_second_real_time_run_accounts_for_every_tick() {
    let _serial = serial();
    let dir = Scratch::new("rt");
    let inst = unique("rt");
    let text = format!(
        r#"
name = "rt-test"
instance = "{inst}"
clock = "realtime"
samples = 40000

[[seek]]
at_sample = 2000
yr_um = 1.0

[realtime]
lock_memory = false
"#
    );
    let file = scenario(&dir, "rt", &text);
    let out = dir.path("run");
    let o = launch(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    if lost_the_head(&o) {
        // A host busy enough to starve the loop for long stretches (a second build on
        // both cores of this VM) can let the arm coast into a crash stop: the launcher
        // says so with exit 16 and no report. What any host gives still holds: the
        // plant accounted for every tick, counted the impacts, and nothing is left.
        let plant = json_file(&out.join("plant.json"));
        let n = |k: &str| plant[k].as_u64().unwrap();
        assert_eq!(n("ticks"), n("answered") + n("missed"), "{plant}");
        assert!(n("crash_stops") > 0, "{plant}");
        assert!(!services_exist(&inst));
        eprintln!(
            "the host starved the loop into a crash stop: {}",
            explain(&o)
        );
        return;
    }
    assert!(o.status.success(), "{}", explain(&o));
    let r = report(&out);
    // The text report says the same as the JSON on stdout.
    let printed: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(printed["timing"], r["timing"]);
    let plant = json_file(&out.join("plant.json"));
    every_tick_is_answered_or_missed_in_the_report_and_the_plants_summary(&r["timing"], &plant);
    the_host_was_sampled_through_the_run_and_each_outage_has_a_cause(&out, &r["timing"]);
    the_report_and_both_nodes_embed_the_quick_doctors_verdict(&out, &r, &plant);
    assert!(!services_exist(&inst));
}

/// A JSON file of a run directory.
fn json_file(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// One second of ticks (`t`, the report's timing): each answered or missed, the round
/// trip's percentiles ordered and from the answered ticks, the plant's own summary
/// agreeing with the trace.
fn every_tick_is_answered_or_missed_in_the_report_and_the_plants_summary(
    t: &serde_json::Value,
    plant: &serde_json::Value,
) {
    let ticks = t["ticks"].as_u64().unwrap();
    assert!((39_999..=40_001).contains(&ticks), "{ticks} ticks");
    assert_eq!(
        t["answered"].as_u64().unwrap() + t["missed"].as_u64().unwrap(),
        ticks
    );
    // The percentiles are ordered and come from the answered ticks.
    let rt = &t["round_trip"];
    assert_eq!(
        rt["count"].as_u64().unwrap(),
        t["answered"].as_u64().unwrap()
    );
    let p = |k: &str| rt[k].as_u64().unwrap();
    assert!(
        p("p50_ns") <= p("p99_ns") && p("p99_ns") <= p("p999_ns") && p("p999_ns") <= p("max_ns")
    );
    // The plant's own summary agrees with the trace.
    assert_eq!(plant["ticks"].as_u64().unwrap(), ticks);
    assert_eq!(
        plant["missed"].as_u64().unwrap(),
        t["missed"].as_u64().unwrap()
    );
}

/// The launcher sampled the host through the run (`host.csv` of `out`), every outage
/// of the timing `t` says which side was late and why, and each node was on a CPU for
/// some of the run and never for more than it.
fn the_host_was_sampled_through_the_run_and_each_outage_has_a_cause(
    out: &Path,
    t: &serde_json::Value,
) {
    // Every 5 ms, as its SCHED_BATCH wake-ups allow, the nodes' counters only growing.
    let host: Vec<node_runtime::host::sched::HostSample> =
        wire::trace::read_csv(&out.join("host.csv")).unwrap();
    assert!(host.len() >= 20, "{} host samples over 1 s", host.len());
    for w in host.windows(2) {
        assert!(w[1].t_ns > w[0].t_ns);
        assert!(w[1].servo_on_cpu_ns >= w[0].servo_on_cpu_ns || w[1].servo_on_cpu_ns == 0);
    }
    assert!(host
        .iter()
        .any(|h| h.servo_on_cpu_ns > 0 && h.plant_on_cpu_ns > 0));
    // Every outage says which side was late; those inside the samples, one of the three
    // causes (a run delay is counted when the wait ends, so it may exceed the window).
    for o in t["outages"].as_array().unwrap() {
        assert!(o["late_side"].is_string(), "{o}");
        if let Some(h) = o.get("host").filter(|h| !h.is_null()) {
            let cause = h["cause"].as_str().unwrap();
            assert!(
                ["preempted", "slept", "not_scheduled"].contains(&cause),
                "{h}"
            );
            assert!(h["window_ms"].as_f64().unwrap() > 0.0, "{h}");
        }
    }
    // Over the run, each node was on a CPU for some of the sampled span and never for
    // more than it (to the kernel's lag of a scheduler tick at each end, 2 × 4 ms).
    let run = &t["host"];
    let wall = run["wall_ms"].as_f64().unwrap();
    assert!(wall > 500.0, "{run}");
    for node in ["plant", "servo"] {
        let on_cpu = run[node]["on_cpu_ms"].as_f64().unwrap();
        assert!(on_cpu > 0.0 && on_cpu <= wall + 8.0, "{node}: {run}");
    }
}

/// The launcher's quick doctor ran first; both nodes embed its verdict, and so does the
/// report `r` (whatever the verdict on this noisy host).
fn the_report_and_both_nodes_embed_the_quick_doctors_verdict(
    out: &Path,
    r: &serde_json::Value,
    plant: &serde_json::Value,
) {
    let doctor = json_file(&out.join("doctor.json"));
    assert_eq!(doctor["scope"], "quick");
    let servo = json_file(&out.join("servo.json"));
    for embedded in [&r["doctor"], &plant["doctor"], &servo["doctor"]] {
        assert_eq!(embedded["verdict"], doctor["verdict"], "{embedded}");
        assert_eq!(embedded["reasons"], doctor["reasons"], "{embedded}");
        assert_eq!(embedded["scope"], "quick");
    }
}

#[test]
fn bench_json_has_the_keys_scripts_rely_on_and_no_ratio_from_an_invalid_baseline() {
    let _serial = serial();
    let o = launch(&[
        "bench",
        "--json",
        "--seconds",
        "0.3",
        "--pingpong-seconds",
        "0.3",
        "--monitor-pairs",
        "1",
        "--monitor-seconds",
        "0.3",
    ]);
    // A host that starves the loop may coast a bench run's arm into a crash stop: the
    // bench still works, ends 0 and reports that run as invalid, with the reason.
    assert!(o.status.success(), "{}", explain(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let at = |path: &str| path.split('.').fold(&r, |v, k| &v[k]).clone();
    assert_eq!(at("controller"), "adaptive", "the default scenario's");
    let reasons = at("invalid_reasons").to_string();
    let ours_trusted = !at("loop").is_null();
    assert!(
        ours_trusted
            || reasons.contains("our loop's run cannot be trusted: the loop lost the head"),
        "{r}"
    );
    let cost_trusted = !at("monitor_cost.miss_pct_with").is_null();
    assert!(
        cost_trusted
            || at("monitor_cost.invalid_reasons")
                .to_string()
                .contains("lost the head"),
        "{r}"
    );
    let mut pcts = vec!["floor.late_pct", "floor.late_period_pct"];
    if ours_trusted {
        pcts.push("loop.miss_pct");
    }
    if cost_trusted {
        pcts.push("monitor_cost.miss_pct_with");
    }
    for k in pcts {
        let v = at(k).as_f64().unwrap_or_else(|| panic!("{k}: {r}"));
        assert!((0.0..=100.0).contains(&v), "{k} = {v}");
    }
    let (sent, answered) = (
        at("pingpong.sent").as_u64().unwrap(),
        at("pingpong.answered").as_u64().unwrap(),
    );
    assert!(sent > 0 && answered <= sent, "{sent} {answered}");
    let mut tails = vec!["pingpong.round_trip_ns"];
    if ours_trusted {
        tails.push("loop.round_trip_ns");
    }
    for k in tails {
        let (p50, p99) = (at(&format!("{k}.p50")), at(&format!("{k}.p99")));
        assert!(p50.as_u64().unwrap() <= p99.as_u64().unwrap(), "{k}");
    }
    // Ratios only from trusted baselines; an untrusted one says why.
    if at("valid").as_bool().unwrap() {
        assert!(at("ratios.p50").as_f64().unwrap() > 0.0);
        assert!(at("ratios.p99").as_f64().unwrap() > 0.0);
        assert!(at("invalid_reasons").as_array().unwrap().is_empty());
    } else {
        assert!(at("ratios").is_null(), "{r}");
        assert!(!at("invalid_reasons").as_array().unwrap().is_empty());
    }
}

#[test]
fn a_plant_and_a_servo_of_different_contract_versions_refuse_each_other() {
    let _serial = serial();
    // A next-version (v4) plant is up; the (v3) servo-node must refuse it, naming both versions.
    let inst = unique("v");
    {
        let i = Instance::new(&inst).unwrap();
        let node = create_node("v2-plant", &i).unwrap();
        let _samples = open_pubsub::<PositionSampleNext>(&node, &i).unwrap();
        let o = launch(&[
            "servo-node",
            "run",
            "--instance",
            &inst,
            "--peer-timeout-s",
            "2",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(4), "{}", explain(&o));
        assert!(err.contains("v3") && err.contains("v4"), "{err}");
    }
    // A next-version (v4) servo is up; the (v3) plant-node must refuse it, naming both versions.
    let inst = unique("v");
    {
        let i = Instance::new(&inst).unwrap();
        let node = create_node("v2-servo", &i).unwrap();
        let _commands = open_pubsub::<CommandNext>(&node, &i).unwrap();
        let o = launch(&[
            "plant-node",
            "run",
            "--instance",
            &inst,
            "--clock",
            "lockstep",
            "--samples",
            "10",
            "--peer-timeout-s",
            "2",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(4), "{}", explain(&o));
        assert!(err.contains("v3") && err.contains("v4"), "{err}");
    }
    assert!(!services_exist(&inst));
}

fn long_realtime(dir: &Scratch, inst: &str) -> std::path::PathBuf {
    let text = format!(
        r#"
name = "long"
instance = "{inst}"
clock = "realtime"
samples = 400000
"#
    );
    scenario(dir, "long", &text)
}

fn started(inst: &str) -> bool {
    // Both nodes are up (their command lines carry the instance name).
    wait_until(Duration::from_secs(20), || of_instance(inst).len() >= 2)
        && wait_until(Duration::from_secs(20), || services_exist(inst))
}

/// Starts a long real-time run (into `run` of `dir`, the launcher's output in
/// `launch.out` / `launch.err`) and lets it run 300 ms once both nodes are up.
fn start_long_run(dir: &Scratch, inst: &str) -> node_runtime::procs::Child {
    let file = long_realtime(dir, inst);
    let out = dir.path("run");
    let run = [
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let child = spawn(dir, "launch", &run);
    assert!(started(inst), "the run did not start");
    std::thread::sleep(Duration::from_millis(300));
    child
}

#[test]
fn sigint_to_the_launcher_ends_every_process_and_leaves_nothing() {
    let _serial = serial();
    let dir = Scratch::new("int");
    let inst = unique("int");
    let mut child = start_long_run(&dir, &inst);
    child.signal(libc::SIGINT);
    // A watchdog against a hang, not a speed limit: the launcher stops its children at
    // a sample boundary and reaps them.
    let status = child
        .wait(Duration::from_secs(30))
        .unwrap_or_else(|e| panic!("the launcher did not end after SIGINT: {e}"));
    assert_eq!(status.code(), Some(130), "an interrupted run says so");
    assert!(
        of_instance(&inst).is_empty(),
        "a node outlived the launcher"
    );
    assert!(!services_exist(&inst), "shared memory left behind");
}

#[test]
fn the_first_child_to_fail_stops_the_others_and_the_exit_code_names_it() {
    let _serial = serial();
    let dir = Scratch::new("fail");
    let inst = unique("fail");
    let mut child = start_long_run(&dir, &inst);
    // Kill the servo outright: no clean-up of its own.
    let servo = of_instance(&inst)
        .into_iter()
        .find(|p| p.has_arg("servo-node"))
        .expect("a servo-node process");
    node_runtime::procs::signal_pid(servo.pid, libc::SIGKILL);
    // A watchdog against a hang, not a speed limit.
    let status = child.wait(Duration::from_secs(60));
    let said = format!("{status:?}\nstderr:\n{}", child.stderr());
    assert_eq!(status.ok().and_then(|st| st.code()), Some(12), "{said}");
    assert!(child.stderr().contains("servo-node"), "{said}");
    assert!(
        of_instance(&inst).is_empty(),
        "a node outlived the launcher"
    );
    assert!(
        !services_exist(&inst),
        "the dead servo's resources were left behind"
    );
}

/// Whether a real-time run ended with exit 16 because its arm hit a crash stop: what a
/// host that starves the loop for long stretches can make happen (the launcher's own
/// words), not a verdict on the code. Any other failure is one.
fn lost_the_head(o: &std::process::Output) -> bool {
    o.status.code() == Some(node_runtime::ExitCode::Diverged as i32) && said_lost_the_head(o)
}

/// Whether a launcher said that a run of its lost the head at a crash stop.
fn said_lost_the_head(o: &std::process::Output) -> bool {
    String::from_utf8_lossy(&o.stderr).contains("the loop lost the head: the arm hit a crash stop")
}
