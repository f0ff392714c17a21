//! The state machine without sockets: sessions, refusals, ticks, the two watchdogs.

use super::*;
use dsa_protocol::{encode, messages::status_safe_state_code, Arm, Reset};
use plant_node::DriveConfig;
use wire::SAFE_COAST;

const HOST: &str = "127.0.0.1:4000";

fn board(m: u32, w: u32) -> Board {
    let mut cfg = DriveConfig::default().without_disturbances();
    cfg.protection.trip_after_misses = m;
    Board::new(BoardSetup {
        drive: Drive::new(&cfg, 1).unwrap(),
        disturbances_from_sample: 0,
        board_id: *b"TEST-BOARD-00001",
        first_tick: 100,
        watchdog_ticks: w,
        virtual_clock: true,
    })
}

fn host() -> SocketAddr {
    HOST.parse().unwrap()
}

fn send(b: &mut Board, m: Message) -> Vec<Message> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let len = encode(&Frame::new(m), &mut buf).unwrap().len();
    let mut out = Outbox::new();
    b.on_datagram(&buf, len, host(), 0, &mut out);
    out.drain().map(|(m, _)| m).collect()
}

fn hello(ts_ns: u32, td_ns: u32, d: u16) -> Message {
    Message::Hello(Hello {
        session_id: 9,
        ts_ns,
        td_ns,
        delay_periods: d,
        software: SoftwareVersion::default(),
    })
}

fn command(for_tick: u32, u: f64, flags: u32) -> Message {
    Message::Command(Command {
        answers_tick: for_tick,
        for_tick,
        u_vcm_v: u,
        u_pzt_v: 0.0,
        host_rx_ns: 0,
        host_tx_ns: 0,
        flags,
    })
}

/// One tick: the sample, the datagrams `during` it, the end; returns (sample, truth,
/// what the board sent at the end).
fn tick(b: &mut Board, during: &[Message]) -> (Sample, PlantTruth, Vec<Message>) {
    let mut out = Outbox::new();
    b.begin_tick(0, &mut out);
    let Some((Message::Sample(s), _)) = out.drain().next() else {
        panic!("no sample");
    };
    for m in during {
        send(b, *m);
    }
    let truth = b.end_tick(TickStamps::default(), &mut out).unwrap();
    (s, truth, out.drain().map(|(m, _)| m).collect())
}

fn armed(m: u32, w: u32) -> Board {
    let mut b = board(m, w);
    assert!(matches!(
        send(&mut b, hello(25_000, 10_000, 0))[..],
        [Message::HelloAck(_)]
    ));
    assert!(send(&mut b, Message::Arm(Arm { session_id: 9 })).is_empty());
    assert!(b.armed());
    b
}

#[test]
fn a_hello_of_another_ts_td_or_d_is_refused_with_its_reason_and_both_values() {
    let mut b = board(4, 200);
    for (m, reason, asked, supported) in [
        (
            hello(20_000, 10_000, 0),
            RejectReason::TsUnsupported,
            20_000,
            25_000,
        ),
        (
            hello(25_000, 9_000, 0),
            RejectReason::TdUnsupported,
            9_000,
            10_000,
        ),
        (
            hello(25_000, 10_000, 9),
            RejectReason::DelayUnsupported,
            9,
            8,
        ),
    ] {
        let got = send(&mut b, m);
        let [Message::Reject(r)] = got[..] else {
            panic!("{got:?}");
        };
        assert_eq!((r.reason(), r.session_id), (Ok(reason), 9));
        assert_eq!((r.sender, r.received), (ProtocolId::OURS, ProtocolId::OURS));
        let last = *b.refusals().last().unwrap();
        assert_eq!((last.asked, last.supported), (asked, supported));
    }
    assert_eq!(b.link(), Link::Idle);
    // An Arm without an accepted Hello: unknown session.
    let got = send(&mut b, Message::Arm(Arm { session_id: 9 }));
    assert!(
        matches!(got[..], [Message::Reject(r)] if r.reason() == Ok(RejectReason::UnknownSession))
    );
}

#[test]
fn commands_apply_a_miss_holds_and_m_misses_take_the_safe_state_with_one_fault() {
    let mut b = armed(3, 1000);
    let (s, t, _) = tick(&mut b, &[command(100, 0.2, 0)]);
    assert_eq!((s.tick, s.status), (100, STATUS_ARMED));
    assert_eq!(t.u_vcm_applied_v, 0.2);
    let (s, t, _) = tick(&mut b, &[]);
    assert_eq!(s.status, STATUS_ARMED | STATUS_APPLIED_VALID);
    assert_eq!(
        (s.last_tick_applied, t.miss, t.u_vcm_applied_v),
        (100, 1, 0.2)
    );
    let (s, _, sent) = tick(&mut b, &[]);
    assert_eq!(s.status & STATUS_HELD, STATUS_HELD);
    assert!(sent.is_empty());
    let (_, t, sent) = tick(&mut b, &[]); // the 3rd miss in a row
    assert_eq!((t.safe_state, t.u_vcm_applied_v), (SAFE_COAST, 0.0));
    assert_eq!(
        sent,
        [Message::Fault(Fault {
            code: FAULT_COMMAND_MISSES,
            tick: 103
        })]
    );
    // The report is latched; the drive follows coast's own rule, as plant-node's: the
    // next command applies again (no second Fault, nothing withheld).
    let (s, t, sent) = tick(&mut b, &[command(104, 0.5, 0)]);
    assert_eq!(status_safe_state_code(s.status), SAFE_COAST);
    assert_ne!(s.status & STATUS_FAULT_LATCHED, 0);
    assert_eq!(
        (t.safe_state, t.u_vcm_applied_v, sent.len()),
        (SAFE_NONE, 0.5, 0)
    );
    assert_eq!((b.counts().withheld, s.miss_count), (0, 3));
    let (s, _, _) = tick(&mut b, &[]);
    assert_ne!(s.status & STATUS_FAULT_LATCHED, 0, "latched until Reset");
    // Reset during a tick: at its end, disarmed and the latch cleared.
    tick(&mut b, &[Message::Reset(Reset { session_id: 9 })]);
    assert_eq!(b.take_stopped(), Some(Stopped::Reset));
    assert!(!b.armed() && !b.fault_latched());
}

#[test]
fn w_silent_ticks_trip_the_link_watchdog_and_the_output_is_safe_at_once() {
    let mut b = armed(1000, 3);
    tick(&mut b, &[command(100, 0.2, 0)]);
    let (_, t, _) = tick(&mut b, &[]);
    assert_eq!(t.safe_state, SAFE_NONE);
    tick(&mut b, &[]);
    let (_, t, sent) = tick(&mut b, &[]); // the 3rd silent tick
    assert_eq!(
        sent,
        [Message::Fault(Fault {
            code: FAULT_WATCHDOG,
            tick: 103
        })]
    );
    assert_eq!(
        (t.safe_state, t.u_vcm_applied_v, t.misses_total),
        (SAFE_COAST, 0.0, 3)
    );
    let (s, _, _) = tick(&mut b, &[]);
    let want = STATUS_WATCHDOG_TRIPPED | STATUS_FAULT_LATCHED | STATUS_SAFE_STATE;
    assert_eq!(s.status & want, want);
}

#[test]
fn a_safe_state_request_latches_a_host_request_fault() {
    let mut b = armed(1000, 1000);
    let mut out = Outbox::new();
    b.begin_tick(0, &mut out);
    let got = send(&mut b, command(100, 0.1, FLAG_SAFE_STATE_REQUEST));
    assert_eq!(
        got,
        [Message::Fault(Fault {
            code: FAULT_HOST_REQUEST,
            tick: 100
        })]
    );
    let t = b.end_tick(TickStamps::default(), &mut out).unwrap();
    assert_eq!((t.safe_state, t.u_vcm_applied_v), (SAFE_COAST, 0.0));
}

fn armed_with_delay(d: u16) -> Board {
    let mut b = board(4, 200);
    assert!(matches!(
        send(&mut b, hello(25_000, 10_000, d))[..],
        [Message::HelloAck(_)]
    ));
    assert!(send(&mut b, Message::Arm(Arm { session_id: 9 })).is_empty());
    b
}

#[test]
fn a_real_time_tick_may_end_once_the_command_due_now_came_and_not_before() {
    // D = 2: ticks 0 and 1 (board ticks 100, 101) have nothing due; tick 2 is due the
    // command for tick 0, and so on.
    let mut b = armed_with_delay(2);
    let mut out = Outbox::new();
    assert!(b.due_arrived(), "between ticks nothing is due");
    for k in 0..6u32 {
        b.begin_tick(0, &mut out);
        out.drain().for_each(drop);
        // Ticks 0 and 1 prime; from tick 2 the command due (for k − 2) came two ticks ago.
        assert!(b.due_arrived(), "tick {k}");
        // The host answers tick k at once.
        send(&mut b, command(100 + k, 0.01, 0));
        b.end_tick(TickStamps::default(), &mut out).unwrap();
    }
    let c = b.task().unwrap().counts();
    assert_eq!((c.answered, c.missed, c.priming), (4, 0, 2));

    // Ticks 6 and 7 go unanswered; their due commands (for 4 and 5) came.
    for k in 6..8 {
        b.begin_tick(0, &mut out);
        assert!(b.due_arrived(), "tick {k}");
        b.end_tick(TickStamps::default(), &mut out).unwrap();
    }
    // Tick 8 waits for 6's; a later one (for 7) proves it lost on a FIFO link.
    b.begin_tick(0, &mut out);
    assert!(!b.due_arrived(), "tick 8: the command for 6 never came");
    send(&mut b, command(107, 0.01, 0));
    assert!(b.due_arrived(), "a command for 7 settles 6's as lost");
    let truth = b.end_tick(TickStamps::default(), &mut out).unwrap();
    assert_eq!(
        (truth.seq, truth.miss),
        (8, 1),
        "tick 8 had nothing to apply"
    );
}

#[test]
fn between_two_ticks_a_command_for_the_tick_to_come_is_refused_and_an_earlier_one_kept() {
    let mut b = armed_with_delay(1);
    let mut out = Outbox::new();
    b.begin_tick(0, &mut out);
    b.end_tick(TickStamps::default(), &mut out).unwrap();
    // Between tick 0 and tick 1 (board ticks 100 and 101): 101 is not sampled yet.
    send(&mut b, command(101, 0.02, 0));
    assert_eq!(b.task().unwrap().counts().unexpected, 1);
    // The command for tick 0 arriving now is still in time for tick 1, where it acts.
    send(&mut b, command(100, 0.01, 0));
    let (_, truth, _) = tick(&mut b, &[]);
    assert_eq!((truth.seq, truth.miss), (1, 0));
    assert_eq!(truth.u_vcm_applied_v, 0.01);
    assert_eq!(b.task().unwrap().counts().unexpected, 1);
}
