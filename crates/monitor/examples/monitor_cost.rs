//! What `monitor record` costs a 40 kHz loop: a fake plant+servo thread publishes a
//! sample, a command, telemetry and truth every 25 µs (paced by spinning, as the
//! real-time plant does) while the monitor binary records them with a given wake-up
//! period and scheduling; the fake loop measures its own tick lateness (wake minus
//! deadline) and the monitor reports its CPU time and losses.
//!
//! ```sh
//! cargo build --release -p monitor --bin monitor --example monitor_cost
//! target/release/examples/monitor_cost 5 none batch:20:0 batch:20:10 batch:20:19 other:20:0
//! target/release/examples/monitor_cost 2 --tick-ns 4000 batch:20:0 batch:20:10
//! target/release/examples/monitor_cost 4 batch:10 batch:10+mcap batch:10+pj+view
//! ```
//!
//! The first argument is the duration, s. `--tick-ns N` publishes a tick every N ns
//! instead of every 25 000 (a lockstep run's pace: several times real time). Each other
//! argument is a configuration: `none` (no monitor) or `SCHED:DRAIN_MS[:NICE]` with
//! SCHED one of `other`, `batch`, `idle` (default nice 0), followed by the outputs the
//! monitor sends, each after a `+`: `mcap` (`--mcap`; `mcap=lz4`: with LZ4 chunks), `pj` (`--plotjuggler` to a UDP socket of this program that reads
//! everything), `view` (`--view-service`). The fake messages carry noise in their
//! positions and voltages, so that a compressor sees a run's entropy.

use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::{Command as Process, Stdio};
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use loop_ipc::services::{create_node, open_pubsub};
use node_runtime::clock::{monotonic_ns, spin_until_ns};
use wire::{Command, Instance, PlantTruth, PositionSample, SeekRequest, ServoTelemetry, FLAG_LAST};

fn monitor_exe() -> PathBuf {
    let me = std::env::current_exe().unwrap();
    me.parent().unwrap().parent().unwrap().join("monitor")
}

/// Publishes `seconds` of ticks, one every `tick_ns`; returns the tick lateness and the
/// rate achieved (ticks/s).
fn run_loop(
    inst: &Instance,
    seconds: f64,
    wait_for_monitor: bool,
    tick_ns: u64,
) -> (Histogram<u64>, f64) {
    let node = create_node("cost-loop", inst).unwrap();
    let s = open_pubsub::<PositionSample>(&node, inst).unwrap();
    let c = open_pubsub::<Command>(&node, inst).unwrap();
    let m = open_pubsub::<ServoTelemetry>(&node, inst).unwrap();
    let t = open_pubsub::<PlantTruth>(&node, inst).unwrap();
    let r = open_pubsub::<SeekRequest>(&node, inst).unwrap();
    if wait_for_monitor {
        let t0 = Instant::now();
        while r.dynamic_config().number_of_subscribers() == 0 {
            assert!(t0.elapsed() < Duration::from_secs(30), "no monitor");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    let (sp, cp, mp, tp) = (
        s.publisher_builder().create().unwrap(),
        c.publisher_builder().create().unwrap(),
        m.publisher_builder().create().unwrap(),
        t.publisher_builder().create().unwrap(),
    );
    let mut late = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).unwrap();
    let n = (seconds * 1e9 / tick_ns as f64) as u64;
    let start = monotonic_ns() + 10_000_000;
    let t0 = Instant::now();
    let mut rng = 0x9E37_79B9_7F4A_7C15_u64;
    let mut noise = move || {
        // xorshift64*: a run's positions and voltages are noise at the ADC's resolution.
        rng ^= rng >> 12;
        rng ^= rng << 25;
        rng ^= rng >> 27;
        (rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for seq in 0..n {
        let deadline = start + seq * tick_ns;
        let wake = spin_until_ns(deadline);
        late.saturating_record(wake - deadline);
        let published = monotonic_ns();
        let y = noise();
        sp.send_copy(PositionSample {
            seq,
            t_s: seq as f64 * 25e-6,
            y_meas_um: y,
            published_ns: published,
            ts_ns: 25_000,
            td_ns: 10_000,
            flags: if seq + 1 == n { FLAG_LAST } else { 0 },
            ..Default::default()
        })
        .unwrap();
        let now = monotonic_ns();
        let (u1, u2) = (noise(), noise());
        cp.send_copy(Command {
            seq,
            u_vcm_v: u1,
            u_pzt_v: u2,
            received_ns: now,
            sent_ns: now,
            ..Default::default()
        })
        .unwrap();
        mp.send_copy(ServoTelemetry {
            seq,
            y_meas_um: y,
            yv_hat_um: noise(),
            vv_hat_um_per_s: noise(),
            yp_hat_um: noise(),
            vp_hat_um_per_s: noise(),
            gamma: noise(),
            u1_law_v: u1,
            u2_law_v: u2,
            u_vcm_v: u1,
            u_pzt_v: u2,
            sample_published_ns: published,
            received_ns: now,
            sent_ns: now,
            compute_ns: 100,
            ..Default::default()
        })
        .unwrap();
        let arrival = monotonic_ns();
        tp.send_copy(PlantTruth {
            seq,
            t_s: seq as f64 * 25e-6,
            y_um: y + noise() * 1e-3,
            yv_um: noise(),
            yp_um: noise(),
            d_um: noise(),
            y_meas_um: y,
            u_vcm_applied_v: u1,
            u_pzt_applied_v: u2,
            deadline_ns: deadline,
            wake_ns: wake,
            lateness_ns: (wake - deadline) as i64,
            published_ns: published,
            command_arrival_ns: arrival,
            round_trip_ns: arrival - published,
            ..Default::default()
        })
        .unwrap();
    }
    let rate = n as f64 / t0.elapsed().as_secs_f64();
    std::thread::sleep(Duration::from_millis(300));
    (late, rate)
}

/// A UDP socket on 127.0.0.1 that a thread reads until it is dropped (PlotJuggler's
/// server, played); its address.
fn udp_sink() -> (String, UdpSink) {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let addr = sock.local_addr().unwrap().to_string();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s2 = stop.clone();
    let thread = std::thread::spawn(move || {
        let mut buf = vec![0u8; 65536];
        while !s2.load(std::sync::atomic::Ordering::Relaxed) {
            let _ = sock.recv(&mut buf);
        }
    });
    (
        addr,
        UdpSink {
            stop,
            thread: Some(thread),
        },
    )
}

/// The reading thread of [`udp_sink`], stopped on drop.
struct UdpSink {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for UdpSink {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn main() {
    // Over 120 lines on purpose: the example is one measurement, read top to bottom
    // (set up the fake loop, the sinks, run each configuration, print the table).
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut tick_ns = 25_000_u64;
    if let Some(i) = args.iter().position(|c| c == "--tick-ns") {
        tick_ns = args[i + 1].parse().expect("--tick-ns N");
        args.drain(i..i + 2);
    }
    let seconds: f64 = if args.is_empty() {
        5.0
    } else {
        args.remove(0).parse().unwrap()
    };
    let configs = if args.is_empty() {
        vec!["none".into(), "batch:20".into()]
    } else {
        args
    };
    println!(
        "{:<12} {:>9} {:>9} {:>10} {:>10} {:>9} {:>9} {:>8} {:>10} {:>9}",
        "config",
        "late_p50",
        "late_p99",
        "late_p99.9",
        "late_max",
        "late>5us",
        "mon_cpu%",
        "lost",
        "max_drain",
        "ticks/s"
    );
    for (i, cfg) in configs.iter().enumerate() {
        let inst = Instance::new(&format!("cost-{}-{i}", std::process::id())).unwrap();
        let dir = std::env::temp_dir().join(format!("monitor-cost-{}-{i}", std::process::id()));
        let mut child = None;
        // Held until the end of this configuration: the reading thread of --plotjuggler.
        let mut _sink = None;
        if cfg != "none" {
            let mut outs = cfg.split('+');
            let parts: Vec<&str> = outs.next().unwrap().split(':').collect();
            let (sched, ms) = (parts[0], parts[1]);
            let nice = parts.get(2).copied().unwrap_or("0");
            let mut extra: Vec<String> = Vec::new();
            for o in outs {
                match o.split_once('=') {
                    Some(("mcap", how)) => {
                        extra.extend(["--mcap".into(), "--mcap-compression".into(), how.into()])
                    }
                    None if o == "mcap" => extra.push("--mcap".into()),
                    None if o == "view" => extra.push("--view-service".into()),
                    None if o == "pj" => {
                        let (addr, reader) = udp_sink();
                        _sink = Some(reader);
                        extra.extend(["--plotjuggler".into(), addr]);
                    }
                    _ => panic!("unknown output `{o}` in `{cfg}`: mcap[=none|lz4], pj, view"),
                }
            }
            child = Some(
                Process::new(monitor_exe())
                    .args([
                        "record",
                        "--instance",
                        inst.as_str(),
                        "--out",
                        dir.to_str().unwrap(),
                    ])
                    .args([
                        "--sched",
                        sched,
                        "--nice",
                        nice,
                        "--drain-interval-ms",
                        ms,
                        "--quiet",
                    ])
                    .args(&extra)
                    .stderr(Stdio::inherit())
                    .spawn()
                    .unwrap(),
            );
        }
        let (late, rate) = run_loop(&inst, seconds, child.is_some(), tick_ns);
        let (cpu, lost, drain) = match child {
            Some(mut c) => {
                let st = c.wait().unwrap();
                assert!(st.success());
                let s: serde_json::Value = serde_json::from_str(
                    &std::fs::read_to_string(dir.join("summary.json")).unwrap(),
                )
                .unwrap();
                if let Some(m) = s["run"]["outputs"]["mcap"].as_object() {
                    eprintln!(
                        "{cfg}: run.mcap {} bytes, {:.0} bytes per second of loop",
                        m["bytes"],
                        m["bytes_per_loop_s"].as_f64().unwrap_or(0.0)
                    );
                }
                if let Some(p) = s["run"]["outputs"]["plotjuggler"].as_object() {
                    eprintln!(
                        "{cfg}: plotjuggler {} datagrams, {} bytes ({:.0} bytes/s)",
                        p["datagrams"],
                        p["bytes"],
                        p["bytes"].as_f64().unwrap_or(0.0) / seconds
                    );
                }
                let _ = std::fs::remove_dir_all(&dir);
                (
                    format!("{:.2}", s["run"]["monitor"]["cpu_pct"].as_f64().unwrap()),
                    s["monitor_lost_total"].to_string(),
                    format!(
                        "{:.0}us",
                        s["run"]["monitor"]["max_drain_us"].as_f64().unwrap()
                    ),
                )
            }
            None => ("-".into(), "-".into(), "-".into()),
        };
        let over5 = late.len() - late.count_between(0, 5_000);
        println!(
            "{:<12} {:>9} {:>9} {:>10} {:>10} {:>9} {:>9} {:>8} {:>10} {:>9.0}",
            cfg,
            late.value_at_quantile(0.5),
            late.value_at_quantile(0.99),
            late.value_at_quantile(0.999),
            late.max(),
            over5,
            cpu,
            lost,
            drain,
            rate
        );
    }
}
