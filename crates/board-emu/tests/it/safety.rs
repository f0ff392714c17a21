//! The board's two watchdogs: a command later than D holds the tick, and M misses in a
//! row take the safe state with one `Fault` latched until `Reset`; a host gone silent
//! trips the link watchdog after W ticks, and the outputs are safe at once.

use std::collections::VecDeque;
use std::time::Duration;

use crate::rig::{command_for, virtual_config, Rig, SESSION};
use board_emu::BoardSummary;
use dsa_protocol::messages::{
    status_safe_state_code, FAULT_COMMAND_MISSES, FAULT_WATCHDOG, STATUS_FAULT_LATCHED,
    STATUS_HELD, STATUS_SAFE_STATE, STATUS_WATCHDOG_TRIPPED,
};
use dsa_protocol::{Arm, Fault, Message, Reset, Sample};
use wire::{PlantTruth, SAFE_COAST, SAFE_NONE};

const D: u16 = 1;
const M: u64 = 4;
const LAST_PROMPT: u64 = 20;

/// What the late host of [`late_host`] saw.
struct LateRun {
    summary: BoardSummary,
    rows: Vec<PlantTruth>,
    faults: Vec<Fault>,
    /// The samples between the `Fault` and the `Reset`.
    latched_samples: Vec<Sample>,
    rearmed: bool,
    /// The samples after the second `Arm`.
    after_rearm: Vec<Sample>,
}

/// A host that answers promptly up to sample [`LAST_PROMPT`], then sends each command
/// one tick later than D allows until the board latches a `Fault`, then promptly again;
/// 5 samples after the `Fault` it sends `Reset`, and `Arm` again once the board is quiet.
fn late_host() -> LateRun {
    let mut config = virtual_config(70);
    config.trip_after_misses = Some(M as u32);
    config.loss_timeout_ms = 30;
    let mut rig = Rig::start("late", config);
    rig.hello_arm(D);
    // Phases: prompt answers; each command held until D + 1 samples after its own
    // (one tick later than it may come); after the Fault, prompt again, then Reset.
    let mut held: VecDeque<(u64, Message)> = VecDeque::new();
    let mut faults = Vec::new();
    let mut latched_samples = Vec::new();
    let mut n = 0u64;
    let mut reset_sent_at = None;
    let mut rearmed = false;
    let mut after_rearm = Vec::new();
    while !rig.finished() {
        let Some(m) = rig.recv_within(Duration::from_millis(200)) else {
            if reset_sent_at.is_some() && !rearmed {
                // The board is disarmed and quiet: arm the same session again.
                rig.send(Message::Arm(Arm {
                    session_id: SESSION,
                }));
                rearmed = true;
            }
            continue;
        };
        let s = match m {
            Message::Sample(s) => s,
            Message::Fault(f) => {
                faults.push(f);
                held.clear();
                continue;
            }
            _ => continue,
        };
        let c = command_for(&s, n);
        if faults.is_empty() && n > LAST_PROMPT {
            while held.front().is_some_and(|(at, _)| *at <= n) {
                let (_, c) = held.pop_front().unwrap();
                rig.send(c);
            }
            held.push_back((n + u64::from(D) + 1, c));
        } else {
            rig.send(c);
        }
        if !faults.is_empty() && reset_sent_at.is_none() {
            latched_samples.push(s);
            if latched_samples.len() == 5 {
                rig.send(Message::Reset(Reset {
                    session_id: SESSION,
                }));
                reset_sent_at = Some(n);
            }
        }
        if rearmed {
            after_rearm.push(s);
        }
        n += 1;
    }
    let (summary, rows) = rig.finish();
    LateRun {
        summary,
        rows,
        faults,
        latched_samples,
        rearmed,
        after_rearm,
    }
}

#[test]
fn a_command_later_than_d_holds_then_m_misses_coast_with_the_fault_latched_until_reset() {
    let LateRun {
        summary,
        rows,
        faults,
        latched_samples,
        rearmed,
        after_rearm,
    } = late_host();
    // The first command held past its instant is for tick 21, due at tick 22: ticks
    // 22..=24 hold the last command, the 4th miss in a row (tick 25) coasts.
    let first_miss = LAST_PROMPT + 1 + u64::from(D);
    let trip = first_miss + M - 1;
    let held_u = rows[first_miss as usize - 1].u_vcm_applied_v;
    for k in first_miss..trip {
        let r = &rows[k as usize];
        assert_eq!((r.miss, r.safe_state), (1, SAFE_NONE), "tick {k}");
        assert_eq!(r.u_vcm_applied_v, held_u, "tick {k} holds");
    }
    let r = &rows[trip as usize];
    assert_eq!(
        (r.miss, r.safe_state, r.u_vcm_applied_v, r.u_pzt_applied_v),
        (1, SAFE_COAST, 0.0, 0.0)
    );
    assert_eq!(
        faults,
        [Fault {
            code: FAULT_COMMAND_MISSES,
            tick: trip as u32
        }]
    );
    // The report is latched until Reset; the drive follows coast's own rule, as
    // plant-node's: the prompt commands after the Fault apply again, D ticks on.
    for s in &latched_samples {
        assert_ne!(s.status & STATUS_FAULT_LATCHED, 0, "sample {}", s.tick);
    }
    let first = latched_samples[0];
    assert_eq!(status_safe_state_code(first.status), SAFE_COAST);
    let recovered = latched_samples.last().unwrap();
    assert_eq!(
        recovered.status & (STATUS_SAFE_STATE | STATUS_HELD),
        0,
        "coasting ends with the first command applied again"
    );
    // After Reset and a new Arm: no latch, and the drive applies commands again.
    assert!(rearmed && !after_rearm.is_empty());
    for s in &after_rearm {
        assert_eq!(s.status & STATUS_FAULT_LATCHED, 0, "sample {}", s.tick);
    }
    let last = rows.last().unwrap();
    assert_eq!((last.safe_state, last.miss), (SAFE_NONE, 0));
    let last_sample = after_rearm.last().unwrap();
    assert_eq!(last_sample.status & (STATUS_SAFE_STATE | STATUS_HELD), 0);
    assert_eq!(
        summary.late, 3,
        "commands 21, 22, 23 came after their instants"
    );
    assert_eq!(
        summary.board.withheld, 0,
        "nothing withheld after command misses"
    );
    assert_eq!((summary.board.arms, summary.ticks), (2, 70));
    assert_eq!(
        summary.ticks,
        summary.answered + summary.missed + summary.priming
    );
    assert_eq!(summary.faults.len(), 1);
    assert_eq!(
        (summary.faults[0].name, summary.faults[0].tick),
        ("command-misses", trip as u32)
    );
}

#[test]
fn a_silent_host_trips_the_link_watchdog_after_w_ticks_and_the_outputs_are_safe_at_once() {
    const W: u32 = 10;
    const LAST_ANSWERED: u64 = 15;
    let mut config = virtual_config(30);
    config.watchdog_ticks = W;
    config.trip_after_misses = Some(1000); // M far beyond W: only the link watchdog acts
    config.loss_timeout_ms = 20;
    let mut rig = Rig::start("silent", config);
    rig.hello_arm(0);
    let mut faults = Vec::new();
    let mut samples = Vec::new();
    while !rig.finished() {
        match rig.recv_within(Duration::from_millis(20)) {
            Some(Message::Sample(s)) => {
                if samples.len() as u64 <= LAST_ANSWERED {
                    rig.send(command_for(&s, samples.len() as u64));
                }
                samples.push(s);
            }
            Some(Message::Fault(f)) => faults.push(f),
            _ => {}
        }
    }
    let (summary, rows) = rig.finish();
    // The last datagram came in tick 15; ticks 16..=25 are the W silent ones.
    let trip = LAST_ANSWERED + u64::from(W);
    assert_eq!(
        faults,
        [Fault {
            code: FAULT_WATCHDOG,
            tick: trip as u32
        }]
    );
    let held_u = rows[LAST_ANSWERED as usize].u_vcm_applied_v;
    for k in LAST_ANSWERED + 1..trip {
        let r = &rows[k as usize];
        assert_eq!(
            (r.safe_state, r.u_vcm_applied_v),
            (SAFE_NONE, held_u),
            "tick {k}"
        );
    }
    // At the trip itself, not M = 1000 misses later.
    let r = &rows[trip as usize];
    assert_eq!(
        (r.safe_state, r.u_vcm_applied_v, r.u_pzt_applied_v),
        (SAFE_COAST, 0.0, 0.0)
    );
    assert_eq!(r.misses_total, u64::from(W));
    for s in &samples[trip as usize + 1..] {
        let want = STATUS_WATCHDOG_TRIPPED | STATUS_FAULT_LATCHED | STATUS_SAFE_STATE;
        assert_eq!(s.status & want, want, "sample {}", s.tick);
    }
    assert_eq!(
        (summary.board.link_watchdog_trips, summary.amplifier_trips),
        (1, 1)
    );
    assert_eq!(summary.faults[0].name, "watchdog");
}
