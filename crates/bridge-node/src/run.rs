//! The bridge's adapter: the plant's ports on the loop's side, a UDP endpoint on the
//! board's, and the [`Forwarder`] between them.
//!
//! Before the first sample: check the knobs, open the plant side's services (the same
//! [`PlantPorts`] plant-node opens: the servo cannot tell the two apart), bind the endpoint,
//! wait for a ready servo, run the link test (Hellos of a fresh random session; the
//! first answer is the board's `HelloAck` or its `Reject`), judge the asked D against its
//! p99.9 round trip plus the servo's compute (realtime: refuse to arm a D the link cannot
//! meet, naming the D that would fit), pin the board's address and the session, `Arm`.
//!
//! Then, waiting as `--wait` says (spin: busy-polling; yield: polling, the CPU handed
//! over between polls, for a core shared with the servo; event: asleep in poll(2)
//! between the board's datagrams and on the command event while the servo computes):
//! each datagram from the board is classified by the pin filter (foreign peers and
//! sessions, undecodable frames: dropped, counted, charged to the leaky error counter);
//! a `Sample` becomes the loop's sample (and the truth of the tick before it); the bridge
//! waits for its command until the host-side deadline of the sample's tick (placed by
//! the earliest arrivals: see [`Forwarder::command_deadline_ns`]); each servo command
//! becomes a board `Command` at once. A backlog (samples queued while the bridge was off
//! its CPU) is forwarded at full speed, without waiting for commands that could not be
//! in time: the servo answers the newest it has, as it does when plant-node is late;
//! only a turn that found nothing pauses. The board, the clock master, decides what is
//! late; the bridge only counts what it forwarded after its host-side deadline. No
//! allocation of ours, no lock, no print; system calls: the transports' (iceoryx2's; one
//! non-blocking `recvfrom` per turn; one `sendto` per command; with `yield`,
//! `sched_yield` between polls; with `event`, one `ppoll` per datagram awaited and
//! iceoryx2's event wait) and the clock's (vDSO). With `--trace`, each truth published
//! is also kept in a buffer allocated before arming, and written as CSV after the run
//! (a fault's run too): the link trace a report of a board without truth is made of.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bridge_link::{
    run_link_test, DelayBudget, Endpoint, LeakyCounter, LinkTestConfig, PinFilter, Verdict,
};
use dsa_protocol::{Arm, Disarm, Frame, Message, Sample, MAX_FRAME_LEN};
use loop_ipc::services::create_node;
use loop_ipc::PlantPorts;
use node_runtime::clock::{monotonic_ns, random_id};
use node_runtime::stats::{latency_histogram, LatencyStats};
use node_runtime::{ClockMode, WaitMode};
use wire::trace::TraceBuffer;
use wire::PlantTruth;

use crate::args::{BridgeArgs, Plan};
use crate::error::BridgeError;
use crate::forward::{Contract, Forwarder};
use crate::summary::{BoardFault, BridgeOutcome, BridgeSummary, LinkTestSummary};

/// How long a bounded run waits, after the last command, for the sample that tells
/// whether the board applied it.
const LAST_STATUS_WAIT: Duration = Duration::from_millis(200);

/// Runs the bridge until the bounded run ends, `stop` is raised, or the link fails.
pub fn run(args: &BridgeArgs, stop: &AtomicBool) -> Result<BridgeSummary, BridgeError> {
    let plan = args.plan()?;
    let rt = node_runtime::rt::apply(&args.rt);
    let lockstep = args.clock == ClockMode::Lockstep;
    let node = create_node("bridge", &args.node.instance)?;
    let event = args.wait == WaitMode::Event;
    let ports = PlantPorts::open(&node, &args.node.instance, event)?;
    let endpoint = Endpoint::bind(&plan.endpoint)?;
    let board = args.board;
    let mut summary = summary_before_start(args, &plan, format!("{rt:?}"));

    // A ready servo first: the board starts ticking at Arm.
    let give_up = monotonic_ns().saturating_add(plan.peer_timeout.as_nanos() as u64);
    while !ports.servo_present() {
        if stop.load(Ordering::Relaxed) {
            summary.outcome = BridgeOutcome::StoppedBySignal;
            return Ok(summary);
        }
        if monotonic_ns() >= give_up {
            return Err(BridgeError::NoServo {
                instance: args.node.instance.to_string(),
                timeout_s: args.node.peer_timeout_s,
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    ports.update_connections()?;

    // The link test: its Hellos open the session.
    let session_id = random_id();
    summary.session_id = session_id;
    let rtt_p50_ns = link_test(args, &plan, &endpoint, session_id, &mut summary)?;

    // Arm, pinned to the board and the session.
    let mut pin = PinFilter::new();
    pin.arm(board, session_id);
    let mut out = [0u8; MAX_FRAME_LEN];
    let send = |frame: &Frame, out: &mut [u8; MAX_FRAME_LEN]| {
        endpoint
            .send_frame(frame, out, board)
            .map(|_| ())
            .map_err(|source| BridgeError::Udp {
                op: "send",
                board,
                source,
            })
    };
    send(&Frame::new(Message::Arm(Arm { session_id })), &mut out)?;
    let contract = Contract {
        ts_ns: plan.timing.ts_ns,
        td_ns: plan.timing.td_ns,
        delay_periods: plan.delay_periods,
        session_id,
    };
    let leaky = LeakyCounter::new(plan.leaky).expect("BridgeArgs::plan validated it");
    let mut fwd = Forwarder::new(
        contract,
        lockstep,
        rtt_p50_ns,
        args.samples.map(|n| n - 1),
        leaky,
    );
    let mut rtt = latency_histogram();
    // Allocated and touched before the first tick; never grown in the loop.
    let mut trace = TraceBuffer::<PlantTruth>::with_capacity(plan.trace_capacity);
    let outcome = forward_loop(
        args,
        &plan,
        &ports,
        &endpoint,
        &mut pin,
        &mut fwd,
        &mut summary,
        (&mut rtt, &mut trace),
        stop,
    );
    // Whatever ended the run: tell the board (a disarmed board stops ticking; after a
    // fault the bridge asked for its safe state first).
    let _ = send(
        &Frame::new(Message::Disarm(Disarm { session_id })),
        &mut out,
    );
    let pins = pin.counts();
    summary.refused_foreign_peer = pins.foreign_peer;
    summary.refused_foreign_session = pins.foreign_session;
    summary.refused_undecodable = pins.undecodable;
    summary.counts = fwd.counts();
    summary.servo_round_trip_ns = LatencyStats::of(&rtt);
    summary.trace_dropped = trace.dropped();
    // The link trace of whatever ran, a fault's run too (its report covers the run up to
    // the fault); the run's own error comes first.
    let written = write_trace(args, trace.rows());
    let outcome = outcome?;
    written?;
    summary.outcome = outcome;
    finish(args, &plan, &fwd, summary, outcome)
}

/// The armed run, until it ends; returns how. Each turn: (1) a datagram from the
/// board ([`Armed::on_datagram`]; a sample waits for its command), (2) the servo's
/// commands, (3) now and then the end, the stop flag and the peers ([`Armed::check`]),
/// and a pause when the turn found nothing.
#[allow(clippy::too_many_arguments)]
fn forward_loop(
    args: &BridgeArgs,
    plan: &Plan,
    ports: &PlantPorts,
    endpoint: &Endpoint,
    pin: &mut PinFilter,
    fwd: &mut Forwarder,
    summary: &mut BridgeSummary,
    (rtt, trace): (
        &mut hdrhistogram::Histogram<u64>,
        &mut TraceBuffer<PlantTruth>,
    ),
    stop: &AtomicBool,
) -> Result<BridgeOutcome, BridgeError> {
    let board = args.board;
    let mut buf = [0u8; MAX_FRAME_LEN];
    let silence_ns = plan.peer_timeout.as_nanos() as u64;
    let mut armed = Armed {
        args,
        ports,
        endpoint,
        fwd,
        rtt,
        trace,
        out: [0u8; MAX_FRAME_LEN],
        event: args.wait == WaitMode::Event,
        last_seq: args.samples.map(|n| n - 1),
        ending_at: None,
        last_rx_ns: monotonic_ns(),
    };
    let mut next_check_ns = armed.last_rx_ns;
    let recv = |buf: &mut [u8; MAX_FRAME_LEN]| {
        endpoint.recv(buf).map_err(|source| BridgeError::Udp {
            op: "recv",
            board,
            source,
        })
    };
    loop {
        // 1. The board.
        let got = recv(&mut buf)?;
        // A turn that found work goes round again at once: a backlog is forwarded at
        // full speed, only an idle turn pauses.
        let mut busy = got.is_some();
        if let Some((len, from)) = got {
            let rx_ns = monotonic_ns();
            let verdict = pin.classify_received(&buf, len, from);
            if let Some(outcome) = armed.on_datagram(verdict, rx_ns, summary)? {
                return Ok(outcome);
            }
        }

        // 2. The servo.
        while let Some(c) = ports.receive_command()? {
            busy = true;
            armed.forward_command(&c)?;
        }

        // 3. Now and then: the end, the stop flag, a silent board, a vanished servo.
        let now = monotonic_ns();
        if now >= next_check_ns {
            next_check_ns = now + 1_000_000;
            if let Some(outcome) = armed.check(now, silence_ns, stop)? {
                return Ok(outcome);
            }
        }
        if busy {
            continue;
        }
        if armed.event {
            // Asleep in poll(2) until the board's next datagram, at most until the next
            // look at the end, the stop flag and the peers.
            let wait_ns = next_check_ns.saturating_sub(monotonic_ns()).max(1_000);
            endpoint
                .wait_readable(Duration::from_nanos(wait_ns))
                .map_err(|source| BridgeError::Udp {
                    op: "poll",
                    board,
                    source,
                })?;
        } else {
            args.wait.pause();
        }
    }
}

/// What the armed run keeps between its turns: the two sides, the forwarder, and when
/// a bounded run ends.
struct Armed<'a> {
    args: &'a BridgeArgs,
    ports: &'a PlantPorts,
    endpoint: &'a Endpoint,
    fwd: &'a mut Forwarder,
    rtt: &'a mut hdrhistogram::Histogram<u64>,
    /// Every truth published, for `--trace` (empty without it).
    trace: &'a mut TraceBuffer<PlantTruth>,
    out: [u8; MAX_FRAME_LEN],
    event: bool,
    /// The bounded run's last seq.
    last_seq: Option<u64>,
    /// Set once the bounded run's last sample was answered: when to stop waiting for the
    /// sample that tells whether the board applied it.
    ending_at: Option<u64>,
    /// When the board's last sample came.
    last_rx_ns: u64,
}

impl Armed<'_> {
    /// One datagram from the board, as the pin filter classified it at `rx_ns`: a
    /// `Sample` is forwarded (see [`Armed::on_sample`]), a `Fault` or `Stats` goes to the
    /// summary, a `Reject` ends the run; a refused datagram is charged to the leaky
    /// error counter. Returns the outcome when the run ends.
    fn on_datagram(
        &mut self,
        verdict: Verdict,
        rx_ns: u64,
        summary: &mut BridgeSummary,
    ) -> Result<Option<BridgeOutcome>, BridgeError> {
        match verdict {
            Verdict::Accepted(frame) => match frame.message {
                Message::Sample(s) => {
                    self.last_rx_ns = rx_ns;
                    return self.on_sample(&s, rx_ns);
                }
                Message::Fault(f) => {
                    if summary.faults.len() < summary.faults.capacity() {
                        summary.faults.push(BoardFault {
                            code: f.code,
                            tick: f.tick,
                        });
                    }
                }
                Message::Stats(s) => summary.board_stats = Some(s.into()),
                Message::Reject(r) => {
                    return Err(bridge_link::LinkTestError::Rejected(r).into());
                }
                _ => summary.unexpected_frames += 1,
            },
            _ => {
                if self.fwd.refused() {
                    return self.fault().map(Some);
                }
            }
        }
        Ok(None)
    }

    /// The board's sample `s`, received at `rx_ns`: published as the loop's sample, its
    /// command awaited ([`Armed::await_command`]), then the truth of the tick before it.
    /// After the bounded run's last command, the sample that tells whether the board
    /// applied it ends the run.
    fn on_sample(&mut self, s: &Sample, rx_ns: u64) -> Result<Option<BridgeOutcome>, BridgeError> {
        if self.ending_at.is_some() {
            // The status after the last tick: its truth, then done.
            if let Some(f) = self.fwd.on_sample(s, rx_ns) {
                if let Some(t) = f.truth_before {
                    self.publish_truth(t)?;
                }
            }
            return Ok(Some(BridgeOutcome::Completed));
        }
        let Some(f) = self.fwd.on_sample(s, rx_ns) else {
            return Ok(None);
        };
        let (published_ns, _) = self.ports.publish_sample(f.sample)?;
        self.fwd.published(f.sample.seq, published_ns);
        if f.tripped {
            if let Some(t) = f.truth_before {
                self.publish_truth(t)?;
            }
            return self.fault().map(Some);
        }
        self.await_command(f.sample.seq)?;
        if let Some(t) = f.truth_before {
            self.publish_truth(t)?;
        }
        Ok(None)
    }

    /// The servo answers within µs: its commands are taken first, with no UDP system
    /// call in between, until the one for sample `seq` or the host-side deadline of its
    /// tick (none left for a sample read from a backlog, whose command could not be in
    /// time: the samples behind it go on at once, and the servo answers the newest it
    /// has, as it does when plant-node is late).
    fn await_command(&mut self, seq: u64) -> Result<(), BridgeError> {
        let until = self.fwd.command_deadline_ns(seq);
        loop {
            if let Some(c) = self.ports.receive_command()? {
                self.forward_command(&c)?;
                if c.seq == seq {
                    return Ok(());
                }
                continue;
            }
            let now = monotonic_ns();
            if now >= until {
                return Ok(());
            }
            if self.event {
                // Asleep on the command event: the servo may share this core.
                self.ports
                    .wait_command_event(Duration::from_nanos(until - now))?;
            } else {
                self.args.wait.pause();
            }
        }
    }

    /// One servo command to the board at once; records the servo's answer time, and
    /// after the bounded run's last command when to stop waiting.
    fn forward_command(&mut self, c: &wire::Command) -> Result<(), BridgeError> {
        let now = monotonic_ns();
        if let Some(frame) = self.fwd.on_command(c, now) {
            self.send(&Frame::new(Message::Command(frame)))?;
        }
        if let Some(ns) = self.fwd.servo_round_trip_ns(c.seq, now) {
            self.rtt.saturating_record(ns);
        }
        if self.last_seq == Some(c.seq) && self.ending_at.is_none() {
            self.ending_at = Some(now + LAST_STATUS_WAIT.as_nanos() as u64);
        }
        Ok(())
    }

    /// Now and then, at `now`: the bounded run's end, the stop flag, a board silent
    /// for `silence_ns`, a vanished servo (the board asked for its safe state first).
    fn check(
        &mut self,
        now: u64,
        silence_ns: u64,
        stop: &AtomicBool,
    ) -> Result<Option<BridgeOutcome>, BridgeError> {
        if let Some(end) = self.ending_at {
            if now >= end {
                if let Some(t) = self.fwd.last_truth() {
                    self.publish_truth(t)?;
                }
                return Ok(Some(BridgeOutcome::Completed));
            }
        }
        if stop.load(Ordering::Relaxed) {
            return Ok(Some(BridgeOutcome::StoppedBySignal));
        }
        if now.saturating_sub(self.last_rx_ns) >= silence_ns {
            return Ok(Some(BridgeOutcome::BoardStopped));
        }
        if !self.ports.servo_present() && self.ending_at.is_none() {
            self.request_safe_state()?;
            return Ok(Some(BridgeOutcome::ServoVanished));
        }
        Ok(None)
    }

    /// Publishes the truth of a tick and keeps it for the link trace.
    #[inline]
    fn publish_truth(&mut self, t: PlantTruth) -> Result<(), BridgeError> {
        self.ports.publish_truth(t)?;
        if self.args.trace.trace.is_some() {
            self.trace.push(t);
        }
        Ok(())
    }

    fn request_safe_state(&mut self) -> Result<(), BridgeError> {
        self.fwd.request_safe_state();
        if let Some(c) = self.fwd.safe_state_command(monotonic_ns()) {
            self.send(&Frame::new(Message::Command(c)))?;
        }
        Ok(())
    }

    fn fault(&mut self) -> Result<BridgeOutcome, BridgeError> {
        self.request_safe_state()?;
        Ok(BridgeOutcome::LinkFaulted)
    }

    fn send(&mut self, frame: &Frame) -> Result<(), BridgeError> {
        let board = self.args.board;
        self.endpoint
            .send_frame(frame, &mut self.out, board)
            .map(|_| ())
            .map_err(|source| BridgeError::Udp {
                op: "send",
                board,
                source,
            })
    }
}

/// The summary of a run that has not started yet (what the arguments say).
fn summary_before_start(args: &BridgeArgs, plan: &Plan, rt: String) -> BridgeSummary {
    let lockstep = args.clock == ClockMode::Lockstep;
    BridgeSummary {
        instance: args.node.instance.to_string(),
        board: args.board.to_string(),
        board_id: String::new(),
        session_id: 0,
        clock: if lockstep { "lockstep" } else { "realtime" }.to_string(),
        ts_ns: plan.timing.ts_ns,
        td_ns: plan.timing.td_ns,
        delay_periods: plan.delay_periods,
        link_test: None,
        outcome: BridgeOutcome::NotStarted,
        counts: Default::default(),
        refused_foreign_peer: 0,
        refused_foreign_session: 0,
        refused_undecodable: 0,
        unexpected_frames: 0,
        faults: Vec::with_capacity(1024),
        board_stats: None,
        servo_round_trip_ns: LatencyStats::default(),
        rt,
        trace_dropped: 0,
    }
}

/// The link test of session `session_id` (its Hellos open the session), into
/// `summary`; refuses (realtime) a D the link cannot meet. Returns the round trip's
/// p50, ns.
fn link_test(
    args: &BridgeArgs,
    plan: &Plan,
    endpoint: &Endpoint,
    session_id: u64,
    summary: &mut BridgeSummary,
) -> Result<u64, BridgeError> {
    let board = args.board;
    let lockstep = args.clock == ClockMode::Lockstep;
    let mut test = LinkTestConfig::new(
        session_id,
        plan.timing.ts_ns,
        plan.timing.td_ns,
        plan.delay_periods as u16,
    );
    test.pings = args.link_test_pings;
    // Measure the link as the armed loop will use it: spinning, yielding, or waking from
    // poll(2).
    test.wait = args.wait;
    let result = run_link_test(endpoint, board, &test)?;
    if result.rtt.count == 0 {
        return Err(BridgeError::BoardSilent {
            board,
            pings: result.sent,
            timeout_ms: test.timeout.as_millis() as u64,
        });
    }
    let budget = DelayBudget {
        rtt_p999_ns: result.rtt.p999_ns,
        servo_compute_ns: plan.servo_compute_ns,
        ts_ns: u64::from(plan.timing.ts_ns),
        td_ns: u64::from(plan.timing.td_ns),
    };
    let verdict = budget.fits(plan.delay_periods);
    summary.link_test = Some(LinkTestSummary {
        sent: result.sent,
        lost: result.lost,
        round_trip_ns: result.rtt,
        required_delay_periods: verdict.required,
        verdict: verdict.to_string(),
        fits: verdict.fits,
    });
    if !args.node.quiet {
        eprintln!(
            "bridge-node: link test to {board}: {} pings, {} lost, round trip p50 {} ns p99.9 {} ns max {} ns; {}",
            result.sent, result.lost, result.rtt.p50_ns, result.rtt.p999_ns, result.rtt.max_ns, verdict
        );
    }
    if !lockstep && !verdict.fits && !args.arm_anyway {
        return Err(BridgeError::LinkTooSlow {
            board,
            verdict: verdict.to_string(),
            required: verdict.required,
        });
    }
    Ok(result.rtt.p50_ns)
}

/// Writes the link trace, with `--trace`.
fn write_trace(args: &BridgeArgs, rows: &[PlantTruth]) -> Result<(), BridgeError> {
    let Some(path) = &args.trace.trace else {
        return Ok(());
    };
    wire::trace::write_csv(path, rows).map_err(|e| BridgeError::Trace {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

/// The run's result: its summary, or the error its outcome is (with the summary).
fn finish(
    args: &BridgeArgs,
    plan: &Plan,
    fwd: &Forwarder,
    summary: BridgeSummary,
    outcome: BridgeOutcome,
) -> Result<BridgeSummary, BridgeError> {
    let board = args.board;
    let seq = fwd.newest_seq().unwrap_or(0);
    let boxed = || Box::new(summary.clone());
    match outcome {
        BridgeOutcome::BoardStopped => Err(BridgeError::BoardStopped {
            board,
            timeout_s: args.node.peer_timeout_s,
            last_seq: fwd.newest_seq(),
            summary: boxed(),
        }),
        BridgeOutcome::ServoVanished => Err(BridgeError::ServoVanished {
            instance: args.node.instance.to_string(),
            seq,
            summary: boxed(),
        }),
        BridgeOutcome::LinkFaulted => Err(BridgeError::LinkFaulted {
            limit: plan.leaky.limit,
            seq,
            errors: fwd.counts().leaky_errors,
            summary: boxed(),
        }),
        _ => Ok(summary),
    }
}
