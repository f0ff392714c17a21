//! The link test against a tiny echo board in a thread.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use bridge_link::{run_link_test, DelayBudget, LinkTestConfig, LinkTestError};
use dsa_protocol::{
    decode, Frame, HelloAck, Message, ProtocolId, Reject, RejectReason, SoftwareVersion,
    MAX_FRAME_LEN,
};

use crate::rig::loopback;

/// What the echo board does with the i-th `Hello` (from 0).
#[derive(Clone, Copy)]
enum Reply {
    Ack,
    Silent,
    After(Duration),
    Refuse,
}

struct Echo {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<u32>>,
}

impl Echo {
    /// A board that answers the i-th `Hello` as `policy(i)` says.
    fn start(policy: impl Fn(u32) -> Reply + Send + 'static) -> Echo {
        let ep = loopback();
        let addr = ep.local_addr();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut buf = [0u8; MAX_FRAME_LEN];
            let mut out = [0u8; MAX_FRAME_LEN];
            let mut hellos = 0;
            while !flag.load(Ordering::Relaxed) {
                let _ = ep.wait_readable(Duration::from_millis(10));
                while let Some((len, from)) = ep.recv(&mut buf).unwrap() {
                    let Ok(Frame {
                        message: Message::Hello(h),
                        ..
                    }) = decode(&buf[..len])
                    else {
                        continue;
                    };
                    let i = hellos;
                    hellos += 1;
                    let ack = Message::HelloAck(HelloAck {
                        board_id: *b"ECHO-BOARD-00001",
                        session_id: h.session_id,
                        ts_ns: h.ts_ns,
                        td_ns: h.td_ns,
                        delay_periods: h.delay_periods,
                        software: SoftwareVersion {
                            major: 9,
                            minor: 9,
                            patch: 9,
                        },
                    });
                    let answer = match policy(i) {
                        Reply::Ack => ack,
                        Reply::Silent => continue,
                        Reply::After(wait) => {
                            std::thread::sleep(wait);
                            ack
                        }
                        Reply::Refuse => Message::Reject(Reject {
                            session_id: h.session_id,
                            reason_code: RejectReason::SchemaMismatch as u16,
                            sender: ProtocolId {
                                schema_hash: 0x1234_5678,
                                ..ProtocolId::OURS
                            },
                            received: ProtocolId::OURS,
                        }),
                    };
                    ep.send_frame(&Frame::new(answer), &mut out, from).unwrap();
                }
            }
            hellos
        });
        Echo {
            addr,
            stop,
            thread: Some(thread),
        }
    }

    /// Stops it; the number of `Hello`s it received.
    fn stop(mut self) -> u32 {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().unwrap().join().unwrap()
    }
}

impl Drop for Echo {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn config(pings: u32, timeout: Duration) -> LinkTestConfig {
    let mut c = LinkTestConfig::new(0xFEED, 25_000, 10_000, 3);
    c.pings = pings;
    c.timeout = timeout;
    c
}

#[test]
fn every_answered_ping_is_one_measured_round_trip() {
    let echo = Echo::start(|_| Reply::Ack);
    let host = loopback();
    // A generous timeout: on a busy machine an answer is slow, not lost.
    let r = run_link_test(&host, echo.addr, &config(300, Duration::from_secs(5))).unwrap();
    assert_eq!(echo.stop(), 300, "one Hello per ping");
    assert_eq!((r.sent, r.lost, r.late, r.ignored), (300, 0, 0, 0));
    assert_eq!(r.rtt.count, 300);
    let s = r.rtt;
    assert!(
        0 < s.p50_ns && s.p50_ns <= s.p99_ns && s.p99_ns <= s.p999_ns && s.p999_ns <= s.max_ns,
        "{s:?}"
    );
    // The verdict takes the measured p99.9 as it is.
    let budget = DelayBudget {
        rtt_p999_ns: s.p999_ns,
        servo_compute_ns: 2_000,
        ts_ns: 25_000,
        td_ns: 10_000,
    };
    let d = budget.required_delay_periods();
    assert!(budget.fits(d).fits && (d == 0 || !budget.fits(d - 1).fits));
}

#[test]
fn unanswered_pings_are_lost_and_not_measured() {
    // Every 4th Hello gets no answer: 5 of 20.
    let echo = Echo::start(|i| {
        if i % 4 == 3 {
            Reply::Silent
        } else {
            Reply::Ack
        }
    });
    let host = loopback();
    let r = run_link_test(&host, echo.addr, &config(20, Duration::from_millis(300))).unwrap();
    assert_eq!(echo.stop(), 20);
    assert_eq!((r.sent, r.lost, r.late), (20, 5, 0));
    assert_eq!(r.rtt.count, 15);
}

#[test]
fn an_answer_after_its_timeout_is_late_and_never_measured_as_the_next_ping() {
    // Ping 2 is answered 1.5 timeouts after it was sent: inside the quarantine.
    let timeout = Duration::from_millis(400);
    let echo = Echo::start(move |i| {
        if i == 2 {
            Reply::After(timeout * 3 / 2)
        } else {
            Reply::Ack
        }
    });
    let host = loopback();
    let r = run_link_test(&host, echo.addr, &config(6, timeout)).unwrap();
    assert_eq!(echo.stop(), 6);
    assert_eq!((r.sent, r.lost, r.late), (6, 1, 1));
    assert_eq!(r.rtt.count, 5);
}

#[test]
fn a_refusal_ends_the_test_naming_both_versions() {
    let echo = Echo::start(|_| Reply::Refuse);
    let host = loopback();
    let err = run_link_test(&host, echo.addr, &config(10, Duration::from_secs(5))).unwrap_err();
    assert!(matches!(err, LinkTestError::Rejected(_)), "{err:?}");
    let text = err.to_string();
    assert!(
        text.contains("refused the link test's Hello: SchemaMismatch;"),
        "{text}"
    );
    assert!(text.contains("schema 0x12345678"), "{text}");
    assert!(text.contains("schema 0xf3948762"), "{text}");
    assert_eq!(echo.stop(), 1, "no ping after the refusal");
}
