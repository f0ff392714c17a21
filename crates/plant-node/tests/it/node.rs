//! `plant-node run` (the real binary) against a fake servo: a thread of this test with its
//! own iceoryx2 node, which creates its sample subscriber, then its command publisher
//! (last, as the contract says), and answers each sample with a known command, or skips,
//! refuses or vanishes on purpose.
//!
//! The runs that spin share the machine's two cores, so they take a lock and run one at a
//! time. No test asserts a speed; they assert accounting, traces, refusals, exit codes and
//! messages, and that no service is left behind.
//!
//! Longer than ~600 lines on purpose: it is the tests of one process (the plant),
//! with one process harness and one serial lock; the peers and helpers it shares with
//! other crates' tests live in `test-support`.

use std::io::Read;
use std::process::{Child, Command as Proc, ExitStatus, Stdio};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use loop_ipc::services::{create_node, instance_services_exist, open_pubsub};
use plant_node::{Drive, DriveConfig};
use wire::trace::read_csv;
use wire::{
    Instance, PlantTruth, PositionSample, CLOCK_LOCKSTEP, CLOCK_REALTIME, FLAG_LAST, FLAG_LOCKSTEP,
};

use crate::common::{serial, unique, Answer, FakeServo, TempDir};
use test_support::next::PositionSampleNext;

const BIN: &str = env!("CARGO_BIN_EXE_plant-node");

fn plant(inst: &Instance, args: &[&str]) -> Child {
    Proc::new(BIN)
        .args(["run", "--instance", inst.as_str()])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

struct Finished {
    status: ExitStatus,
    stdout: String,
    stderr: String,
    elapsed: Duration,
}

/// Waits at most `limit` for the plant to exit (killing it and failing otherwise).
fn finish(mut child: Child, limit: Duration) -> Finished {
    let t = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("plant-node did not exit within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let elapsed = t.elapsed();
    let mut stdout = String::new();
    let mut stderr = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut stdout)
        .unwrap();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    Finished {
        status,
        stdout,
        stderr,
        elapsed,
    }
}

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn u(v: &serde_json::Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("summary lacks {key}: {v}"))
}

/// The numbers of the summary line: ticks, answered, missed, late dropped, rejected,
/// unexpected.
fn line_numbers(line: &str) -> [u64; 6] {
    let num_before = |word: &str| -> u64 {
        let i = line
            .find(word)
            .unwrap_or_else(|| panic!("`{word}` not in `{line}`"));
        line[..i]
            .trim_end()
            .rsplit([' ', '('])
            .next()
            .unwrap()
            .parse()
            .unwrap_or_else(|e| panic!("number before `{word}` in `{line}`: {e}"))
    };
    [
        num_before(" ticks,"),
        num_before(" answered,"),
        num_before(" missed ("),
        num_before(" late dropped,"),
        num_before(" rejected,"),
        num_before(" unexpected;"),
    ]
}

fn assert_line_matches_json(stdout: &str, inst: &Instance, clock: &str, s: &serde_json::Value) {
    let line = stdout
        .lines()
        .find(|l| l.starts_with(&format!("plant-node[{inst}] {clock}: ")))
        .unwrap_or_else(|| panic!("no summary line in `{stdout}`"));
    // Shown with --nocapture: what the run measured.
    eprintln!("{line}");
    assert_eq!(
        line_numbers(line),
        [
            u(s, "ticks"),
            u(s, "answered"),
            u(s, "missed"),
            u(s, "late_commands"),
            u(s, "rejected_commands"),
            u(s, "unexpected_commands"),
        ],
        "{line}"
    );
    assert!(line.contains("; round trip p50 ") && line.contains("; lateness p50 "));
    assert!(
        line.contains("; rt cpu=off mlock=off fifo=off slack="),
        "{line}"
    );
    // The host's verdict (a node started by hand: static checks only).
    assert!(
        line.contains("; host ") && line.contains(" (static checks only)"),
        "{line}"
    );
}

/// The fake controller of the lockstep tests: it depends on the measurement, so a wrong
/// position would change every later command; its PZT command ramps past the 1.5 V
/// amplifier limit.
fn law(s: &PositionSample) -> (f64, f64) {
    (
        0.001 * s.seq as f64 - 0.05 * s.y_meas_um,
        0.001 * s.seq as f64,
    )
}

fn assert_bits(what: &str, k: usize, a: f64, b: f64) {
    assert_eq!(a.to_bits(), b.to_bits(), "{what} at sample {k}: {a} vs {b}");
}

#[test]
fn lockstep_run_is_bit_identical_to_the_same_commands_in_process() {
    let _serial = serial();
    for wait in ["spin", "event"] {
        let inst = unique("lock");
        let dir = TempDir::new("lock");
        let servo = FakeServo::start(&inst, |s| {
            let (v, p) = law(s);
            Answer::Send(v, p)
        });
        let out = finish(
            plant(
                &inst,
                &[
                    "--clock",
                    "lockstep",
                    "--samples",
                    "2000",
                    "--seed",
                    "7",
                    "--wait",
                    wait,
                    "--trace",
                    &dir.arg("truth.csv"),
                    "--summary",
                    &dir.arg("summary.json"),
                ],
            ),
            Duration::from_secs(30),
        );
        assert!(out.status.success(), "{wait}: {}", out.stderr);
        assert_eq!(out.status.code(), Some(0));
        let log = servo.join();

        let trace: Vec<PlantTruth> = read_csv(&dir.path("truth.csv")).unwrap();
        assert_eq!(trace.len(), 2000);
        assert_eq!(log.samples.len(), 2000);
        assert_eq!(log.sent.len(), 2000);
        let mut drive = Drive::new(&DriveConfig::default(), 7).unwrap();
        let mut clipped = 0;
        for (k, t) in trace.iter().enumerate() {
            assert_eq!(t.seq, k as u64);
            assert_eq!(t.miss, 0, "lockstep never misses (sample {k})");
            assert_eq!(t.clock, CLOCK_LOCKSTEP);
            assert_eq!(t.lateness_ns, 0);
            assert!(t.command_arrival_ns >= t.published_ns && t.command_arrival_ns > 0);
            assert_eq!(t.round_trip_ns, t.command_arrival_ns - t.published_ns);
            let seen = &log.samples[k];
            assert_eq!(seen.seq, k as u64);
            assert_eq!((seen.ts_ns, seen.td_ns), (25_000, 10_000));
            assert_ne!(seen.flags & FLAG_LOCKSTEP, 0);
            assert_eq!(seen.flags & FLAG_LAST != 0, k == 1999, "FLAG_LAST at {k}");
            // The same commands in process: same positions, bit for bit.
            let s = drive.sample();
            assert_bits("t_s", k, t.t_s, s.t_s);
            assert_bits("y_um", k, t.y_um, s.y_um);
            assert_bits("yv_um", k, t.yv_um, s.yv_um);
            assert_bits("yp_um", k, t.yp_um, s.yp_um);
            assert_bits("d_um", k, t.d_um, s.d_um);
            assert_bits("y_meas_um", k, t.y_meas_um, s.y_meas_um);
            assert_bits("sample y_meas_um", k, seen.y_meas_um, s.y_meas_um);
            let (v, p) = law(seen);
            let sent = &log.sent[k];
            assert_eq!((sent.u_vcm_v, sent.u_pzt_v), (v, p));
            let a = drive.step(v, p);
            // Applied = what the servo sent, clipped at the amplifiers.
            assert_bits("u_vcm_applied_v", k, t.u_vcm_applied_v, v.clamp(-3.5, 3.5));
            assert_bits("u_pzt_applied_v", k, t.u_pzt_applied_v, p.clamp(-1.5, 1.5));
            assert_bits("applied vcm", k, t.u_vcm_applied_v, a.u_vcm_v);
            assert_bits("applied pzt", k, t.u_pzt_applied_v, a.u_pzt_v);
            clipped += (p > 1.5) as u32;
        }
        assert!(
            clipped > 400,
            "the PZT ramp must reach the clip ({clipped})"
        );

        let s = json(&dir.path("summary.json"));
        assert_eq!(s["clock"], "lockstep");
        assert_eq!(s["wait"], wait);
        assert_eq!(s["outcome"], "completed");
        assert_eq!(s["stopped_by_signal"], false);
        assert_eq!(
            [u(&s, "ticks"), u(&s, "answered"), u(&s, "missed")],
            [2000, 2000, 0]
        );
        assert_eq!(u(&s, "seed"), 7);
        assert_eq!(u(&s, "trace_rows"), 2000);
        assert_eq!(u(&s, "trace_dropped"), 0);
        assert_eq!(u(&s["round_trip_ns"], "count"), 2000);
        assert_eq!(u(&s["lateness_ns"], "max_ns"), 0);
        assert_line_matches_json(&out.stdout, &inst, "lockstep", &s);
        assert!(!instance_services_exist(&inst), "services left behind");
    }
}

#[test]
fn realtime_misses_are_counted_held_and_published() {
    let _serial = serial();
    let inst = unique("rt");
    let dir = TempDir::new("rt");
    let servo = FakeServo::start(&inst, |s| {
        if s.seq % 100 == 0 {
            Answer::Skip
        } else {
            Answer::Send(0.01 * (s.seq % 7) as f64, -0.001 * (s.seq % 11) as f64)
        }
    });
    let out = finish(
        plant(
            &inst,
            &[
                "--duration-s",
                "0.25",
                "--trace",
                &dir.arg("truth.csv"),
                "--summary",
                &dir.arg("summary.json"),
            ],
        ),
        Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    let log = servo.join();
    assert_eq!(
        log.samples.last().map(|s| s.flags & FLAG_LAST),
        Some(FLAG_LAST)
    );

    let s = json(&dir.path("summary.json"));
    let (ticks, answered, missed) = (u(&s, "ticks"), u(&s, "answered"), u(&s, "missed"));
    assert_eq!(ticks, 10_000);
    assert_eq!(ticks, answered + missed);
    assert!(missed >= 100, "{missed}");
    assert_eq!(s["clock"], "realtime");
    // No --doctor: the node ran the static checks itself and says so.
    assert_eq!(s["doctor"]["scope"], "static_only", "{}", s["doctor"]);
    assert_eq!(u(&s["round_trip_ns"], "count"), answered);
    assert_eq!(u(&s["lateness_ns"], "count"), ticks);
    assert_line_matches_json(&out.stdout, &inst, "realtime", &s);

    let trace: Vec<PlantTruth> = read_csv(&dir.path("truth.csv")).unwrap();
    assert_eq!(trace.len(), 10_000);
    let mut sent = vec![None; 10_000];
    for c in &log.sent {
        assert_ne!(c.seq % 100, 0);
        sent[c.seq as usize] = Some(*c);
    }
    let mut misses = 0;
    for (k, t) in trace.iter().enumerate() {
        assert_eq!(t.seq, k as u64);
        assert_eq!(t.clock, CLOCK_REALTIME);
        // Absolute deadlines, one period apart; nobody wakes before its deadline.
        assert_eq!(t.deadline_ns - trace[0].deadline_ns, k as u64 * 25_000);
        assert!(t.wake_ns >= t.deadline_ns);
        assert_eq!(t.lateness_ns, (t.wake_ns - t.deadline_ns) as i64);
        misses += t.miss as u64;
        assert_eq!(t.misses_total, misses);
        if k % 100 == 0 {
            assert_eq!(t.miss, 1, "skipped sample {k} must be a miss");
        }
        if t.miss == 1 {
            assert_eq!((t.command_arrival_ns, t.round_trip_ns), (0, 0));
            // The previous command is held, until the amplifier watchdog trips at the
            // 4th miss in a row (an outage of this shared machine) and coasts.
            let held = if t.safe_state == wire::SAFE_COAST || k == 0 {
                (0.0, 0.0)
            } else {
                (trace[k - 1].u_vcm_applied_v, trace[k - 1].u_pzt_applied_v)
            };
            assert_eq!((t.u_vcm_applied_v, t.u_pzt_applied_v), held, "sample {k}");
        } else {
            assert!(t.command_arrival_ns > t.published_ns);
            assert_eq!(t.round_trip_ns, t.command_arrival_ns - t.published_ns);
            let sent = sent[k].expect("an answered tick had a command sent");
            assert_eq!(
                (t.u_vcm_applied_v, t.u_pzt_applied_v),
                (sent.u_vcm_v, sent.u_pzt_v)
            );
        }
    }
    assert_eq!(misses, missed);
    assert_eq!(trace[9999].late_commands_total, u(&s, "late_commands"));
    assert!(!instance_services_exist(&inst));
}

#[test]
fn realtime_with_event_wait_accounts_every_tick() {
    let _serial = serial();
    let inst = unique("rtev");
    let dir = TempDir::new("rtev");
    let servo = FakeServo::start(&inst, |s| Answer::Send(0.0, 0.0001 * s.seq as f64));
    let out = finish(
        plant(
            &inst,
            &[
                "--samples",
                "2000",
                "--wait",
                "event",
                "--spin-margin-us",
                "0",
                "--summary",
                &dir.arg("summary.json"),
            ],
        ),
        Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    servo.join();
    let s = json(&dir.path("summary.json"));
    assert_eq!(s["wait"], "event");
    assert_eq!(u(&s, "ticks"), 2000);
    assert_eq!(u(&s, "answered") + u(&s, "missed"), 2000);
    assert_eq!(u(&s, "unexpected_commands"), 0);
    assert_eq!(u(&s, "trace_rows"), 0);
    assert_line_matches_json(&out.stdout, &inst, "realtime", &s);
    assert!(!instance_services_exist(&inst));
}

#[test]
fn a_non_finite_command_is_refused_and_the_previous_one_held() {
    let _serial = serial();
    let inst = unique("nan");
    let dir = TempDir::new("nan");
    let command = |seq: u64| -> (f64, f64) {
        match seq {
            100 => (f64::NAN, 0.5),
            200 => (0.1, f64::INFINITY),
            k => (0.002 * (k % 50) as f64, 0.01 * (k % 13) as f64),
        }
    };
    let servo = FakeServo::start(&inst, move |s| {
        let (v, p) = command(s.seq);
        Answer::Send(v, p)
    });
    let out = finish(
        plant(
            &inst,
            &[
                "--clock",
                "lockstep",
                "--samples",
                "300",
                "--trace",
                &dir.arg("truth.csv"),
                "--summary",
                &dir.arg("summary.json"),
            ],
        ),
        Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    servo.join();
    let s = json(&dir.path("summary.json"));
    assert_eq!(u(&s, "rejected_commands"), 2);
    assert_eq!(u(&s, "missed"), 2);
    assert_eq!(u(&s, "answered"), 298);
    assert_line_matches_json(&out.stdout, &inst, "lockstep", &s);

    let trace: Vec<PlantTruth> = read_csv(&dir.path("truth.csv")).unwrap();
    assert_eq!(trace.len(), 300);
    let mut drive = Drive::new(&DriveConfig::default(), 1).unwrap();
    for (k, t) in trace.iter().enumerate() {
        let refused = k == 100 || k == 200;
        assert_eq!(t.miss, refused as u32, "sample {k}");
        for v in [
            t.y_um,
            t.yv_um,
            t.yp_um,
            t.y_meas_um,
            t.u_vcm_applied_v,
            t.u_pzt_applied_v,
        ] {
            assert!(v.is_finite(), "sample {k}: {t:?}");
        }
        let s = drive.sample();
        assert_bits("y_um", k, t.y_um, s.y_um);
        let (v, p) = if refused {
            drive.held_command_v()
        } else {
            command(k as u64)
        };
        drive.step(v, p);
        if refused {
            assert_eq!(
                (t.u_vcm_applied_v, t.u_pzt_applied_v),
                (trace[k - 1].u_vcm_applied_v, trace[k - 1].u_pzt_applied_v)
            );
            assert_eq!(t.round_trip_ns, 0);
            assert!(t.command_arrival_ns > 0, "the refused command did arrive");
        }
    }
    assert!(!instance_services_exist(&inst));
}

#[test]
fn without_a_servo_the_plant_gives_up_with_exit_3_naming_the_instance() {
    let inst = unique("noservo");
    let out = finish(
        plant(&inst, &["--peer-timeout-s", "0.5", "--samples", "10"]),
        Duration::from_secs(8),
    );
    assert_eq!(out.status.code(), Some(3), "{}", out.stderr);
    assert!(out.elapsed < Duration::from_secs(5), "{:?}", out.elapsed);
    assert_eq!(
        out.stderr.trim_end(),
        format!("plant-node: no servo-node is ready on instance `{inst}` after 0.5 s")
    );
    assert!(out.stdout.is_empty());
    assert!(!instance_services_exist(&inst));
}

#[test]
fn a_lockstep_servo_that_stops_answering_or_vanishes_ends_the_run_with_exit_3() {
    let _serial = serial();
    // Stops answering (but stays): the peer timeout ends the run.
    let inst = unique("mute");
    let dir = TempDir::new("mute");
    let servo = FakeServo::start(&inst, |s| {
        if s.seq < 100 {
            Answer::Send(0.0, 0.0)
        } else {
            Answer::Skip
        }
    });
    let out = finish(
        plant(
            &inst,
            &[
                "--clock",
                "lockstep",
                "--samples",
                "1000",
                "--peer-timeout-s",
                "0.5",
                "--summary",
                &dir.arg("summary.json"),
            ],
        ),
        Duration::from_secs(10),
    );
    assert_eq!(out.status.code(), Some(3), "{}", out.stderr);
    assert_eq!(
        out.stderr.trim_end(),
        format!(
            "plant-node: servo-node on instance `{inst}` stopped answering at sample 100 \
             (no command within 0.5 s)"
        )
    );
    let s = json(&dir.path("summary.json"));
    assert_eq!(s["outcome"], "servo_stopped_answering");
    assert_eq!([u(&s, "ticks"), u(&s, "answered")], [100, 100]);
    assert_line_matches_json(&out.stdout, &inst, "lockstep", &s);
    servo.stop();
    assert!(!instance_services_exist(&inst));

    // Vanishes: noticed at once, long before the 10 s peer timeout, in both clocks.
    for (clock, at) in [("lockstep", 100u64), ("realtime", 2000)] {
        let inst = unique("gone");
        let servo = FakeServo::start(&inst, move |s| {
            if s.seq < at {
                Answer::Send(0.0, 0.0)
            } else {
                Answer::Vanish
            }
        });
        let out = finish(
            plant(&inst, &["--clock", clock, "--samples", "100000"]),
            Duration::from_secs(10),
        );
        servo.join();
        assert_eq!(out.status.code(), Some(3), "{clock}: {}", out.stderr);
        assert!(
            out.elapsed < Duration::from_secs(5),
            "{clock}: {:?}",
            out.elapsed
        );
        let prefix = format!("plant-node: servo-node on instance `{inst}` vanished at sample ");
        let rest = out
            .stderr
            .trim_end()
            .strip_prefix(&prefix)
            .unwrap_or_else(|| panic!("{clock}: {}", out.stderr));
        let seq: u64 = rest.split(':').next().unwrap().parse().unwrap();
        if clock == "lockstep" {
            assert_eq!(seq, at);
        } else {
            assert!(seq >= at, "{seq}");
        }
        assert!(!instance_services_exist(&inst));
    }
}

#[test]
fn sigint_ends_an_unbounded_realtime_run_at_once_with_its_summary() {
    let _serial = serial();
    let inst = unique("sigint");
    let dir = TempDir::new("sigint");
    let servo = FakeServo::start(&inst, |s| Answer::Send(0.0, 0.0001 * (s.seq % 100) as f64));
    let child = plant(
        &inst,
        &[
            "--trace",
            &dir.arg("truth.csv"),
            "--trace-capacity",
            "1000",
            "--summary",
            &dir.arg("summary.json"),
        ],
    );
    let t = Instant::now();
    while servo.answered.load(Ordering::Relaxed) < 4000 {
        assert!(t.elapsed() < Duration::from_secs(10), "the loop never ran");
        std::thread::sleep(Duration::from_millis(5));
    }
    let kill = Proc::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = finish(child, Duration::from_secs(5));
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    let s = json(&dir.path("summary.json"));
    assert_eq!(s["stopped_by_signal"], true);
    assert_eq!(s["outcome"], "stopped_by_signal");
    assert!(s["samples_requested"].is_null());
    let ticks = u(&s, "ticks");
    assert!(ticks >= 4000, "{ticks}");
    assert_eq!(ticks, u(&s, "answered") + u(&s, "missed"));
    // The trace kept its first 1000 rows and counted the rest.
    assert_eq!(u(&s, "trace_rows"), 1000);
    assert_eq!(u(&s, "trace_dropped"), ticks - 1000);
    let trace: Vec<PlantTruth> = read_csv(&dir.path("truth.csv")).unwrap();
    assert_eq!(trace.len(), 1000);
    assert_eq!(trace[999].seq, 999);
    assert_line_matches_json(&out.stdout, &inst, "realtime", &s);
    assert!(out
        .stdout
        .contains(&format!("; trace dropped {}", ticks - 1000)));
    assert!(
        out.stdout.trim_end().ends_with("; stopped by signal"),
        "{}",
        out.stdout
    );
    servo.stop();
    assert!(!instance_services_exist(&inst));
}

#[test]
fn sigint_while_waiting_for_a_servo_ends_with_exit_0_and_no_tick() {
    let inst = unique("sigwait");
    let dir = TempDir::new("sigwait");
    let child = plant(
        &inst,
        &[
            "--trace",
            &dir.arg("truth.csv"),
            "--summary",
            &dir.arg("summary.json"),
        ],
    );
    // The plant is waiting once its command subscriber exists.
    let t = Instant::now();
    while !instance_services_exist(&inst) {
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "the plant never opened its services"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(50));
    let kill = Proc::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = finish(child, Duration::from_secs(5));
    assert_eq!(out.status.code(), Some(0), "{}", out.stderr);
    let s = json(&dir.path("summary.json"));
    assert_eq!(s["stopped_by_signal"], true);
    assert_eq!(
        [u(&s, "ticks"), u(&s, "answered"), u(&s, "missed")],
        [0, 0, 0]
    );
    assert_line_matches_json(&out.stdout, &inst, "realtime", &s);
    assert!(read_csv::<PlantTruth>(&dir.path("truth.csv"))
        .unwrap()
        .is_empty());
    assert!(!instance_services_exist(&inst));
}

#[test]
fn a_second_plant_on_the_same_instance_is_refused() {
    let inst = unique("busy");
    let first = plant(&inst, &["--peer-timeout-s", "5"]);
    // Wait until the first plant's sample publisher exists.
    let node = create_node("watch", &inst).unwrap();
    let samples = open_pubsub::<PositionSample>(&node, &inst).unwrap();
    let t = Instant::now();
    while samples.dynamic_config().number_of_publishers() == 0 {
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "the first plant never published"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    drop((samples, node));
    let second = finish(
        plant(&inst, &["--peer-timeout-s", "5"]),
        Duration::from_secs(10),
    );
    // Exit 15 (instance busy), naming the live plant that holds the instance.
    assert_eq!(second.status.code(), Some(15), "{}", second.stderr);
    assert_eq!(
        second.stderr.trim_end(),
        format!(
            "plant-node: instance `{inst}` is in use by plant.{inst} (pid {}): stop that run \
             first, or use another instance",
            first.id()
        )
    );
    let kill = Proc::new("kill")
        .args(["-INT", &first.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let first = finish(first, Duration::from_secs(5));
    assert_eq!(first.status.code(), Some(0), "{}", first.stderr);
    assert!(!instance_services_exist(&inst));
}

#[test]
fn bad_flags_exit_2_naming_the_flag() {
    let dir = TempDir::new("flags");
    let mut cfg = DriveConfig::default();
    cfg.timing.td_s = 30e-6;
    std::fs::write(dir.path("slow.toml"), toml::to_string(&cfg).unwrap()).unwrap();
    let missing = dir.arg("missing.toml");
    let slow = dir.arg("slow.toml");
    std::fs::write(
        dir.path("garbage.json"),
        "{\"verdict\": \"fine, trust me\"}",
    )
    .unwrap();
    let garbage = dir.arg("garbage.json");
    let cases: Vec<(Vec<&str>, String)> = vec![
        (
            vec!["--spin-margin-us", "30000"],
            "plant-node: --spin-margin-us 30000 is outside 0..=25000".into(),
        ),
        (
            vec!["--samples", "0"],
            "plant-node: --samples 0 is outside 1..=1000000000000".into(),
        ),
        (
            vec!["--duration-s", "-1"],
            "plant-node: --duration-s -1 is outside (0, 1000000]".into(),
        ),
        (
            vec!["--peer-timeout-s", "0"],
            "plant-node: --peer-timeout-s 0 is outside (0, 3600]".into(),
        ),
        (
            vec!["--priority", "0"],
            "plant-node: --priority 0 is outside 1..=99".into(),
        ),
        (
            vec!["--trace-capacity", "0", "--trace", "x.csv"],
            "plant-node: --trace-capacity 0 is outside 1..=100000000".into(),
        ),
        (vec!["--clock", "sundial"], "--clock".into()),
        (
            vec!["--samples", "5", "--duration-s", "1"],
            "--duration-s".into(),
        ),
        (vec!["--samples", "many"], "--samples".into()),
        (
            vec!["--instance", "a/b"],
            "invalid value 'a/b' for '--instance <NAME>': instance name `a/b` is not allowed"
                .into(),
        ),
        (
            vec!["--drive", &missing],
            format!("plant-node: --drive {missing}: cannot read"),
        ),
        (
            vec!["--drive", &slow],
            format!("plant-node: --drive {slow}:"),
        ),
        (
            vec!["--doctor", &garbage],
            format!("plant-node: --doctor {garbage}: not a doctor report"),
        ),
        (
            vec!["--doctor", &missing],
            format!("plant-node: --doctor {missing}: cannot read it"),
        ),
        (
            vec!["--trace", "/nonexistent-plant-node-dir/t.csv"],
            "plant-node: --trace /nonexistent-plant-node-dir/t.csv: folder".into(),
        ),
    ];
    for (args, want) in cases {
        let inst = unique("flags");
        let mut cmd = Proc::new(BIN);
        cmd.arg("run");
        if !args.contains(&"--instance") {
            cmd.args(["--instance", inst.as_str()]);
        }
        let out = cmd.args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(&want),
            "{args:?}: stderr `{err}` lacks `{want}`"
        );
        if want.starts_with("plant-node: ") {
            assert_eq!(err.lines().count(), 1, "{args:?}: one line, got `{err}`");
        }
        if args[0] == "--drive" && args[1] == slow {
            assert!(err.contains("timing.td_s"), "{err}");
        }
        assert!(out.stdout.is_empty());
        assert!(!instance_services_exist(&inst));
    }
}

#[test]
fn a_peer_of_another_contract_version_is_refused_with_exit_4() {
    let inst = unique("v2");
    let node = create_node("future", &inst).unwrap();
    let v2 = open_pubsub::<PositionSampleNext>(&node, &inst).unwrap();
    let out = finish(
        plant(&inst, &["--peer-timeout-s", "0.5"]),
        Duration::from_secs(10),
    );
    assert_eq!(out.status.code(), Some(4), "{}", out.stderr);
    assert!(
        out.stderr.contains("contract mismatch") && out.stderr.contains("v4"),
        "{}",
        out.stderr
    );
    drop((v2, node));
    assert!(!instance_services_exist(&inst));
}
