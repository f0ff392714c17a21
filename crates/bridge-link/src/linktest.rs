//! The link measurement a bridge runs before it arms (as libfranka's communication
//! test): N `Hello` frames, one at a time, each round trip measured on the host's
//! monotonic clock, a ping without an answer within its timeout counted as lost; then
//! the delay D that the measured link needs, and whether an asked D fits it.
//!
//! A board answers every `Hello` while it is unarmed with a `HelloAck` echoing the
//! session id. `Hello` carries no sequence number, so a late answer cannot be told from
//! the answer to the next ping: after a lost ping the test waits one more timeout,
//! discarding what comes (counted as `late`), before it sends the next, so that a late
//! answer is never measured as a short round trip of the next ping.

use std::fmt;
use std::io;
use std::net::SocketAddr;
use std::time::Duration;

use dsa_protocol::{peek_reject, Frame, Hello, Message, Reject, SoftwareVersion, MAX_FRAME_LEN};
use node_runtime::clock::monotonic_ns;
use node_runtime::fmt::fmt_ns;
use node_runtime::stats::{latency_histogram, LatencyStats};
use node_runtime::timing::MAX_DELAY_PERIODS;
use node_runtime::WaitMode;

use crate::endpoint::{decode_received, Endpoint};

/// What the link test sends and how long it waits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkTestConfig {
    /// Pings to send. Default 1000. At least 1; 1000 or more for a meaningful p99.9.
    pub pings: u32,
    /// How long one ping waits for its answer before it counts as lost. Default 10 ms.
    /// More than 0.
    pub timeout: Duration,
    /// The `Hello` every ping sends (its session id is the one the answers must echo).
    pub hello: Hello,
    /// How to wait for each answer: `event` (the default) sleeps in `poll(2)`; `spin`
    /// busy-polls; `yield` polls and gives the CPU up between polls. A bridge measures
    /// the link the way its armed loop will use it: sleeping adds the scheduler's
    /// wake-up (tens of µs on a VM) to every round trip.
    pub wait: WaitMode,
}

impl LinkTestConfig {
    /// The defaults, for a `Hello` of this session and contract.
    pub fn new(session_id: u64, ts_ns: u32, td_ns: u32, delay_periods: u16) -> LinkTestConfig {
        LinkTestConfig {
            pings: 1000,
            timeout: Duration::from_millis(10),
            wait: WaitMode::Event,
            hello: Hello {
                session_id,
                ts_ns,
                td_ns,
                delay_periods,
                software: SoftwareVersion {
                    major: env!("CARGO_PKG_VERSION_MAJOR").parse().unwrap_or(0),
                    minor: env!("CARGO_PKG_VERSION_MINOR").parse().unwrap_or(0),
                    patch: env!("CARGO_PKG_VERSION_PATCH").parse().unwrap_or(0),
                },
            },
        }
    }

    /// Checks the ranges documented on each field.
    pub fn validate(&self) -> Result<(), LinkTestError> {
        if self.pings == 0 {
            return Err(LinkTestError::NoPings);
        }
        if self.timeout.is_zero() {
            return Err(LinkTestError::ZeroTimeout);
        }
        Ok(())
    }
}

/// What the link test measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkTestResult {
    /// Pings sent.
    pub sent: u32,
    /// Pings without an answer within the timeout.
    pub lost: u32,
    /// Answers that came after their ping's timeout (discarded, not measured).
    pub late: u32,
    /// Datagrams that were not an answer to our `Hello` (another session, another
    /// sender, another kind, undecodable): ignored.
    pub ignored: u32,
    /// Round trips of the answered pings, ns (`rtt.count` of them).
    pub rtt: LatencyStats,
}

/// Why the link test could not run or finish.
#[derive(Debug, thiserror::Error)]
pub enum LinkTestError {
    /// `pings` is 0.
    #[error("pings = 0: nothing to measure; allowed: 1 or more")]
    NoPings,
    /// `timeout` is 0.
    #[error("timeout = 0 s: every ping would be lost; allowed: more than 0")]
    ZeroTimeout,
    /// The board refused the `Hello`: its reason and both protocol versions.
    #[error(
        "the board refused the link test's Hello: {}; the board speaks {}.{} (schema \
         {:#010x}), it read {}.{} (schema {:#010x}) in our Hello",
        reason_text(.0), .0.sender.major, .0.sender.minor, .0.sender.schema_hash,
        .0.received.major, .0.received.minor, .0.received.schema_hash
    )]
    Rejected(Reject),
    /// The socket failed.
    #[error("link test: UDP {op} failed: {source}")]
    Io {
        /// `send` or `recv`.
        op: &'static str,
        /// The kernel's error.
        source: io::Error,
    },
}

/// A reject's reason by name, or by number for a code this version does not know.
fn reason_text(reject: &Reject) -> String {
    match reject.reason() {
        Ok(reason) => format!("{reason:?}"),
        Err(code) => format!("reason code {code} (unknown to this version)"),
    }
}

/// Runs the link test against `board` through `endpoint` (which nothing else may read
/// meanwhile). Waits for each answer as `config.wait` says; takes at most about
/// `pings × timeout` plus one timeout per lost ping.
pub fn run_link_test(
    endpoint: &Endpoint,
    board: SocketAddr,
    config: &LinkTestConfig,
) -> Result<LinkTestResult, LinkTestError> {
    config.validate()?;
    let mut histogram = latency_histogram();
    let mut out = [0u8; MAX_FRAME_LEN];
    let mut buf = [0u8; MAX_FRAME_LEN];
    let hello = Frame::new(Message::Hello(config.hello));
    let session = config.hello.session_id;
    let timeout_ns = config.timeout.as_nanos().min(u64::MAX as u128) as u64;
    let mut result = LinkTestResult {
        sent: 0,
        lost: 0,
        late: 0,
        ignored: 0,
        rtt: LatencyStats::default(),
    };
    let io = |op| move |source| LinkTestError::Io { op, source };
    for _ in 0..config.pings {
        let sent_ns = monotonic_ns();
        endpoint
            .send_frame(&hello, &mut out, board)
            .map_err(io("send"))?;
        result.sent += 1;
        let deadline = sent_ns.saturating_add(timeout_ns);
        let answered = loop {
            match next_answer(endpoint, &mut buf, board, session, deadline, config.wait)? {
                Answer::Ack(at_ns) => break Some(at_ns),
                Answer::Other => result.ignored += 1,
                Answer::Timeout => break None,
            }
        };
        match answered {
            Some(at_ns) => {
                histogram.saturating_record(at_ns.saturating_sub(sent_ns).max(1));
            }
            None => {
                result.lost += 1;
                // Quarantine: anything that answers now is the lost ping's late answer.
                let until = monotonic_ns().saturating_add(timeout_ns);
                loop {
                    match next_answer(endpoint, &mut buf, board, session, until, config.wait)? {
                        Answer::Ack(_) => result.late += 1,
                        Answer::Other => result.ignored += 1,
                        Answer::Timeout => break,
                    }
                }
            }
        }
    }
    result.rtt = LatencyStats::of(&histogram);
    Ok(result)
}

enum Answer {
    /// A `HelloAck` of our session from the board, received at this time.
    Ack(u64),
    /// Anything else.
    Other,
    /// Nothing before the deadline.
    Timeout,
}

fn next_answer(
    endpoint: &Endpoint,
    buf: &mut [u8; MAX_FRAME_LEN],
    board: SocketAddr,
    session: u64,
    deadline_ns: u64,
    wait: WaitMode,
) -> Result<Answer, LinkTestError> {
    loop {
        let got = endpoint
            .recv(buf)
            .map_err(|source| LinkTestError::Io { op: "recv", source })?;
        if let Some((len, from)) = got {
            let at_ns = monotonic_ns();
            if from != board {
                return Ok(Answer::Other);
            }
            return match decode_received(buf, len) {
                Ok(Frame {
                    message: Message::HelloAck(ack),
                    ..
                }) if ack.session_id == session => Ok(Answer::Ack(at_ns)),
                Ok(Frame {
                    message: Message::Reject(reject),
                    ..
                }) if reject.session_id == session || reject.session_id == 0 => {
                    Err(LinkTestError::Rejected(reject))
                }
                Ok(_) => Ok(Answer::Other),
                Err(_) => match peek_reject(&buf[..len.min(MAX_FRAME_LEN)]) {
                    // A board of another version refusing us still says why.
                    Some(reject) if len <= MAX_FRAME_LEN => Err(LinkTestError::Rejected(reject)),
                    _ => Ok(Answer::Other),
                },
            };
        }
        let now = monotonic_ns();
        if now >= deadline_ns {
            return Ok(Answer::Timeout);
        }
        if wait != WaitMode::Event {
            wait.pause();
            continue;
        }
        endpoint
            .wait_readable(Duration::from_nanos(deadline_ns - now))
            .map_err(|source| LinkTestError::Io { op: "poll", source })?;
    }
}

/// The smallest D ≥ 0 with `rtt_p999_ns + servo_compute_ns ≤ td_ns + D·ts_ns`: whole
/// sample periods of extra delay the link needs for the command of tick k to reach the
/// board by t_k + Td + D·Ts in all but 1 ‰ of the ticks. `u32::MAX` if no D does
/// (`ts_ns` = 0 with a need above `td_ns`, or a D beyond u32).
pub fn required_delay_periods(
    rtt_p999_ns: u64,
    servo_compute_ns: u64,
    ts_ns: u64,
    td_ns: u64,
) -> u32 {
    let need = rtt_p999_ns.saturating_add(servo_compute_ns);
    if need <= td_ns {
        return 0;
    }
    if ts_ns == 0 {
        return u32::MAX;
    }
    let periods = (need - td_ns).div_ceil(ts_ns);
    u32::try_from(periods).unwrap_or(u32::MAX)
}

/// The numbers of the delay check: a measured link, a controller's compute time and a
/// timing contract.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DelayBudget {
    /// The link's round trip, 99.9th percentile, ns ([`LinkTestResult::rtt`]).
    pub rtt_p999_ns: u64,
    /// The controller's compute time from sample to command, ns (its own p99.9).
    pub servo_compute_ns: u64,
    /// The sample period Ts, ns.
    pub ts_ns: u64,
    /// The computation delay Td, ns.
    pub td_ns: u64,
}

impl DelayBudget {
    /// [`required_delay_periods`] of these numbers.
    pub fn required_delay_periods(&self) -> u32 {
        required_delay_periods(
            self.rtt_p999_ns,
            self.servo_compute_ns,
            self.ts_ns,
            self.td_ns,
        )
    }

    /// Whether an asked D gives the link enough time, and why.
    pub fn fits(&self, delay_periods: u32) -> DelayVerdict {
        let need_ns = self.rtt_p999_ns.saturating_add(self.servo_compute_ns);
        let budget_ns = self
            .td_ns
            .saturating_add(u64::from(delay_periods).saturating_mul(self.ts_ns));
        DelayVerdict {
            budget: *self,
            delay_periods,
            required: self.required_delay_periods(),
            need_ns,
            budget_ns,
            fits: need_ns <= budget_ns,
        }
    }
}

/// [`DelayBudget::fits`]'s answer; its `Display` is the explanation, with the numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DelayVerdict {
    /// The numbers it was judged on.
    pub budget: DelayBudget,
    /// The D asked for.
    pub delay_periods: u32,
    /// The smallest D that fits.
    pub required: u32,
    /// Round trip p99.9 plus compute, ns.
    pub need_ns: u64,
    /// Td + D·Ts, ns.
    pub budget_ns: u64,
    /// `need_ns <= budget_ns`.
    pub fits: bool,
}

impl fmt::Display for DelayVerdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let b = &self.budget;
        let (verdict, relation) = if self.fits {
            ("fits", "≤")
        } else {
            ("does not fit", ">")
        };
        write!(
            f,
            "D = {} {verdict}: round trip p99.9 {} + compute {} = {} {relation} Td {} + {}·Ts {} = {}",
            self.delay_periods,
            fmt_ns(b.rtt_p999_ns),
            fmt_ns(b.servo_compute_ns),
            fmt_ns(self.need_ns),
            fmt_ns(b.td_ns),
            self.delay_periods,
            fmt_ns(b.ts_ns),
            fmt_ns(self.budget_ns),
        )?;
        if self.required == u32::MAX {
            write!(f, "; no D fits")
        } else if self.required > MAX_DELAY_PERIODS {
            write!(
                f,
                "; the smallest D that fits is {}, beyond the contract's {MAX_DELAY_PERIODS}: \
                 no D the loop can run fits",
                self.required
            )
        } else {
            write!(f, "; the smallest D that fits is {}", self.required)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn required_d_is_zero_when_td_alone_covers_the_round_trip() {
        assert_eq!(required_delay_periods(4_000, 5_000, 25_000, 10_000), 0);
        assert_eq!(
            required_delay_periods(5_000, 5_000, 25_000, 10_000),
            0,
            "equal fits"
        );
    }

    #[test]
    fn required_d_is_the_ceiling_of_the_excess_over_td_in_periods() {
        // 10 001 ns over Td: one period.
        assert_eq!(required_delay_periods(15_001, 5_000, 25_000, 10_000), 1);
        // Exactly Td + 3·Ts: 3; one ns more: 4.
        assert_eq!(required_delay_periods(80_000, 5_000, 25_000, 10_000), 3);
        assert_eq!(required_delay_periods(80_001, 5_000, 25_000, 10_000), 4);
        // A 66 µs Ethernet round trip with 2 µs of compute at 40 kHz, Td 10 µs: 3.
        assert_eq!(required_delay_periods(66_000, 2_000, 25_000, 10_000), 3);
    }

    #[test]
    fn required_d_saturates_when_no_d_can_fit() {
        assert_eq!(required_delay_periods(1, 1, 0, 0), u32::MAX);
        assert_eq!(required_delay_periods(u64::MAX, 1, 1, 0), u32::MAX);
    }

    #[test]
    fn the_verdict_names_every_number_and_the_smallest_d() {
        let budget = DelayBudget {
            rtt_p999_ns: 66_000,
            servo_compute_ns: 2_000,
            ts_ns: 25_000,
            td_ns: 10_000,
        };
        let no = budget.fits(2);
        assert!(!no.fits);
        assert_eq!((no.need_ns, no.budget_ns, no.required), (68_000, 60_000, 3));
        assert_eq!(
            no.to_string(),
            "D = 2 does not fit: round trip p99.9 66.0 µs + compute 2.00 µs = 68.0 µs > \
             Td 10.0 µs + 2·Ts 25.0 µs = 60.0 µs; the smallest D that fits is 3"
        );
        let yes = budget.fits(3);
        assert!(yes.fits);
        assert_eq!(yes.budget_ns, 85_000);
        assert!(yes.to_string().starts_with("D = 3 fits: "), "{yes}");
        // fits(D) agrees with required_delay_periods at every D around it.
        for d in 0..10 {
            assert_eq!(
                budget.fits(d).fits,
                d >= budget.required_delay_periods(),
                "D = {d}"
            );
        }
    }

    #[test]
    fn a_link_that_needs_more_than_the_contracts_d_is_told_so_not_asked_for_it() {
        // 234.6 µs + 10 µs over Td: 10 periods, beyond D ≤ 8.
        let slow = DelayBudget {
            rtt_p999_ns: 234_600,
            servo_compute_ns: 10_000,
            ts_ns: 25_000,
            td_ns: 10_000,
        }
        .fits(2);
        assert_eq!(slow.required, 10);
        assert!(
            slow.to_string().ends_with(
                "the smallest D that fits is 10, beyond the contract's 8: no D the loop can \
                 run fits"
            ),
            "{slow}"
        );
        // Exactly 8 is named as the D to run.
        let edge = DelayBudget {
            rtt_p999_ns: 210_000 - 5_000,
            servo_compute_ns: 5_000,
            ts_ns: 25_000,
            td_ns: 10_000,
        }
        .fits(2);
        assert_eq!(edge.required, 8);
        assert!(
            edge.to_string().ends_with("the smallest D that fits is 8"),
            "{edge}"
        );
    }

    #[test]
    fn a_config_without_pings_or_timeout_is_refused() {
        let mut c = LinkTestConfig::new(1, 25_000, 10_000, 3);
        assert!(c.validate().is_ok());
        c.pings = 0;
        assert_eq!(
            c.validate().unwrap_err().to_string(),
            "pings = 0: nothing to measure; allowed: 1 or more"
        );
        c.pings = 1;
        c.timeout = Duration::ZERO;
        assert!(matches!(c.validate(), Err(LinkTestError::ZeroTimeout)));
    }
}
