//! What `monitor record` sends out besides the run directory, against the fake loop of
//! `record.rs`: the MCAP file read back by PyPI's `mcap` reader (every message of every
//! topic, decoded through the layout in its schema, and the decimated view), and the
//! PlotJuggler stream and the view service, each received whole by a reader of the
//! test's own.

use std::collections::BTreeSet;
use std::net::UdpSocket;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::service::port_factory::PortFactory as _;
use loop_ipc::open_view_reader;
use loop_ipc::services::{create_node, instance_services_exist};
use wire::Instance;

use super::common::{python_mcap, tool_missing, unique_instance, Scratch};
use super::record::{monitor, summary, wait, wait_for_monitor, FakeLoop};

/// Ticks of the fake run, and the ones whose command and telemetry the servo skips.
const N: u64 = 4000;
const SKIPPED: [u64; 2] = [1234, 3210];

/// Runs the fake loop (two seek requests, then N ticks, 40 per 10 ms) against a monitor
/// started with `extra` flags; returns the monitor's stderr once it ended with 0.
fn record_fake_run(inst: &Instance, out: &Path, log: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "record",
        "--instance",
        inst.as_str(),
        "--out",
        out.to_str().unwrap(),
        "--expect-samples",
        "4000",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let mut child = monitor(&args, log);
    let done = Arc::new(AtomicBool::new(false));
    let fake = {
        let inst = inst.clone();
        let done = done.clone();
        std::thread::spawn(move || {
            wait_for_monitor(&inst);
            let mut f = FakeLoop::new(&inst);
            f.seek(11, 2.0, 500);
            for seq in 0..N {
                f.tick(seq, seq == N - 1, SKIPPED.contains(&seq), 500);
                if seq % 40 == 39 {
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(10));
            }
        })
    };
    let code = wait(&mut child, Duration::from_secs(60));
    done.store(true, Ordering::Relaxed);
    fake.join().unwrap();
    let stderr = std::fs::read_to_string(log).unwrap();
    assert_eq!(code, 0, "{stderr}");
    stderr
}

#[test]
fn python_reads_every_message_of_the_mcap_file() {
    let Some(python) = python_mcap() else {
        tool_missing(
            "Python's mcap (set MONITOR_TEST_PYTHON to a python that has it)",
            "pip install mcap",
        );
        return;
    };
    let inst = unique_instance("mcap");
    let dir = Scratch::new("mcap");
    let out = dir.path().join("run");
    let log = dir.path().join("monitor.err");
    record_fake_run(&inst, &out, &log, &["--mcap", "--view-every", "10"]);
    let s = summary(&out);
    assert_eq!(s["monitor_lost_total"], 0, "{}", s["counts"]);
    let file = out.join("run.mcap");
    let j = test_support::python::read_mcap(&python, &file, 1000);
    let ch = &j["channels"];
    let seqs = |topic: &str| -> Vec<u64> {
        ch[topic]["seqs"]
            .as_array()
            .unwrap_or_else(|| panic!("no channel {topic}: {ch}"))
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect()
    };
    // Every sample and every truth, in order, contiguous: 0 … N − 1.
    let all: Vec<u64> = (0..N).collect();
    for topic in ["/loop/sample", "/loop/truth"] {
        assert_eq!(seqs(topic), all, "{topic}");
    }
    // The servo's topics: every one it sent (all but the skipped ticks).
    let answered: Vec<u64> = (0..N).filter(|s| !SKIPPED.contains(s)).collect();
    for topic in ["/loop/command", "/loop/telemetry"] {
        assert_eq!(seqs(topic), answered, "{topic}");
    }
    for topic in [
        "/loop/sample",
        "/loop/command",
        "/loop/telemetry",
        "/loop/truth",
    ] {
        let c = &ch[topic];
        assert_eq!(c["encoding"], "hdd-packed-le", "{topic}");
        assert_eq!(c["schema_encoding"], "hdd-packed-le-layout", "{topic}");
        assert!(
            c["schema"]
                .as_str()
                .unwrap()
                .starts_with("hdd-dual-stage/wire/v3/"),
            "{topic}: {c}"
        );
        // 1 ms frames: 40 messages each, N / 40 of them.
        assert_eq!(c["max_per_message"], 40, "{topic}");
        assert_eq!(c["messages"], N / 40, "{topic}");
    }
    // The fields, read through the layout, are what the fake loop sent at tick 1000.
    let probe = |topic: &str, field: &str| ch[topic]["probe"][field].clone();
    assert_eq!(probe("/loop/truth", "lateness_ns"), 700);
    assert_eq!(probe("/loop/truth", "t_s").as_f64(), Some(1000.0 * 25e-6));
    assert_eq!(probe("/loop/telemetry", "compute_ns"), 300);
    assert_eq!(
        probe("/loop/telemetry", "gamma").as_f64(),
        Some(0.25 + 1000.0 * 1e-6)
    );
    assert_eq!(probe("/loop/sample", "ts_ns"), 25_000);
    assert_eq!(probe("/loop/sample", "td_ns"), 10_000);
    assert_eq!(probe("/view", "seq"), 1000);
    // The view: every 10th tick, as JSON with its schema.
    let view: Vec<u64> = (0..N).step_by(10).collect();
    assert_eq!(seqs("/view"), view);
    assert_eq!(ch["/view"]["encoding"], "json");
    assert_eq!(ch["/view"]["schema_encoding"], "jsonschema");
    assert_eq!(seqs("/loop/reference"), [11]);
    assert_eq!(j["log_time_is_tick_time"], true);
    let meta = &j["metadata"]["run"];
    assert_eq!(meta["instance"], inst.as_str());
    assert_eq!(meta["ts_ns"], "25000");
    assert_eq!(meta["ticks"], N.to_string());
    // The summary says what was written, and its size per second of loop.
    let m = &s["run"]["outputs"]["mcap"];
    let bytes = std::fs::metadata(&file).unwrap().len();
    assert_eq!(m["bytes"], bytes);
    let per_s = m["bytes_per_loop_s"].as_f64().unwrap();
    assert!(
        (per_s - bytes as f64 / (N as f64 * 25e-6)).abs() < 1.0,
        "{m}"
    );
    assert!(!instance_services_exist(&inst));
}

#[test]
fn plotjuggler_and_the_view_service_get_every_sample_of_the_decimation() {
    let inst = unique_instance("view");
    let dir = Scratch::new("view");
    let out = dir.path().join("run");
    let log = dir.path().join("monitor.err");
    // PlotJuggler's UDP server, played by a socket of ours.
    let udp = UdpSocket::bind("127.0.0.1:0").unwrap();
    udp.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let addr = udp.local_addr().unwrap().to_string();
    // The far desk's reader, subscribed before the monitor publishes anything.
    let node = create_node("test-view", &inst).unwrap();
    let reader = open_view_reader(&node, &inst).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let udp_thread = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut datagrams = Vec::new();
            let mut buf = vec![0u8; 65536];
            while !stop.load(Ordering::Relaxed) {
                if let Ok(n) = udp.recv(&mut buf) {
                    datagrams.push(buf[..n].to_vec());
                }
            }
            while let Ok(n) = udp.recv(&mut buf) {
                datagrams.push(buf[..n].to_vec());
            }
            datagrams
        })
    };
    let every = 8;
    let run = {
        let (inst, out, log, addr) = (inst.clone(), out.clone(), log.clone(), addr.clone());
        std::thread::spawn(move || {
            record_fake_run(
                &inst,
                &out,
                &log,
                &[
                    "--plotjuggler",
                    &addr,
                    "--view-service",
                    "--view-every",
                    "8",
                ],
            )
        })
    };
    // Drain the reader as a far desk would, while the run goes on.
    let mut frames = Vec::new();
    let t0 = Instant::now();
    while !run.is_finished() {
        assert!(t0.elapsed() < Duration::from_secs(90), "the run hangs");
        while let Some(f) = reader.receive().unwrap() {
            frames.push(*f);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    run.join().unwrap();
    while let Some(f) = reader.receive().unwrap() {
        frames.push(*f);
    }
    stop.store(true, Ordering::Relaxed);
    let datagrams = udp_thread.join().unwrap();
    let expected: Vec<u64> = (0..N).step_by(every).collect();

    // PlotJuggler's stream: JSON arrays of samples, each with its own t_s; together
    // every sample of the decimation, once, in order.
    let mut udp_seqs = Vec::new();
    for d in &datagrams {
        let batch: serde_json::Value = serde_json::from_slice(d).unwrap();
        let batch = batch.as_array().expect("a top-level array");
        assert!(!batch.is_empty() && batch.len() <= 40, "{}", batch.len());
        for s in batch {
            let seq = s["seq"].as_u64().unwrap();
            assert_eq!(s["t_s"].as_f64().unwrap(), seq as f64 * 25e-6, "{s}");
            assert!(s["pes_nm"].is_f64(), "{s}");
            udp_seqs.push(seq);
        }
    }
    assert_eq!(udp_seqs, expected, "the PlotJuggler stream");

    // The view service: frames of 40 in order, none lost, the same samples.
    assert!(frames.iter().all(|f| f.every == every as u32));
    let frame_seqs: Vec<u64> = frames.iter().map(|f| f.frame_seq).collect();
    assert_eq!(frame_seqs, (0..frames.len() as u64).collect::<Vec<_>>());
    let view_seqs: Vec<u64> = frames
        .iter()
        .flat_map(|f| f.samples().iter().map(|s| s.seq))
        .collect();
    assert_eq!(view_seqs, expected, "the view service");
    let with_telemetry: BTreeSet<u64> = frames
        .iter()
        .flat_map(|f| f.samples().iter())
        .filter(|s| s.has_truth == 1 && s.has_telemetry == 1)
        .map(|s| s.seq)
        .collect();
    assert_eq!(with_telemetry.len(), expected.len());

    let s = summary(&out);
    let o = &s["run"]["outputs"];
    assert_eq!(o["view_every"], every as u64);
    assert_eq!(o["plotjuggler"]["samples"], expected.len() as u64);
    assert_eq!(o["plotjuggler"]["datagrams"], datagrams.len() as u64);
    assert_eq!(o["view_service"]["frames"], frames.len() as u64);
    assert!(o["mcap"].is_null());
    drop(reader);
    drop(node);
    assert!(!instance_services_exist(&inst));
}

#[test]
fn monitor_view_counts_every_frame_with_none_lost() {
    let inst = unique_instance("mview");
    let dir = Scratch::new("mview");
    let out = dir.path().join("run");
    let log = dir.path().join("monitor.err");
    // The far desk's reader first, as it would be there before the run.
    let viewer = std::process::Command::new(env!("CARGO_BIN_EXE_monitor"))
        .args([
            "view",
            "--instance",
            inst.as_str(),
            "--json",
            "--peer-timeout-s",
            "60",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let node = create_node("test-probe", &inst).unwrap();
    let view = loop_ipc::open_pubsub::<wire::ViewFrame>(&node, &inst).unwrap();
    let t0 = Instant::now();
    while view.dynamic_config().number_of_subscribers() == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "monitor view never subscribed"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    record_fake_run(&inst, &out, &log, &["--view-service", "--view-every", "10"]);
    let o = viewer.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let published = summary(&out)["run"]["outputs"]["view_service"]["frames"].clone();
    // 400 samples of every 10th tick: ten frames of 40.
    assert_eq!(published, N / 10 / 40);
    assert_eq!(r["frames"], published, "{r}");
    assert_eq!(r["samples"], N / 10, "{r}");
    assert_eq!(r["lost_frames"], 0, "{r}");
    assert_eq!(r["end_reason"], "the view's publisher is gone", "{r}");
    assert!(r["age_p50_us"].as_f64().unwrap() > 0.0, "{r}");
    drop(view);
    drop(node);
    assert!(!instance_services_exist(&inst));
}
