//! The plant swapped for a board: servo-node (unchanged) ⇄ iceoryx2 ⇄ bridge-node ⇄ UDP
//! ⇄ board-emu, started by the launcher from a scenario's `[bridge]` table.

use std::path::Path;
use std::process::Output;
use std::time::Duration;

use crate::common::*;
use launch::run::run_inproc;
use launch::scenario::Scenario;

fn bridge_text(instance: &str, d: u32, samples: u64) -> String {
    format!(
        r#"
name = "bridge-test"
instance = "{instance}"
clock = "lockstep"
transport = "ipc"
seed = 7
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

[monitor]
enabled = true

[bridge]
delay_periods = {d}
link_test_pings = 50
"#
    )
}

fn inproc(path: &Path) -> (Vec<wire::PlantTruth>, Vec<wire::ServoTelemetry>) {
    run_inproc(&Scenario::load(path).unwrap()).unwrap()
}

#[test]
fn lockstep_through_the_bridge_and_the_board_is_bit_identical_to_the_in_process_runner() {
    // Every column of the board's truth and of the servo's telemetry but the wall-clock
    // stamps, equal to the in-process runner with the same D: the protocol carries every
    // bit of the measurement and of the commands, the board applies command k at tick
    // k + D exactly as the in-process drive does, and the servo, told D, predicts the
    // same. D = 0 is the plant's own contract; D = 3 an Ethernet board's.
    let _serial = serial();
    for d in [0u32, 3] {
        let dir = Scratch::new("bridge");
        let inst = unique("br");
        let file = scenario(&dir, "s", &bridge_text(&inst, d, 6000));
        let out = dir.path("run");
        let o = launch(&[
            "run",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "D = {d}: {}", explain(&o));
        let ipc = traces(&out);
        assert_eq!(ipc.0.len(), 6000, "D = {d}");
        let inp = inproc(&file);
        assert_same_run(&ipc, &inp);
        // The in-process drive of D = 3 is not the plant's: it is a different run.
        if d == 3 {
            let plain = dir.path("plain.toml");
            let text = bridge_text(&inst, 0, 6000);
            std::fs::write(&plain, text).unwrap();
            let undelayed = inproc(&plain);
            assert_ne!(
                undelayed.0[2000].y_um, inp.0[2000].y_um,
                "D = 3 changes the physics"
            );
        }
        // The bridge's own record: the link test ran and nothing was lost or refused.
        let b: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("bridge.json")).unwrap())
                .unwrap();
        assert_eq!(b["outcome"], "completed", "D = {d}: {b}");
        assert_eq!(b["delay_periods"], d);
        assert_eq!(b["link_test"]["sent"], 50);
        assert_eq!(b["counts"]["samples"], 6000);
        assert_eq!(b["counts"]["lost_samples"], 0);
        assert_eq!(b["counts"]["board_held"], 0);
        assert_eq!(b["counts"]["refused_datagrams"], 0);
        // The monitor recorded the bridge's truth (the link) to its end: every tick.
        let m: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join("monitor").join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(m["monitor_lost_total"], 0, "D = {d}: {m}");
        assert!(!services_exist(&inst), "D = {d}");
    }
}

#[test]
fn a_real_time_run_over_loopback_accounts_for_every_tick_beside_the_same_scenario_over_ipc() {
    // launch/scenarios/bridge.toml's layout on any host with two CPUs: the servo and the
    // bridge hand CPU 0 to each other (wait = yield), the board spins on CPU 1. Armed
    // whatever the link test says (--arm-anyway: on a shared VM its p99.9 rarely fits
    // D = 2); what is checked is that every tick is accounted for, by the board, the
    // bridge and the report alike, and that the link's figures are in the report. Then
    // the same scenario over IPC against plant-node (--plant-node), as the README sets
    // the two side by side. No timing is asserted: the host decides the misses.
    let _serial = serial();
    let dir = Scratch::new("bridge-rt");
    let inst = unique("brt");
    let samples = 8000u64;
    let file = scenario(&dir, "rt", &realtime_bridge_text(&inst, samples));
    let out = dir.path("bridge");
    let o = launch(&[
        "run",
        file.to_str().unwrap(),
        "--arm-anyway",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    every_tick_of_the_bridge_run_is_accounted_for(&o, &out, samples);
    assert!(!services_exist(&inst));

    // The same scenario over IPC: plant-node on the board's CPU, D = 0, no link.
    let ipc = dir.path("ipc");
    let o = launch(&[
        "run",
        file.to_str().unwrap(),
        "--plant-node",
        "--out",
        ipc.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", explain(&o));
    let r = report(&ipc);
    let n = |v: &serde_json::Value| v.as_u64().unwrap();
    assert_eq!(n(&r["timing"]["ticks"]), samples);
    assert!(r["link"].is_null(), "no bridge: {}", r["link"]);
    assert!(ipc.join("plant.json").exists() && !ipc.join("bridge.json").exists());
    let plant: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ipc.join("plant.json")).unwrap()).unwrap();
    assert_eq!(n(&plant["missed"]), n(&r["timing"]["missed"]));
    assert!(!services_exist(&inst));
}

/// The bridge scenario at D = 2 in real time, in bridge.toml's layout: servo and bridge
/// yielding CPU 0 to each other, the board and the monitor on CPU 1.
fn realtime_bridge_text(inst: &str, samples: u64) -> String {
    bridge_text(inst, 2, samples)
        .replace("clock = \"lockstep\"", "clock = \"realtime\"")
        .replace("from_sample = 4000", "from_sample = 6000")
        .replace(
            "[bridge]\n",
            "[realtime]\nwait = \"yield\"\nlock_memory = false\n\n\
             [cpu]\nplant = 0\nservo = 0\nboard = 1\nmonitor = 1\n\n\
             [bridge]\nerror_limit = 1000\n",
        )
}

/// A real-time bridge run of `samples` ticks (launcher output `o`, run directory `out`):
/// every tick is accounted for by the report, the board and the bridge alike, whether
/// it ran to its end or a loaded host made the bridge fault the link.
fn every_tick_of_the_bridge_run_is_accounted_for(o: &Output, out: &Path, samples: u64) {
    // A loaded host can stall CPU 0 long enough (12.5 ms) for the error counter to
    // fault the link: then the report covers the run up to the fault, and the launcher
    // says so with exit 11. Either way every tick is accounted for.
    let r = report(out);
    let faulted = r["link_failed"].is_string();
    assert_eq!(
        o.status.code(),
        Some(if faulted { 11 } else { 0 }),
        "{}",
        explain(o)
    );
    assert_eq!(r["clock"], "realtime");
    let t = &r["timing"];
    let n = |v: &serde_json::Value| v.as_u64().unwrap();
    let ticks = n(&t["ticks"]);
    if faulted {
        assert!(ticks <= samples, "{ticks}");
    } else {
        assert_eq!(ticks, samples);
    }
    assert_eq!(n(&t["answered"]) + n(&t["missed"]), ticks);
    // The board: every tick answered, missed or priming (the first D), its misses the
    // report's.
    let board: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        n(&board["answered"]) + n(&board["missed"]) + n(&board["priming"]),
        ticks,
        "{board}"
    );
    assert_eq!(n(&board["priming"]), 2);
    assert_eq!(n(&board["missed"]), n(&t["missed"]), "{board}");
    the_link_figures_agree_with_the_board(&r["link"], n(&board["missed"]), ticks, samples, faulted);
}

/// The bridge forwarded every sample it was sent until it stopped, its count of the
/// board's held ticks (from the HELD bit of each next sample; the last tick it saw has
/// none after it) agrees with the board's `board_missed`, and its round trips are
/// ordered percentiles.
fn the_link_figures_agree_with_the_board(
    link: &serde_json::Value,
    board_missed: u64,
    ticks: u64,
    samples: u64,
    faulted: bool,
) {
    let n = |v: &serde_json::Value| v.as_u64().unwrap();
    assert_eq!(
        link["outcome"],
        if faulted { "link-faulted" } else { "completed" },
        "{link}"
    );
    assert_eq!(link["link_test"]["sent"], 50);
    assert_eq!(
        link["rt"]
            .as_str()
            .map(|s| s.contains("cpu: Applied(\"0\")")),
        Some(true)
    );
    let c = &link["counts"];
    // Loopback keeps the datagrams' order (nothing stale), but on a loaded host a stalled
    // bridge's socket buffer overflows and the kernel drops the board's samples: each is
    // then a gap in the ticks, counted lost (a CI host lost 27 of 506). Every sample the
    // board sent is taken or counted lost; a run that completed took the last one.
    let (taken, lost) = (n(&c["samples"]), n(&c["lost_samples"]));
    assert_eq!(n(&c["stale_samples"]), 0, "{c}");
    if faulted {
        assert!(taken + lost <= ticks, "{c}");
        assert!(n(&c["board_held"]) <= board_missed, "{c}");
    } else {
        assert_eq!(taken + lost, samples, "{c}");
        // A lost sample hides the HELD bit of the tick before it.
        let seen_least = board_missed.saturating_sub(1 + lost);
        assert!(
            (seen_least..=board_missed).contains(&n(&c["board_held"])),
            "held {} of the board's {board_missed} misses",
            c["board_held"]
        );
    }
    // Its round trips: the link test's and the servo's answers, ordered percentiles.
    for rt in [
        &link["link_test"]["round_trip_ns"],
        &link["servo_round_trip_ns"],
    ] {
        let p = |k: &str| n(&rt[k]);
        assert!(p("count") > 0, "{rt}");
        assert!(
            p("p50_ns") <= p("p99_ns")
                && p("p99_ns") <= p("p999_ns")
                && p("p999_ns") <= p("max_ns"),
            "{rt}"
        );
    }
    assert!(n(&link["servo_round_trip_ns"]["count"]) <= n(&c["commands_forwarded"]));
}

#[test]
fn a_servo_told_another_delay_than_the_board_refuses_it_naming_both() {
    // The nodes by hand: the board and the bridge run D = 2, the servo is told D = 0.
    // The servo checks the D that every sample carries on the first one and exits 2
    // (bad input) naming both contracts; nothing is applied.
    let _serial = serial();
    let dir = Scratch::new("bridge-d");
    let inst = unique("brd");
    let board = spawn(
        &dir,
        "board",
        &[
            "board-emu",
            "--clock",
            "virtual",
            "--samples",
            "400",
            "--quiet",
        ],
    );
    let mut board = board;
    let addr = board
        .wait_for_stdout(CHILD_WATCHDOG, |l| {
            l.strip_prefix("board-emu: listening on ")
                .map(str::to_string)
        })
        .unwrap();
    let mut servo = spawn(
        &dir,
        "servo",
        &[
            "servo-node",
            "run",
            "--instance",
            &inst,
            "--delay-periods",
            "0",
        ],
    );
    let mut bridge = spawn(
        &dir,
        "bridge",
        &[
            "bridge-node",
            "--instance",
            &inst,
            "--board",
            &addr,
            "--delay-periods",
            "2",
            "--clock",
            "lockstep",
            "--samples",
            "400",
            "--link-test-pings",
            "5",
            "--peer-timeout-s",
            "5",
            "--quiet",
        ],
    );
    let status = wait_for(&mut servo);
    let servo_err = servo.stderr();
    assert_eq!(status.code(), Some(2), "{servo_err}");
    assert!(
        servo_err.contains("D = 2 periods") && servo_err.contains("D = 0 periods"),
        "{servo_err}"
    );
    // The bridge sees its servo vanish (exit 3, peer) and asks the board for its safe
    // state; the board ends at the bridge's Disarm.
    assert_eq!(
        wait_for(&mut bridge).code(),
        Some(3),
        "{}",
        explain_child(&bridge)
    );
    board.kill();
    drop((board, servo, bridge));
    drop(dir);
    assert!(!services_exist(&inst));
}

#[test]
fn a_board_that_writes_no_truth_ends_in_the_measured_view_report() {
    // Over 120 lines on purpose: one run end to end (the board at an address, the
    // launcher, the report), its checks in the order a user reads the report.
    // A board as hardware is: at an address (not the emulator the launcher starts), and
    // nobody knows its head's true position. board-emu by hand with its truth off plays
    // it. The run ends 0 with the report of what the host saw: settling, overshoot and
    // PES of the measured position, labelled, the link's figures, the board's safe
    // states, and the fields only a truth can give absent from report.json.
    let _serial = serial();
    let dir = Scratch::new("bridge-nt");
    let inst = unique("brnt");
    let samples = 6000u64;
    let board_dir = dir.path("board");
    let board_toml = dir.path("board.toml");
    // The scenario's drive, seed and quiet start; its virtual clock waits up to 5 s for
    // each command (a starved host's answer is late, never lost, as in lockstep).
    std::fs::write(
        &board_toml,
        format!(
            "seed = 7\ndisturbances_from_sample = 3000\nclock = \"virtual\"\nsamples = {samples}\nloss_timeout_ms = 5000\n"
        ),
    )
    .unwrap();
    let args: Vec<String> = [
        "board-emu",
        "--config",
        board_toml.to_str().unwrap(),
        "--no-truth",
        "--quiet",
        "--out",
        board_dir.to_str().unwrap(),
    ]
    .iter()
    .map(|a| a.to_string())
    .collect();
    let logs = dir.path("board-logs");
    std::fs::create_dir_all(&logs).unwrap();
    let mut board =
        node_runtime::procs::Child::spawn(std::path::Path::new(exe()), &args, &logs, "board-emu")
            .unwrap();
    let addr = board
        .wait_for_stdout(Duration::from_secs(60), |l| {
            l.strip_prefix("board-emu: listening on ")
                .map(str::to_string)
        })
        .unwrap();
    let text = bridge_text(&inst, 3, samples).replace(
        "link_test_pings = 50\n",
        &format!("link_test_pings = 50\nboard = \"{addr}\"\n"),
    );
    let file = scenario(&dir, "s", &text);
    let out = dir.path("run");
    let o = launch(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let board_status = board.wait(Duration::from_secs(60)).unwrap();
    assert!(o.status.success(), "{}", explain(&o));
    assert_eq!(board_status.code(), Some(0));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("positions: measured (no truth)"),
        "{stdout}"
    );
    assert!(!out.join("truth.csv").exists() && !board_dir.join("truth.csv").exists());
    assert!(board_dir.join("summary.json").exists());
    let link: Vec<wire::PlantTruth> = wire::trace::read_csv(&out.join("link.csv")).unwrap();
    assert_eq!(link.len() as u64, samples);
    assert!(link
        .iter()
        .all(|t| t.y_um.is_nan() && t.y_meas_um.is_finite()));

    // The measured view of the in-process run of the same scenario and D: lockstep
    // carries every bit of the measurement, so the report's rows are the same.
    let s = Scenario::load(&file).unwrap();
    let (truth, tele) = run_inproc(&s).unwrap();
    let stripped: Vec<wire::PlantTruth> = truth
        .iter()
        .map(|t| wire::PlantTruth {
            y_um: f64::NAN,
            yv_um: f64::NAN,
            yp_um: f64::NAN,
            d_um: f64::NAN,
            ..*t
        })
        .collect();
    let want =
        serde_json::to_value(launch::report::build(&s, &stripped, &tele, &[], true).unwrap())
            .unwrap();
    let r = report(&out);
    assert_eq!(r["position"], "measured (no truth)");
    assert_eq!(r["seeks"], want["seeks"]);
    assert_eq!(r["track_following"], want["track_following"]);
    for k in ["settling_time_ms", "overshoot_pct"] {
        assert!(r["seeks"][0][k].is_number(), "{k}: {}", r["seeks"][0]);
    }
    assert!(r["track_following"][0]["three_sigma_nm"].is_number());
    // Absent, not zero: what only a plant's truth knows.
    assert!(
        r["seeks"][0].get("pzt_stroke_um").is_none(),
        "{}",
        r["seeks"][0]
    );
    for k in ["watchdog_trips", "crash_stops"] {
        assert!(r["safety"].get(k).is_none(), "{k}: {}", r["safety"]);
    }
    assert!(r["timing"].get("lateness").is_none(), "{}", r["timing"]);
    // The host's own figures, and the board's, are there.
    assert_eq!(r["timing"]["ticks"], samples);
    assert_eq!(r["safety"]["final_safe_state"], "none");
    assert_eq!(r["safety"]["safe_state_ticks"], 0);
    assert_eq!(r["link"]["outcome"], "completed");
    assert_eq!(r["link"]["counts"]["samples"], samples);
    assert_eq!(r["link"]["faults"].as_array().map(Vec::len), Some(0));
    // The monitor's record falls back the same way.
    let m: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("monitor").join("summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(m["tracking"]["position"], "measured (no truth)");
    assert!(m["tracking"]["seeks"][0]["paper_band"]["settling_time_s"].is_number());
    assert!(!services_exist(&inst));
}
