//! The plant task's tests: tick accounting, the watchdog and its safe outputs, the
//! crash stops, the stamps.

use super::*;
use crate::DriveConfig;
use wire::{SAFE_COAST, SAFE_HOLD, SAFE_NONE, SAFE_PARKED, SAFE_RETRACT};

fn plant() -> PlantTask {
    let d = Drive::new(&DriveConfig::default().without_disturbances(), 1).unwrap();
    PlantTask::new(d, true)
}

fn cmd(seq: u64, u: f64) -> Command {
    Command {
        seq,
        u_vcm_v: u,
        ..Default::default()
    }
}

#[test]
fn every_tick_is_answered_or_missed_and_holds_on_a_miss() {
    let mut p = plant();
    tick(&mut p, Some(cmd(0, 0.2)));
    let t = tick(&mut p, None);
    assert_eq!((t.miss, t.u_vcm_applied_v, t.misses_total), (1, 0.2, 1));
    let t = tick(&mut p, Some(cmd(2, f64::NAN)));
    assert_eq!((t.miss, t.u_vcm_applied_v), (1, 0.2));
    let c = p.counts();
    assert_eq!((c.ticks, c.answered, c.missed, c.rejected), (3, 1, 2, 1));
    assert_eq!(c.ticks, c.answered + c.missed);
}

#[test]
fn the_sample_after_a_held_tick_says_so() {
    // FLAG_HELD: the tick before did not apply its due command (a miss, a refused one,
    // the watchdog's safe output); an applied command clears it.
    let mut p = plant_with(|pr| pr.trip_after_misses = 2);
    let held = |p: &mut PlantTask, c: Option<Command>| {
        let s = p.begin_tick(false);
        if let Some(c) = c {
            assert!(p.offer(&Command { seq: s.seq, ..c }, 0));
        }
        p.end_tick(TickStamps::default());
        s.flags & FLAG_HELD != 0
    };
    assert!(!held(&mut p, Some(cmd(0, 0.2))), "the first sample");
    assert!(!held(&mut p, None), "tick 0 applied its command");
    // Tick 2 refuses a NaN: with tick 1's, two misses in a row trip the watchdog.
    assert!(held(&mut p, Some(cmd(0, f64::NAN))), "tick 1 missed");
    // Tick 3 refuses another: the drive coasts.
    let s = p.begin_tick(false);
    assert!(p.offer(
        &Command {
            seq: s.seq,
            ..cmd(0, f64::NAN)
        },
        0
    ));
    let t = p.end_tick(TickStamps::default());
    assert_eq!((s.flags & FLAG_HELD, t.safe_state), (FLAG_HELD, SAFE_COAST));
    // Tick 4's command recovers the drive and applies at once.
    assert!(held(&mut p, Some(cmd(0, 0.1))), "tick 3 coasted");
    assert!(
        !held(&mut p, Some(cmd(0, 0.1))),
        "tick 4 applied its command"
    );
}

#[test]
fn commands_for_other_ticks_are_late_or_unexpected() {
    let mut p = plant();
    p.begin_tick(false);
    p.end_tick(TickStamps::default()); // tick 0 missed
    p.begin_tick(false);
    assert!(!p.offer(&cmd(0, 0.0), 0)); // late: tick 0 was never answered
    assert!(!p.offer(&cmd(5, 0.0), 0)); // unexpected: not sampled yet
    assert!(p.offer(&cmd(1, 0.0), 0));
    assert!(!p.offer(&cmd(1, 0.5), 0)); // unexpected: a second answer to tick 1
    let t = p.end_tick(TickStamps::default());
    assert_eq!(
        (t.miss, t.u_vcm_applied_v),
        (0, 0.0),
        "the first answer acts"
    );
    p.begin_tick(false);
    assert!(!p.offer(&cmd(1, 0.0), 0)); // unexpected: a repeat of an answered tick
    let c = p.counts();
    assert_eq!((c.late, c.unexpected), (1, 3));
}

fn plant_with(f: impl FnOnce(&mut crate::ProtectionConfig)) -> PlantTask {
    let mut cfg = DriveConfig::default().without_disturbances();
    f(&mut cfg.protection);
    PlantTask::new(Drive::new(&cfg, 1).unwrap(), true)
}

fn tick(p: &mut PlantTask, c: Option<Command>) -> PlantTruth {
    p.begin_tick(false);
    if let Some(c) = c {
        assert!(p.offer(&c, 0), "{c:?} answers tick {}", p.tick());
    }
    p.end_tick(TickStamps::default())
}

#[test]
fn coast_after_the_fourth_miss_in_a_row_and_commands_apply_again() {
    let mut p = plant();
    tick(&mut p, Some(cmd(0, 0.3)));
    for k in 1..=3 {
        let t = tick(&mut p, None);
        assert_eq!(
            (t.u_vcm_applied_v, t.safe_state, t.events),
            (0.3, SAFE_NONE, 0),
            "{k}"
        );
    }
    let t = tick(&mut p, None);
    assert_eq!((t.u_vcm_applied_v, t.safe_state), (0.0, SAFE_COAST));
    assert_eq!(
        (t.events, t.watchdog_trips_total),
        (EVENT_WATCHDOG_TRIPPED, 1)
    );
    // The next sample tells the servo.
    assert_eq!(p.begin_tick(false).safe_state, SAFE_COAST);
    assert!(p.offer(&cmd(5, -0.2), 0));
    let t = p.end_tick(TickStamps::default());
    assert_eq!(
        (t.u_vcm_applied_v, t.safe_state, t.events),
        (-0.2, SAFE_NONE, EVENT_RECOVERED)
    );
    let e = p.events();
    assert_eq!(e.len(), 2);
    assert_eq!(
        (e[0].tick, e[0].event, e[0].safe_state),
        (
            4,
            EventBit(EVENT_WATCHDOG_TRIPPED),
            SafeStateCode(SAFE_COAST)
        )
    );
    assert_eq!(
        e[0].cause,
        EventCause::MissedCommands {
            in_a_row: 4,
            last_command_tick: Some(0)
        }
    );
    assert_eq!((e[1].tick, e[1].cause), (5, EventCause::Command));
    let c = p.counts();
    assert_eq!(
        (c.ticks, c.answered, c.missed, c.watchdog_trips),
        (6, 2, 4, 1)
    );
}

#[test]
fn hold_keeps_the_last_command_after_the_trip() {
    let mut p = plant_with(|c| {
        c.safe_output = node_runtime::safety::SafeOutput::Hold;
        c.trip_after_misses = 2;
    });
    tick(&mut p, Some(cmd(0, 0.3)));
    tick(&mut p, None);
    let t = tick(&mut p, None);
    assert_eq!((t.u_vcm_applied_v, t.safe_state), (0.3, SAFE_HOLD));
}

#[test]
fn the_arm_never_passes_a_crash_stop_and_each_impact_is_counted_once() {
    let mut p = plant_with(|c| {
        c.stroke_inner_um = -3.0;
        c.stroke_outer_um = 2.0;
    });
    let mut impacts = vec![];
    // Full VCM voltage outward for 2 ms (it would travel far beyond 2 µm), then inward.
    for k in 0..160u64 {
        let u = if k < 80 { 3.5 } else { -3.5 };
        let t = tick(&mut p, Some(cmd(k, u)));
        let y = p.sample().yv_um;
        let tol = crate::STOP_TOLERANCE_UM;
        assert!(
            (-3.0 - tol..=2.0 + tol).contains(&y),
            "tick {k}: yV {y} µm past a stop"
        );
        if t.events & EVENT_CRASH_STOP != 0 {
            impacts.push(k);
        }
    }
    assert_eq!(impacts.len(), 2, "{impacts:?}");
    assert!(
        impacts[0] < 20 && (80..100).contains(&impacts[1]),
        "{impacts:?}"
    );
    assert_eq!(p.counts().crash_stops, 2);
    let causes: Vec<_> = p.events().iter().map(|e| e.cause).collect();
    assert_eq!(causes, [EventCause::OuterStop, EventCause::InnerStop]);
    // Resting against the stop: the arm is at it, dead.
    assert_eq!(p.drive().at_stop(), Some(crate::Stop::Inner));
    assert!(
        (p.sample().yv_um + 3.0).abs() < 1e-6,
        "{}",
        p.sample().yv_um
    );
}

#[test]
fn retract_drives_to_the_parking_stop_stays_latched_and_a_reset_releases_it() {
    let mut p = plant_with(|c| {
        c.safe_output = node_runtime::safety::SafeOutput::Retract;
        c.trip_after_misses = 1;
        c.stroke_inner_um = -20.0;
    });
    let t = tick(&mut p, None);
    assert_eq!((t.safe_state, t.u_vcm_applied_v), (SAFE_RETRACT, -0.05));
    let mut parked_at = None;
    for k in 1..2_000u64 {
        // The servo is back, but without the reset flag nothing it sends is applied.
        let t = tick(&mut p, Some(cmd(k, 1.0)));
        assert_eq!(t.miss, 0);
        if t.events & EVENT_PARKED != 0 {
            parked_at = Some(k);
            assert_eq!((t.safe_state, t.u_vcm_applied_v), (SAFE_PARKED, 0.0));
            break;
        }
        assert_eq!(t.u_vcm_applied_v, -0.05, "tick {k}");
    }
    let k = parked_at.expect("never parked");
    let t = tick(&mut p, Some(cmd(k + 1, 1.0)));
    assert_eq!((t.safe_state, t.u_vcm_applied_v), (SAFE_PARKED, 0.0));
    let reset = Command {
        flags: CMD_RESET,
        ..cmd(k + 2, 1.0)
    };
    let t = tick(&mut p, Some(reset));
    assert_eq!(
        (t.safe_state, t.u_vcm_applied_v, t.events),
        (SAFE_NONE, 1.0, EVENT_RESET)
    );
    let c = p.counts();
    assert_eq!(
        c.latched,
        k + 1 - 1 + 1,
        "every answered tick from 1 to k + 1 was latched"
    );
    assert_eq!(c.ticks, c.answered + c.missed);
}

#[test]
fn the_stamps_give_lateness_and_round_trip() {
    let mut p = plant();
    let s = p.begin_tick(true);
    assert_eq!(s.flags, FLAG_LOCKSTEP | FLAG_LAST);
    assert!(p.offer(&cmd(0, 0.0), 2_800));
    let t = p.end_tick(TickStamps {
        deadline_ns: 1_000,
        wake_ns: 1_200,
        published_ns: 1_300,
    });
    assert_eq!((t.lateness_ns, t.round_trip_ns), (200, 1_500));
    assert_eq!(t.clock, CLOCK_LOCKSTEP);
}

fn delayed(d: u32) -> PlantTask {
    plant().with_delay_periods(d).unwrap()
}

#[test]
fn over_a_link_delay_d_the_command_for_sample_k_acts_at_tick_k_plus_d() {
    let mut p = delayed(3);
    let mut applied = Vec::new();
    for k in 0..10u64 {
        let s = p.begin_tick(false);
        assert_eq!((s.seq, s.delay_periods), (k, 3));
        assert!(p.offer(&cmd(k, 0.01 * (k + 1) as f64), 100 + k));
        let t = p.end_tick(TickStamps {
            published_ns: 10 * k,
            ..TickStamps::default()
        });
        assert_eq!(t.miss, 0, "tick {k}");
        applied.push(t.u_vcm_applied_v);
        if k >= 3 {
            // Command k − 3 came at 100 + k − 3; its sample went out at 10 (k − 3).
            assert_eq!(t.command_arrival_ns, 100 + k - 3);
            assert_eq!(t.round_trip_ns, 100 + k - 3 - 10 * (k - 3));
        }
    }
    // The first three ticks hold the drive's initial 0 V; then 0.01, 0.02, ...
    let want: Vec<f64> = (0..10)
        .map(|k| if k < 3 { 0.0 } else { 0.01 * (k - 2) as f64 })
        .collect();
    assert_eq!(applied, want);
    let c = p.counts();
    assert_eq!((c.ticks, c.priming, c.answered, c.missed), (10, 3, 7, 0));
    assert_eq!(c.ticks, c.answered + c.missed + c.priming);
}

#[test]
fn over_a_link_delay_a_command_may_come_until_its_tick_and_not_after() {
    let mut p = delayed(2);
    // Tick 0: nothing from the servo yet.
    p.begin_tick(false);
    p.end_tick(TickStamps::default());
    // Tick 1: command 0 arrives one tick late, still within D = 2.
    p.begin_tick(false);
    assert!(p.offer(&cmd(0, 0.1), 0));
    assert!(!p.offer(&cmd(0, 0.9), 0), "a second answer to sample 0");
    assert!(!p.offer(&cmd(2, 0.0), 0), "sample 2 is not taken yet");
    p.end_tick(TickStamps::default());
    // Tick 2: command 0 acts; commands 1 and 2 are not here.
    p.begin_tick(false);
    let t = p.end_tick(TickStamps::default());
    assert_eq!((t.miss, t.u_vcm_applied_v), (0, 0.1));
    // Tick 3: command 1's instant (t_1 + Td + 2 Ts) is now; it never came: a miss.
    p.begin_tick(false);
    let t = p.end_tick(TickStamps::default());
    assert_eq!((t.miss, t.u_vcm_applied_v), (1, 0.1));
    // Tick 4: command 1 comes after its tick: late; command 2 is still in time.
    p.begin_tick(false);
    assert!(!p.offer(&cmd(1, 0.5), 0));
    assert!(p.offer(&cmd(2, 0.2), 0));
    let t = p.end_tick(TickStamps::default());
    assert_eq!((t.miss, t.u_vcm_applied_v), (0, 0.2));
    let c = p.counts();
    assert_eq!(
        (c.priming, c.answered, c.missed, c.late, c.unexpected),
        (2, 2, 1, 1, 2)
    );
}

#[test]
fn a_link_delay_beyond_the_pipeline_is_refused_naming_the_range() {
    let e = plant().with_delay_periods(9).unwrap_err().to_string();
    assert!(e.contains("allowed 0..=8"), "{e}");
    assert_eq!(delayed(8).delay_periods(), 8);
}

#[test]
fn the_safe_state_taken_at_once_applies_at_the_next_tick_and_is_logged_as_forced() {
    let mut p = plant_with(|c| c.trip_after_misses = 1000);
    tick(&mut p, Some(cmd(0, 0.3)));
    assert!(p.take_safe_state_now());
    assert!(!p.take_safe_state_now(), "already safe: nothing more");
    // Far fewer than M misses, yet the next tick coasts.
    let t = tick(&mut p, None);
    assert_eq!((t.safe_state, t.u_vcm_applied_v), (SAFE_COAST, 0.0));
    assert_eq!((t.watchdog_trips_total, p.counts().watchdog_trips), (1, 1));
    let e = p.events();
    assert_eq!((e.len(), e[0].tick, e[0].cause), (1, 1, EventCause::Forced));
    assert_eq!(e[0].safe_state, SafeStateCode(SAFE_COAST));
}

#[test]
fn discarded_pending_commands_are_not_applied_and_their_ticks_miss() {
    let mut p = delayed(2);
    for k in 0..2 {
        p.begin_tick(false);
        assert!(p.offer(&cmd(k, 0.3), 0));
        p.end_tick(TickStamps::default());
    }
    // Commands 0 and 1 wait for ticks 2 and 3; the board's outputs are forced safe.
    p.begin_tick(false);
    assert_eq!(p.discard_pending(), 2);
    let t = p.end_tick(TickStamps::default());
    assert_eq!((t.miss, t.u_vcm_applied_v), (1, 0.0));
    p.begin_tick(false);
    let t = p.end_tick(TickStamps::default());
    assert_eq!(t.miss, 1, "command 1 is gone too");
}
