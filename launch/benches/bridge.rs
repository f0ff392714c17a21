//! What the bridge adds to a round trip, beside raw UDP and raw iceoryx2 in one run.
//!
//! `cargo bench -p launch --bench bridge [-- ROUNDS PINGS]` (default 6 rounds of 5000).
//! Three round trips, each between a driver thread (CPU 0) and its far side (CPU 1),
//! both busy-polling, interleaved round by round so that a slow spell of the machine
//! hits all three alike:
//! - **raw UDP**: a `Sample` frame to an echo thread over 127.0.0.1, a `Command` frame
//!   back (`bridge_link::Endpoint`, the bridge's own socket layer);
//! - **raw IPC**: a `PositionSample` to an echo thread over iceoryx2, a `Command` back
//!   (the loop's own services);
//! - **the bridge**: bridge-node's real loop (`bridge_node::run::run`, started fresh
//!   each round: link test, Arm) between the driver playing both the board and the
//!   servo: a `Sample` frame out over UDP, the loop's `PositionSample` in over iceoryx2,
//!   a `Command` back over iceoryx2, the board's `Command` frame in over UDP. So the
//!   bridge's path is one raw UDP round trip plus one raw IPC round trip plus what the
//!   bridge itself does.
//!
//! The ratio bridge / (UDP + IPC) at p50 and p99 is what the bridge adds (the goal is
//! ≤ 1.3); bridge / UDP is the whole cost of going through shared memory to the servo
//! and back. A kind that answered fewer than 99 % of its pings, or under which one ping
//! took more than `launch::bench::STALL_NS`, is reported invalid, and no ratio is
//! printed from it.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use bridge_link::{Endpoint, EndpointConfig};
use dsa_protocol::{decode, Frame, HelloAck, Message, Sample, SoftwareVersion, MAX_FRAME_LEN};
use hdrhistogram::Histogram;
use iceoryx2::port::update_connections::UpdateConnections;
use loop_ipc::services::{create_node, open_pubsub, LOOP_BUFFER};
use node_runtime::clock::monotonic_ns;
use node_runtime::rt::{apply, RtArgs};
use node_runtime::stats::{latency_histogram, LatencyStats};
use wire::{Command, Instance, PositionSample};

/// A ping unanswered this long is lost.
const TIMEOUT_NS: u64 = 10_000_000;

fn pin(cpu: usize) {
    let _ = apply(&RtArgs {
        cpu: Some(cpu),
        lock_memory: false,
        priority: None,
    });
}

struct Kind {
    name: &'static str,
    rtt: Histogram<u64>,
    sent: u64,
    worst_ns: u64,
}

impl Kind {
    fn new(name: &'static str) -> Self {
        Self {
            name,
            rtt: latency_histogram(),
            sent: 0,
            worst_ns: 0,
        }
    }
    fn record(&mut self, rtt: Option<u64>) {
        self.sent += 1;
        if let Some(ns) = rtt {
            self.rtt.saturating_record(ns.max(1));
            self.worst_ns = self.worst_ns.max(ns);
        }
    }
    fn invalid(&self) -> Option<String> {
        let answered = self.rtt.len();
        if (answered as f64) < 0.99 * self.sent as f64 {
            return Some(format!(
                "{}: {answered} of {} pings answered",
                self.name, self.sent
            ));
        }
        if self.worst_ns > launch::bench::STALL_NS {
            return Some(format!(
                "{}: the machine stalled (one ping took {:.1} ms)",
                self.name,
                self.worst_ns as f64 / 1e6
            ));
        }
        None
    }
}

fn sample_frame(tick: u32) -> Frame {
    Frame::new(Message::Sample(Sample {
        tick,
        latch_time_ns: monotonic_ns(),
        y_meas_um: 0.25,
        status: dsa_protocol::messages::STATUS_ARMED,
        last_tick_applied: 0,
        miss_count: 0,
        error_count: 0,
    }))
}

/// Waits for a frame on `ep` (from anyone) until `deadline_ns`.
fn recv_frame(
    ep: &Endpoint,
    buf: &mut [u8; MAX_FRAME_LEN],
    deadline_ns: u64,
) -> Option<(Frame, SocketAddr)> {
    loop {
        if let Ok(Some((len, from))) = ep.recv(buf) {
            if let Ok(f) = decode(&buf[..len]) {
                return Some((f, from));
            }
        }
        if monotonic_ns() >= deadline_ns {
            return None;
        }
        core::hint::spin_loop();
    }
}

fn raw_udp(kind: &mut Kind, pings: u32) {
    let echo = Endpoint::bind(&EndpointConfig::default()).unwrap();
    let driver = Endpoint::bind(&EndpointConfig::default()).unwrap();
    let (echo_addr, stop) = (echo.local_addr(), Arc::new(AtomicBool::new(false)));
    let s2 = stop.clone();
    let t = std::thread::spawn(move || {
        pin(1);
        let (mut buf, mut out) = ([0u8; MAX_FRAME_LEN], [0u8; MAX_FRAME_LEN]);
        while !s2.load(Ordering::Relaxed) {
            if let Ok(Some((len, from))) = echo.recv(&mut buf) {
                if let Ok(Frame {
                    message: Message::Sample(s),
                    ..
                }) = decode(&buf[..len])
                {
                    let c = dsa_protocol::Command {
                        answers_tick: s.tick,
                        for_tick: s.tick,
                        u_vcm_v: 0.1,
                        u_pzt_v: 0.0,
                        host_rx_ns: 0,
                        host_tx_ns: 0,
                        flags: 0,
                    };
                    let _ = echo.send_frame(&Frame::new(Message::Command(c)), &mut out, from);
                }
            }
            core::hint::spin_loop();
        }
    });
    let (mut buf, mut out) = ([0u8; MAX_FRAME_LEN], [0u8; MAX_FRAME_LEN]);
    for tick in 0..pings {
        let t0 = monotonic_ns();
        driver
            .send_frame(&sample_frame(tick), &mut out, echo_addr)
            .unwrap();
        let rtt = loop {
            match recv_frame(&driver, &mut buf, t0 + TIMEOUT_NS) {
                Some((
                    Frame {
                        message: Message::Command(c),
                        ..
                    },
                    _,
                )) if c.answers_tick == tick => break Some(monotonic_ns() - t0),
                Some(_) => continue,
                None => break None,
            }
        };
        kind.record(rtt);
    }
    stop.store(true, Ordering::Relaxed);
    t.join().unwrap();
}

fn raw_ipc(kind: &mut Kind, pings: u32, inst: &Instance) {
    let stop = Arc::new(AtomicBool::new(false));
    let (s2, i2) = (stop.clone(), inst.clone());
    let ready = Arc::new(AtomicBool::new(false));
    let r2 = ready.clone();
    let t = std::thread::spawn(move || {
        pin(1);
        let node = create_node("echo", &i2).unwrap();
        let samples = open_pubsub::<PositionSample>(&node, &i2).unwrap();
        let commands = open_pubsub::<Command>(&node, &i2).unwrap();
        let sub = samples
            .subscriber_builder()
            .buffer_size(LOOP_BUFFER)
            .create()
            .unwrap();
        let publ = commands.publisher_builder().create().unwrap();
        r2.store(true, Ordering::Relaxed);
        while !s2.load(Ordering::Relaxed) {
            let _ = publ.update_connections();
            if let Ok(Some(s)) = sub.receive() {
                let seq = s.seq;
                drop(s);
                let _ = publ.send_copy(Command {
                    seq,
                    ..Default::default()
                });
            }
            core::hint::spin_loop();
        }
    });
    while !ready.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(1));
    }
    let node = create_node("driver", inst).unwrap();
    let samples = open_pubsub::<PositionSample>(&node, inst).unwrap();
    let commands = open_pubsub::<Command>(&node, inst).unwrap();
    let publ = samples.publisher_builder().create().unwrap();
    let sub = commands
        .subscriber_builder()
        .buffer_size(LOOP_BUFFER)
        .create()
        .unwrap();
    std::thread::sleep(Duration::from_millis(20));
    publ.update_connections().unwrap();
    sub.update_connections().unwrap();
    for seq in 0..u64::from(pings) {
        let t0 = monotonic_ns();
        publ.send_copy(PositionSample {
            seq,
            ..Default::default()
        })
        .unwrap();
        let rtt = loop {
            if let Ok(Some(c)) = sub.receive() {
                if c.seq == seq {
                    break Some(monotonic_ns() - t0);
                }
            }
            if monotonic_ns() > t0 + TIMEOUT_NS {
                break None;
            }
            core::hint::spin_loop();
        };
        kind.record(rtt);
    }
    stop.store(true, Ordering::Relaxed);
    t.join().unwrap();
}

fn through_bridge(kind: &mut Kind, pings: u32, inst: &Instance, exe_args: &[String]) {
    use clap::Parser;
    let board = Endpoint::bind(&EndpointConfig::default()).unwrap();
    // The servo's side of the loop first: the bridge waits for a command publisher.
    let node = create_node("driver", inst).unwrap();
    let samples = open_pubsub::<PositionSample>(&node, inst).unwrap();
    let commands = open_pubsub::<Command>(&node, inst).unwrap();
    let sub = samples
        .subscriber_builder()
        .buffer_size(LOOP_BUFFER)
        .create()
        .unwrap();
    let publ = commands.publisher_builder().create().unwrap();
    let mut argv = vec!["bridge-node".to_string()];
    argv.extend(exe_args.iter().cloned());
    argv.extend(["--board".into(), board.local_addr().to_string()]);
    let args = bridge_node::BridgeArgs::try_parse_from(argv).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let t = std::thread::spawn(move || {
        pin(1);
        bridge_node::run::run(&args, &s2)
    });
    let (mut buf, mut out) = ([0u8; MAX_FRAME_LEN], [0u8; MAX_FRAME_LEN]);
    // The link test's Hellos, then Arm.
    let host = loop {
        let (f, from) =
            recv_frame(&board, &mut buf, monotonic_ns() + 10_000_000_000).expect("a Hello");
        match f.message {
            Message::Hello(h) => {
                let ack = HelloAck {
                    board_id: *b"BENCH-BOARD-0001",
                    session_id: h.session_id,
                    ts_ns: h.ts_ns,
                    td_ns: h.td_ns,
                    delay_periods: h.delay_periods,
                    software: SoftwareVersion::default(),
                };
                board
                    .send_frame(&Frame::new(Message::HelloAck(ack)), &mut out, from)
                    .unwrap();
            }
            Message::Arm(_) => break from,
            _ => {}
        }
    };
    let _ = sub.update_connections();
    let _ = publ.update_connections();
    for tick in 0..pings {
        let t0 = monotonic_ns();
        board
            .send_frame(&sample_frame(tick), &mut out, host)
            .unwrap();
        let deadline = t0 + TIMEOUT_NS;
        let mut answered = false;
        let rtt = loop {
            if !answered {
                if let Ok(Some(s)) = sub.receive() {
                    if s.seq == u64::from(tick) {
                        let seq = s.seq;
                        drop(s);
                        publ.send_copy(Command {
                            seq,
                            ..Default::default()
                        })
                        .unwrap();
                        answered = true;
                    }
                }
            } else if let Ok(Some((len, _))) = board.recv(&mut buf) {
                if let Ok(Frame {
                    message: Message::Command(c),
                    ..
                }) = decode(&buf[..len])
                {
                    if c.answers_tick == tick {
                        break Some(monotonic_ns() - t0);
                    }
                }
            }
            if monotonic_ns() > deadline {
                break None;
            }
            core::hint::spin_loop();
        };
        kind.record(rtt);
    }
    stop.store(true, Ordering::Relaxed);
    let summary = t.join().unwrap().expect("the bridge ran");
    assert_eq!(summary.outcome, bridge_node::BridgeOutcome::StoppedBySignal);
}

fn row(k: &Kind) -> String {
    let s = LatencyStats::of(&k.rtt);
    let us = |ns: u64| format!("{:.2}", ns as f64 / 1e3);
    format!(
        "{:<12} {:>8} {:>8} {:>9} {:>9} {:>9} {:>9}",
        k.name,
        k.sent,
        k.rtt.len(),
        us(s.p50_ns),
        us(s.p99_ns),
        us(s.p999_ns),
        us(s.max_ns)
    )
}

fn main() {
    // `cargo bench` passes `--bench`; take the two numbers that follow, if any.
    let nums: Vec<u32> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let rounds = nums.first().copied().unwrap_or(6);
    let pings = nums.get(1).copied().unwrap_or(5000);
    loop_ipc::services::quiet_iceoryx2_log();
    pin(0);
    let id = std::process::id();
    let ipc_inst = Instance::new(&format!("bench-rawipc-{id}")).unwrap();
    let br_inst = Instance::new(&format!("bench-bridge-{id}")).unwrap();
    let bridge_args: Vec<String> = [
        "--instance",
        br_inst.as_str(),
        "--link-test-pings",
        "20",
        "--arm-anyway",
        "--quiet",
        "--error-limit",
        "1000",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let (mut udp, mut ipc, mut br) = (
        Kind::new("raw UDP"),
        Kind::new("raw IPC"),
        Kind::new("bridge"),
    );
    for _ in 0..rounds {
        raw_udp(&mut udp, pings);
        raw_ipc(&mut ipc, pings, &ipc_inst);
        through_bridge(&mut br, pings, &br_inst, &bridge_args);
    }
    println!(
        "round trips, µs ({rounds} interleaved rounds of {pings}; driver on CPU 0, far side on CPU 1)"
    );
    println!(
        "{:<12} {:>8} {:>8} {:>9} {:>9} {:>9} {:>9}",
        "", "sent", "answered", "p50", "p99", "p99.9", "max"
    );
    for k in [&udp, &ipc, &br] {
        println!("{}", row(k));
    }
    let invalid: Vec<String> = [&udp, &ipc, &br]
        .iter()
        .filter_map(|k| k.invalid())
        .collect();
    if !invalid.is_empty() {
        println!("ratios: INVALID ({})", invalid.join("; "));
        return;
    }
    let (u, i, b) = (
        LatencyStats::of(&udp.rtt),
        LatencyStats::of(&ipc.rtt),
        LatencyStats::of(&br.rtt),
    );
    let r = |a: u64, b: u64| a as f64 / b as f64;
    println!(
        "bridge / (UDP + IPC): p50 {:.2}, p99 {:.2} (goal ≤ 1.3); bridge / UDP: p50 {:.2}, p99 {:.2}; added over UDP + IPC at p50: {:.2} µs",
        r(b.p50_ns, u.p50_ns + i.p50_ns),
        r(b.p99_ns, u.p99_ns + i.p99_ns),
        r(b.p50_ns, u.p50_ns),
        r(b.p99_ns, u.p99_ns),
        (b.p50_ns as f64 - (u.p50_ns + i.p50_ns) as f64) / 1e3
    );
}
