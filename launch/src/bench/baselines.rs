//! The two baselines our loop is compared with: the machine's timer floor (the plant's
//! own pacer with no IPC) and a raw iceoryx2 ping-pong with the loop's messages; and
//! whether they can be trusted.

use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::Duration;

use loop_ipc::services::create_node;
use loop_ipc::{PlantPorts, ServoPorts};
use node_runtime::clock::monotonic_ns;
use node_runtime::procs::{Child, Options, Stderr};
use node_runtime::rt::{apply, RtArgs};
use serde::Serialize;
use wire::{Command, Instance, PositionSample};

use super::{histogram, BenchArgs, Pacing, TS_NS};

/// A tick later than this is a stall of the machine, not a latency: a baseline that saw
/// one cannot be compared with a run that did not (400 periods).
pub const STALL_NS: u64 = 10_000_000;
/// Fewest pings a valid ping-pong baseline answers, as a fraction of those sent.
pub const MIN_ANSWERED_FRACTION: f64 = 0.99;

/// The pong side of the raw ping-pong: answers every ping at once, busy-polling. It opens
/// the servo's ports ([`ServoPorts`]) and uses its sample subscriber and command
/// publisher bare (no event notified, nothing but the receive and the send).
pub fn echo_main(args: &[std::ffi::OsString]) -> std::process::ExitCode {
    let inst = args
        .get(1)
        .and_then(|a| a.to_str())
        .and_then(|a| Instance::new(a).ok());
    let cpu = args
        .get(2)
        .and_then(|a| a.to_str())
        .and_then(|a| a.parse().ok());
    let Some(inst) = inst else {
        eprintln!("iox-echo: usage: iox-echo INSTANCE [CPU]");
        return std::process::ExitCode::from(2);
    };
    apply(&RtArgs {
        cpu,
        ..Default::default()
    });
    let stop = match node_shell::stop_flag() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("iox-echo: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let r = (|| -> Result<(), loop_ipc::IpcError> {
        let node = create_node("echo", &inst)?;
        let mut ports = ServoPorts::open(node, &inst, false)?;
        ports.become_ready()?;
        let sub = ports.sample_subscriber();
        let publ = ports
            .command_publisher()
            .expect("become_ready creates the command publisher");
        let mut idle: u64 = 0;
        while !stop.load(Ordering::Relaxed) {
            match sub.receive() {
                Ok(Some(s)) => {
                    idle = 0;
                    let received_ns = monotonic_ns();
                    let seq = s.seq;
                    let last = s.flags & wire::FLAG_LAST != 0;
                    drop(s);
                    // Stamped as the servo stamps its commands: when it had the sample,
                    // and just before the send.
                    let _ = publ.send_copy(Command {
                        seq,
                        received_ns,
                        sent_ns: monotonic_ns(),
                        ..Default::default()
                    });
                    if last {
                        break;
                    }
                }
                _ => {
                    idle += 1;
                    if idle > 200_000_000 {
                        break;
                    }
                    core::hint::spin_loop();
                }
            }
        }
        Ok(())
    })();
    match r {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("iox-echo: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

pub(super) fn pingpong(
    a: &BenchArgs,
    td_ns: u64,
    pacing: Pacing,
    exe: &Path,
) -> anyhow::Result<PingPong> {
    let inst = Instance::new(&format!("bench-raw-{}", std::process::id()))?;
    let node = create_node("ping", &inst)?;
    // The plant's ports, used bare: the sample publisher and the command subscriber.
    let ports = PlantPorts::open(&node, &inst, false)?;
    let (sub, publ) = (&ports.command_sub, &ports.sample_pub);
    // The echo's stdout in a folder of its own (it prints nothing there), removed at once
    // (the echo keeps its open file); its errors on ours. Killed and reaped on drop,
    // whatever path this function takes.
    let logs = std::env::temp_dir().join(format!("launch-bench-echo-{}", std::process::id()));
    std::fs::create_dir_all(&logs)?;
    let args = [
        "iox-echo".to_string(),
        inst.to_string(),
        a.cpu_servo.to_string(),
    ];
    let opts = Options {
        stderr: Stderr::Inherit,
        ..Options::default()
    };
    let child = Child::spawn_with(exe, &args, &logs, "iox-echo", opts);
    let _ = std::fs::remove_dir_all(&logs);
    let mut child = child?;
    let t_ready = monotonic_ns();
    while !ports.servo_present() {
        if monotonic_ns() - t_ready > 20_000_000_000 {
            anyhow::bail!("the echo process did not come up");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let _ = ports.update_connections();
    let mut h = histogram();
    let mut legs = Legs::new();
    let n = (a.pingpong_seconds * 1e9 / TS_NS as f64) as u64;
    let mut late = 0;
    let mut stall_ns = 0;
    let mut pacer = pacing.pacer();
    for k in 0..n {
        let tick = pacer.wait(k);
        let deadline = tick.deadline_ns;
        stall_ns = stall_ns.max(tick.wake_ns - deadline);
        let published = monotonic_ns();
        let _ = publ.send_copy(PositionSample {
            seq: k,
            published_ns: published,
            flags: if k + 1 == n { wire::FLAG_LAST } else { 0 },
            ..Default::default()
        });
        let sent = monotonic_ns();
        let give_up = deadline + 10 * TS_NS;
        loop {
            if let Ok(Some(c)) = sub.receive() {
                if c.seq == k {
                    let arrival = monotonic_ns();
                    h.saturating_record((arrival - published).max(1));
                    legs.record(published, c.received_ns, c.sent_ns, arrival);
                    // The loop's rule: Td from the send of the ping (or from the
                    // deadline, were the send early).
                    late += u64::from(arrival > deadline.max(sent) + td_ns);
                    break;
                }
                continue;
            }
            if monotonic_ns() > give_up {
                late += 1;
                break;
            }
            core::hint::spin_loop();
        }
    }
    // The echo ends at the last ping; one that missed it is killed at the limit (the
    // figures are taken already).
    let _ = child.wait(Duration::from_secs(20));
    Ok(PingPong {
        legs,
        round_trip: h,
        sent: n,
        late,
        max_lateness_ns: stall_ns,
    })
}

/// The round trip's three legs, as the loop's report splits it: ping published → pong
/// side has it (`out`), → its stamp before the send (`turn`), → the ping side has the
/// pong (`back`).
pub(super) struct Legs {
    pub(super) out: hdrhistogram::Histogram<u64>,
    pub(super) turn: hdrhistogram::Histogram<u64>,
    pub(super) back: hdrhistogram::Histogram<u64>,
}

impl Legs {
    fn new() -> Self {
        Self {
            out: histogram(),
            turn: histogram(),
            back: histogram(),
        }
    }

    fn record(&mut self, published: u64, received: u64, sent: u64, arrival: u64) {
        // The two processes read one clock (CLOCK_MONOTONIC): the stamps are ordered.
        self.out
            .saturating_record(received.saturating_sub(published).max(1));
        self.turn
            .saturating_record(sent.saturating_sub(received).max(1));
        self.back
            .saturating_record(arrival.saturating_sub(sent).max(1));
    }
}

/// What the raw ping-pong measured.
pub(super) struct PingPong {
    pub(super) legs: Legs,
    pub(super) round_trip: hdrhistogram::Histogram<u64>,
    pub(super) sent: u64,
    pub(super) late: u64,
    pub(super) max_lateness_ns: u64,
}

/// Whether the baselines can be compared with our loop.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Validity {
    /// True when every baseline can be trusted.
    pub valid: bool,
    /// Why not, one line each (empty when valid).
    pub reasons: Vec<String>,
}

/// A baseline cannot be trusted when the machine stalled under it (a tick more than
/// [`STALL_NS`] late: one such stall makes a fifth of a 10 s floor late, as a run of
/// this bench once showed) or when the ping-pong answered fewer than
/// [`MIN_ANSWERED_FRACTION`] of its pings (its percentiles then describe the few that
/// came back, not the transport).
pub(super) fn validity(
    floor: &hdrhistogram::Histogram<u64>,
    floor_ticks: u64,
    pp: &PingPong,
) -> Validity {
    let mut reasons = Vec::new();
    if floor_ticks == 0 || floor.is_empty() {
        reasons.push("the timer floor recorded no tick".to_string());
    } else if floor.max() > STALL_NS {
        reasons.push(format!(
            "the machine stalled during the timer floor: one tick woke {:.1} ms late (more than {} ms)",
            floor.max() as f64 / 1e6,
            STALL_NS / 1_000_000
        ));
    }
    if pp.max_lateness_ns > STALL_NS {
        reasons.push(format!(
            "the machine stalled during the raw ping-pong: one ping went out {:.1} ms late",
            pp.max_lateness_ns as f64 / 1e6
        ));
    }
    let answered = pp.round_trip.len();
    if (answered as f64) < MIN_ANSWERED_FRACTION * pp.sent as f64 {
        reasons.push(format!(
            "the raw ping-pong answered {answered} of {} pings ({:.2} %, fewer than {:.0} %)",
            pp.sent,
            100.0 * answered as f64 / pp.sent.max(1) as f64,
            100.0 * MIN_ANSWERED_FRACTION
        ));
    }
    Validity {
        valid: reasons.is_empty(),
        reasons,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pingpong_with(answered: u64, sent: u64, worst_ns: u64) -> PingPong {
        let mut h = histogram();
        for _ in 0..answered {
            h.saturating_record(3_000);
        }
        PingPong {
            legs: Legs::new(),
            round_trip: h,
            sent,
            late: sent - answered,
            max_lateness_ns: worst_ns,
        }
    }

    fn floor_with(worst_ns: u64) -> hdrhistogram::Histogram<u64> {
        let mut h = histogram();
        for _ in 0..1000 {
            h.saturating_record(200);
        }
        h.saturating_record(worst_ns);
        h
    }

    #[test]
    fn clean_baselines_are_valid() {
        let v = validity(
            &floor_with(40_000),
            1001,
            &pingpong_with(199_000, 200_000, 40_000),
        );
        assert_eq!(
            v,
            Validity {
                valid: true,
                reasons: vec![]
            }
        );
    }

    #[test]
    fn a_ping_pong_that_answered_too_few_pings_is_invalid_and_says_how_many() {
        // The figure the issue saw on a host where a past-target clock_nanosleep costs a
        // period: 1,825 answers of 200,000.
        let v = validity(
            &floor_with(40_000),
            1001,
            &pingpong_with(1_825, 200_000, 40_000),
        );
        assert!(!v.valid);
        assert_eq!(
            v.reasons,
            vec!["the raw ping-pong answered 1825 of 200000 pings (0.91 %, fewer than 99 %)"]
        );
    }

    #[test]
    fn a_stall_under_a_baseline_makes_it_invalid() {
        let v = validity(
            &floor_with(100_000_000),
            1001,
            &pingpong_with(200_000, 200_000, 0),
        );
        assert!(!v.valid);
        assert!(
            v.reasons[0].starts_with(
                "the machine stalled during the timer floor: one tick woke 100.0 ms late"
            ),
            "{:?}",
            v.reasons
        );
        let v = validity(
            &floor_with(0),
            1001,
            &pingpong_with(200_000, 200_000, 12_000_000),
        );
        assert!(
            v.reasons[0].contains("during the raw ping-pong"),
            "{:?}",
            v.reasons
        );
    }
}
