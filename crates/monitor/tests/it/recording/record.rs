//! `monitor record` as a process, against fake publishers (a thread with its own
//! iceoryx2 node playing plant and servo): the run directory's counts match what was
//! sent, an overflowed buffer is counted as the monitor's own loss, and every end and
//! refusal has its exit code. Each test uses its own instance and checks that nothing of
//! it is left in shared memory.

use std::path::Path;
use std::process::{Child, Command as Process, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use loop_ipc::services::{create_node, instance_services_exist, open_pubsub, Ipc, PubSub};
use wire::{
    Command, Instance, Message, PlantTruth, PositionSample, SeekRequest, ServoTelemetry, Topic,
    FLAG_LAST, FLAG_LOCKSTEP, MODE_PROPOSED,
};

use super::common::{telemetry, truth, unique_instance, Scratch};

pub fn monitor(args: &[&str], stderr_to: &Path) -> Child {
    Process::new(env!("CARGO_BIN_EXE_monitor"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(stderr_to).unwrap())
        .spawn()
        .unwrap()
}

/// Waits for `child` at most `limit`; kills it and panics past that.
pub fn wait(child: &mut Child, limit: Duration) -> i32 {
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status.code().expect("exited, not killed by a signal");
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("the monitor did not end within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

pub struct Port<T: Message> {
    publisher: Publisher<Ipc, T, ()>,
    _service: PubSub<T>,
}

impl<T: Message> Port<T> {
    fn new(node: &iceoryx2::node::Node<Ipc>, inst: &Instance) -> Self {
        let service = open_pubsub::<T>(node, inst).unwrap();
        let publisher = service.publisher_builder().create().unwrap();
        Self {
            publisher,
            _service: service,
        }
    }

    pub fn send(&self, m: T) {
        self.publisher.send_copy(m).unwrap();
    }
}

/// Plant and servo, faked: publishes what the real ones would, tick by tick.
pub struct FakeLoop {
    sample: Port<PositionSample>,
    command: Port<Command>,
    telemetry: Port<ServoTelemetry>,
    truth: Port<PlantTruth>,
    pub reference: Port<SeekRequest>,
    _node: iceoryx2::node::Node<Ipc>,
    misses: u64,
    skipped: u64,
}

/// Waits until the monitor's subscribers exist on every topic (it creates the
/// reference subscriber last).
pub fn wait_for_monitor(inst: &Instance) {
    let node = create_node("test-probe", inst).unwrap();
    let svc = open_pubsub::<SeekRequest>(&node, inst).unwrap();
    let t0 = Instant::now();
    while svc.dynamic_config().number_of_subscribers() == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the monitor never subscribed"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

impl FakeLoop {
    pub fn new(inst: &Instance) -> Self {
        let node = create_node("fake-loop", inst).unwrap();
        Self {
            sample: Port::new(&node, inst),
            command: Port::new(&node, inst),
            telemetry: Port::new(&node, inst),
            truth: Port::new(&node, inst),
            reference: Port::new(&node, inst),
            _node: node,
            misses: 0,
            skipped: 0,
        }
    }

    /// One tick: sample, then (unless the servo skips it) command and telemetry, then
    /// the plant's truth (a miss when skipped). The reference is 2 µm from `seek_at` on
    /// and the head follows it to first order.
    pub fn tick(&mut self, seq: u64, last: bool, skip: bool, seek_at: u64) {
        let ts = 25e-6;
        let yr = if seq >= seek_at { 2.0 } else { 0.0 };
        let y = if seq >= seek_at {
            2.0 * (1.0 - (-((seq - seek_at) as f64) / 8.0).exp())
        } else {
            0.0
        };
        self.sample.send(PositionSample {
            seq,
            t_s: seq as f64 * ts,
            y_meas_um: y,
            published_ns: node_runtime::clock::monotonic_ns(),
            ts_ns: 25_000,
            td_ns: 10_000,
            flags: FLAG_LOCKSTEP | if last { FLAG_LAST } else { 0 },
            ..Default::default()
        });
        if skip {
            self.skipped += 1;
            self.misses += 1;
        } else {
            self.command.send(Command {
                seq,
                skipped_total: self.skipped,
                ..Default::default()
            });
            let mut m = telemetry(seq, yr, MODE_PROPOSED);
            m.skipped_total = self.skipped;
            self.telemetry.send(m);
        }
        self.truth.send(truth(seq, ts, y, skip, self.misses));
    }
}

#[test]
fn a_recorded_run_has_the_counts_that_were_sent() {
    let inst = unique_instance("rec");
    let dir = Scratch::new("rec");
    let out = dir.path().join("run");
    let log = dir.path().join("stderr.txt");
    let mut child = monitor(
        &[
            "record",
            "--instance",
            inst.as_str(),
            "--out",
            out.to_str().unwrap(),
            "--expect-samples",
            "4000",
        ],
        &log,
    );
    const N: u64 = 4000;
    let done = Arc::new(AtomicBool::new(false));
    let fake = {
        let inst = inst.clone();
        let done = done.clone();
        std::thread::spawn(move || {
            wait_for_monitor(&inst);
            let mut f = FakeLoop::new(&inst);
            f.reference.send(SeekRequest {
                request_id: 11,
                yr_um: 2.0,
                at_seq: 500,
            });
            f.reference.send(SeekRequest {
                request_id: 12,
                yr_um: 7.0,
                at_seq: 3_000_000,
            });
            for seq in 0..N {
                f.tick(seq, seq == N - 1, seq == 1234 || seq == 3210, 500);
                if seq % 40 == 39 {
                    // 40 ticks per 10 ms: the run lasts over a second, so that the status
                    // line shows.
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(10));
            }
            drop(f);
        })
    };
    let code = wait(&mut child, Duration::from_secs(60));
    done.store(true, Ordering::Relaxed);
    fake.join().unwrap();
    let stderr = std::fs::read_to_string(&log).unwrap();
    assert_eq!(code, 0, "{stderr}");

    let s = summary(&out);
    assert_eq!(
        s["run"]["end_reason"], "the plant sent its last sample",
        "{stderr}"
    );
    assert_eq!(s["loop"]["ticks"], N);
    assert_eq!(s["loop"]["deadline_misses"], 2);
    assert_eq!(s["loop"]["servo_skipped_samples"], 2);
    assert_eq!(s["monitor_lost_total"], 0, "{}", s["counts"]);
    assert_eq!(s["scenario"]["monitor_listened_from_tick_0"], true);
    for topic in ["sample", "truth"] {
        assert_eq!(s["counts"][topic]["received"], N, "{topic}");
    }
    for topic in ["command", "telemetry"] {
        assert_eq!(s["counts"][topic]["received"], N - 2, "{topic}");
        assert_eq!(s["counts"][topic]["not_sent"], 2, "{topic}");
    }
    assert_eq!(s["counts"]["seek_requests"], 2);
    assert_eq!(s["timing"]["round_trip"]["count"], N - 2);
    assert_eq!(s["timing"]["tick_lateness"]["p50_ns"], 700);
    // The seek at 500 is matched and measured; the one at 3 000 000 never took effect.
    let seeks = s["tracking"]["seeks"].as_array().unwrap();
    assert_eq!(seeks.len(), 1);
    assert_eq!(seeks[0]["request_id"], 11);
    assert_eq!(seeks[0]["effective_seq"], 500);
    assert!(seeks[0]["paper_band"]["settling_time_s"].is_f64());
    assert_eq!(
        s["tracking"]["unapplied_seek_requests"][0]["request_id"],
        12
    );
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert_eq!(trace.lines().count() as u64, 1 + N);
    let seeks_csv = std::fs::read_to_string(out.join("seeks.csv")).unwrap();
    assert_eq!(seeks_csv.lines().count(), 3);
    assert!(
        seeks_csv.lines().nth(1).unwrap().starts_with("11,2.0,500,"),
        "{seeks_csv}"
    );
    // The monitor's cost is measured and reported.
    assert!(s["run"]["monitor"]["wakeups"].as_u64().unwrap() > 10);
    assert!(s["run"]["monitor"]["scheduling"]
        .as_str()
        .unwrap()
        .starts_with("SCHED_BATCH"));
    // The status line, once a second, with the progress toward the expected samples.
    assert!(
        stderr.contains("ticks ") && stderr.contains("rt p50 "),
        "{stderr}"
    );
    assert!(stderr.contains("% of 4000 samples"), "{stderr}");
    assert!(
        !instance_services_exist(&inst),
        "the run left services behind"
    );
}

#[test]
fn an_overflowed_buffer_is_counted_as_the_monitors_loss() {
    let inst = unique_instance("ovf");
    let dir = Scratch::new("ovf");
    let out = dir.path().join("run");
    let log = dir.path().join("stderr.txt");
    let mut child = monitor(
        &[
            "record",
            "--instance",
            inst.as_str(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ],
        &log,
    );
    // The monitor is stopped (SIGSTOP) while 10 000 ticks are published: each of its
    // 4096-message buffers keeps the newest 4096 (safe overflow drops the oldest), and
    // the rest is its loss.
    const N: u64 = 10_000;
    const BUFFER: u64 = loop_ipc::services::RECORDER_BUFFER as u64;
    wait_for_monitor(&inst);
    let pid = child.id() as i32;
    // SAFETY: kill with a valid pid and signal.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGSTOP) }, 0);
    let (sent_tx, sent_rx) = std::sync::mpsc::channel();
    let done = Arc::new(AtomicBool::new(false));
    let fake = {
        let inst = inst.clone();
        let done = done.clone();
        std::thread::spawn(move || {
            let mut f = FakeLoop::new(&inst);
            for seq in 0..N {
                f.tick(seq, seq == N - 1, seq % 1000 == 500, u64::MAX);
            }
            sent_tx.send(()).unwrap();
            // The publishers stay until the monitor has read what is left.
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(10));
            }
        })
    };
    sent_rx.recv_timeout(Duration::from_secs(60)).unwrap();
    // SAFETY: as above.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGCONT) }, 0);
    let code = wait(&mut child, Duration::from_secs(60));
    done.store(true, Ordering::Relaxed);
    fake.join().unwrap();
    assert_eq!(code, 0, "{}", std::fs::read_to_string(&log).unwrap());
    let s = summary(&out);
    let c = &s["counts"];
    // The loop's figures are the loop's: 10 misses (the skipped samples), whatever the
    // monitor lost.
    assert_eq!(s["loop"]["ticks"], N);
    assert_eq!(s["loop"]["deadline_misses"], N / 1000);
    assert_eq!(s["loop"]["servo_skipped_samples"], N / 1000);
    for topic in ["sample", "truth"] {
        assert_eq!(c[topic]["received"], BUFFER, "{topic}: {}", c[topic]);
        assert_eq!(c[topic]["lost"], N - BUFFER, "{topic}: {}", c[topic]);
        assert_eq!(c[topic]["first_seq"], N - BUFFER, "{topic}");
    }
    // The servo's topics: the newest 4096 of those sent; the skipped samples are not
    // the monitor's loss.
    for topic in ["command", "telemetry"] {
        let t = &c[topic];
        let received = t["received"].as_u64().unwrap();
        let lost = t["lost"].as_u64().unwrap();
        let not_sent = t["not_sent"].as_u64().unwrap();
        assert_eq!(received, BUFFER, "{topic}: {t}");
        assert_eq!(not_sent, N / 1000, "{topic}: {t}");
        assert_eq!(received + lost + not_sent, N, "{topic}: {t}");
        assert_eq!(t["last_seq"], N - 1, "{topic}");
    }
    assert_eq!(
        s["monitor_lost_total"],
        2 * (N - BUFFER) + 2 * (N - BUFFER - N / 1000),
        "{c}"
    );
    // The trace holds what arrived: the newest ticks, with truth and telemetry joined.
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let (mut with_truth, mut with_telemetry) = (0, 0);
    for line in trace.lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        let n = cells.len();
        with_truth += u64::from(cells[n - 2] == "1");
        with_telemetry += u64::from(cells[n - 1] == "1");
    }
    assert_eq!((with_truth, with_telemetry), (BUFFER, BUFFER));
    assert!(!instance_services_exist(&inst));
}

#[test]
fn the_monitor_ends_when_the_plant_is_gone_or_on_sigterm() {
    for signal in [false, true] {
        let inst = unique_instance("end");
        let dir = Scratch::new("end");
        let out = dir.path().join("run");
        let log = dir.path().join("stderr.txt");
        let mut child = monitor(
            &[
                "record",
                "--instance",
                inst.as_str(),
                "--out",
                out.to_str().unwrap(),
                "--drain-interval-ms",
                "5",
            ],
            &log,
        );
        let stop = Arc::new(AtomicBool::new(false));
        let published = Arc::new(AtomicU64::new(0));
        let fake = {
            let inst = inst.clone();
            let stop = stop.clone();
            let published = published.clone();
            std::thread::spawn(move || {
                wait_for_monitor(&inst);
                let mut f = FakeLoop::new(&inst);
                let mut seq = 0;
                // No last sample: the plant stops publishing (and, without a signal,
                // goes away: its ports are dropped).
                while !stop.load(Ordering::Relaxed) && seq < 2000 {
                    f.tick(seq, false, false, u64::MAX);
                    seq += 1;
                    published.store(seq, Ordering::Relaxed);
                    if seq % 20 == 0 {
                        std::thread::sleep(Duration::from_millis(2));
                    }
                }
                if signal {
                    while !stop.load(Ordering::Relaxed) {
                        std::thread::sleep(Duration::from_millis(5));
                    }
                }
                seq
            })
        };
        if signal {
            // The monitor subscribed (its signal handler is in place) and recorded a while.
            let t0 = Instant::now();
            while published.load(Ordering::Relaxed) < 500 {
                assert!(
                    t0.elapsed() < Duration::from_secs(60),
                    "the fake loop never started"
                );
                std::thread::sleep(Duration::from_millis(5));
            }
            std::thread::sleep(Duration::from_millis(100));
            // SAFETY: kill with a valid pid and signal.
            assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
        }
        let code = wait(&mut child, Duration::from_secs(60));
        stop.store(true, Ordering::Relaxed);
        let sent = fake.join().unwrap();
        let stderr = std::fs::read_to_string(&log).unwrap();
        assert_eq!(code, 0, "{stderr}");
        let s = summary(&out);
        let want = if signal {
            "SIGINT/SIGTERM"
        } else {
            "the plant's sample publisher is gone"
        };
        assert_eq!(s["run"]["end_reason"], want, "{stderr}");
        let ticks = s["loop"]["ticks"].as_u64().unwrap();
        assert!(ticks > 0 && ticks <= sent, "{ticks} of {sent}");
        if !signal {
            assert_eq!(
                ticks, sent,
                "everything published before the plant went is recorded"
            );
        }
        assert!(!instance_services_exist(&inst));
    }
}

#[test]
fn no_plant_within_the_timeout_exits_3() {
    let inst = unique_instance("nopeer");
    let dir = Scratch::new("nopeer");
    let log = dir.path().join("stderr.txt");
    let mut child = monitor(
        &[
            "record",
            "--instance",
            inst.as_str(),
            "--out",
            dir.path().join("run").to_str().unwrap(),
            "--peer-timeout-s",
            "0.3",
            "--quiet",
        ],
        &log,
    );
    assert_eq!(wait(&mut child, Duration::from_secs(30)), 3);
    let stderr = std::fs::read_to_string(&log).unwrap();
    assert!(
        stderr.contains(&format!(
            "no plant published samples on {}",
            inst.service_name(Topic::Sample)
        )),
        "{stderr}"
    );
    assert!(!dir.path().join("run/summary.json").exists());
    assert!(!instance_services_exist(&inst));
}

use test_support::next::PositionSampleNext;

#[test]
fn a_plant_of_another_contract_version_exits_4_naming_both() {
    let inst = unique_instance("v2");
    let dir = Scratch::new("v2");
    let log = dir.path().join("stderr.txt");
    let node = create_node("fake-v2-plant", &inst).unwrap();
    let v2 = open_pubsub::<PositionSampleNext>(&node, &inst).unwrap();
    let mut child = monitor(
        &[
            "record",
            "--instance",
            inst.as_str(),
            "--out",
            dir.path().join("run").to_str().unwrap(),
            "--quiet",
        ],
        &log,
    );
    assert_eq!(wait(&mut child, Duration::from_secs(30)), 4);
    let stderr = std::fs::read_to_string(&log).unwrap();
    assert!(
        stderr.contains("contract mismatch") && stderr.contains("v3") && stderr.contains("v4"),
        "{stderr}"
    );
    drop((v2, node));
    assert!(!instance_services_exist(&inst));
}

#[test]
fn bad_arguments_exit_2_naming_the_field_and_its_range() {
    let dir = Scratch::new("bad");
    let log = dir.path().join("stderr.txt");
    let out = dir.path().join("run");
    let out = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &[
                "record",
                "--instance",
                "x",
                "--out",
                out,
                "--drain-interval-ms",
                "80",
            ],
            "--drain-interval-ms 80 is outside 1..=51",
        ),
        (
            &[
                "record",
                "--instance",
                "x",
                "--out",
                out,
                "--drain-interval-ms",
                "0",
            ],
            "--drain-interval-ms 0 is outside 1..=51",
        ),
        (
            &["record", "--instance", "x", "--out", out, "--nice", "25"],
            "--nice 25 is outside -20..=19",
        ),
        (
            &["record", "--instance", "x", "--out", out, "--ts-s", "0"],
            "--ts-s 0 is outside 1e-7..=1",
        ),
        (
            &[
                "record",
                "--instance",
                "x",
                "--out",
                out,
                "--track-pitch-nm",
                "-3",
            ],
            "--track-pitch-nm -3 is outside",
        ),
        (
            &[
                "record",
                "--instance",
                "x",
                "--out",
                out,
                "--samples-per-rev",
                "1",
            ],
            "--samples-per-rev 1 is outside 2..=",
        ),
        (
            &[
                "record",
                "--instance",
                "x",
                "--out",
                out,
                "--track-following",
                "9:3",
            ],
            "FROM must be below TO",
        ),
        (
            &[
                "record",
                "--instance",
                "x",
                "--out",
                out,
                "--expect-samples",
                "0",
            ],
            "--expect-samples 0 is outside 1..=",
        ),
        (
            &["record", "--instance", "a/b", "--out", out],
            "instance name `a/b` is not allowed",
        ),
        (
            &[
                "record",
                "--instance",
                "x",
                "--out",
                out,
                "--peer-timeout-s",
                "0",
            ],
            "--peer-timeout-s 0 is outside (0, 3600]",
        ),
        (
            &["record", "--instance", "x", "--out", out, "--bogus"],
            "--bogus",
        ),
        (
            &["report", "/nonexistent/monitor-run"],
            "/nonexistent/monitor-run/trace.csv",
        ),
    ];
    for (args, want) in cases {
        let mut child = monitor(args, &log);
        let code = wait(&mut child, Duration::from_secs(30));
        let stderr = std::fs::read_to_string(&log).unwrap();
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(stderr.contains(want), "{args:?}: {stderr}");
    }
    assert!(!Path::new(out).exists(), "nothing written on bad input");
}

#[test]
fn monitor_report_redraws_a_recorded_run() {
    let dir = Scratch::new("cli-report");
    let src = dir.path().join("run");
    let again = dir.path().join("again");
    let rec = super::report::recording();
    monitor::report::write_run_dir(
        &src,
        &rec,
        &monitor::report::ReportOptions::default(),
        &monitor::report::RunMeta::default(),
    )
    .unwrap();
    let out = Process::new(env!("CARGO_BIN_EXE_monitor"))
        .args([
            "report",
            src.to_str().unwrap(),
            "--out",
            again.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(
        stdout.contains("seek 0 at sample 400: +1.981 um (proposed), settling "),
        "{stdout}"
    );
    assert!(
        stdout.contains("seek 1 at sample 8000: 1 of the"),
        "{stdout}"
    );
    for f in ["seek_00.svg", "pes.svg", "latency.svg"] {
        assert_eq!(
            std::fs::read(src.join(f)).unwrap(),
            std::fs::read(again.join(f)).unwrap(),
            "{f}"
        );
    }
}
