//! The fault-injection suite (`launch faults`), 20 seeded trials of every case against
//! the real processes. Each trial checks, on its own instance: nothing left running or
//! in shared memory, ticks = answered + missed, the survivors' records complete, the arm
//! inside its stroke, the safe state at the M-th missed command (see
//! `launch::faults`). `launch faults --trials N` runs them longer.
//!
//! The cases run one at a time (the serial lock): each trial is a real-time loop that
//! busy-polls both cores.

use launch::faults::{render_text, run_faults, FaultCase, FaultsOptions, TrialResult};

/// Trials of each case here.
const TRIALS: u32 = 20;

fn run(cases: &[FaultCase], tag: &str) -> Vec<TrialResult> {
    let _serial = test_support::serial();
    let dir = test_support::Scratch::new(tag);
    let opts = FaultsOptions {
        cases: cases.to_vec(),
        trials: TRIALS,
        seed: 20261215,
        exe: env!("CARGO_BIN_EXE_hil").into(),
        out: dir.path("trials"),
    };
    let results = run_faults(&opts, |_| {});
    let table = render_text(&results);
    println!("{table}");
    let failed: Vec<_> = results.iter().filter(|r| r.failure.is_some()).collect();
    assert!(
        failed.is_empty(),
        "{} trials failed:\n{table}",
        failed.len()
    );
    assert_eq!(results.len(), cases.len() * TRIALS as usize);
    results
}

fn facts(results: &[TrialResult], case: FaultCase) -> Vec<&launch::faults::Facts> {
    results
        .iter()
        .filter(|r| r.case == case)
        .filter_map(|r| r.facts.as_ref())
        .collect()
}

#[test]
fn a_killed_servo_makes_the_drive_coast_at_the_fourth_missed_command() {
    let r = run(&[FaultCase::KillServo], "kill-servo");
    for f in facts(&r, FaultCase::KillServo) {
        assert_eq!(f.exit, "exit 12");
        assert_eq!(f.detect_ticks, Some(4), "{f:?}");
    }
}

#[test]
fn a_killed_plant_monitor_or_launcher_leaves_complete_records_and_nothing_behind() {
    let r = run(
        &[
            FaultCase::KillPlant,
            FaultCase::KillMonitor,
            FaultCase::KillLauncher,
        ],
        "kill-others",
    );
    for f in facts(&r, FaultCase::KillPlant) {
        assert_eq!(f.exit, "exit 11");
    }
    for f in facts(&r, FaultCase::KillMonitor) {
        assert_eq!(f.exit, "exit 13");
    }
    for f in facts(&r, FaultCase::KillLauncher) {
        assert_eq!(f.exit, "signal 9");
    }
}

#[test]
fn a_stopped_servo_coasts_within_the_free_flight_bound_where_hold_drifts_away() {
    let r = run(
        &[FaultCase::StopServo, FaultCase::StopServoHold],
        "stop-servo",
    );
    let coast = facts(&r, FaultCase::StopServo);
    let hold = facts(&r, FaultCase::StopServoHold);
    for f in &coast {
        assert_eq!(f.exit, "exit 0");
        assert_eq!(f.detect_ticks, Some(4), "{f:?}");
        assert_eq!(f.safe_state.as_deref(), Some("coast"));
        assert!(f.drift_um.unwrap() <= f.bound_um.unwrap(), "{f:?}");
    }
    // The same 50 ms with the last command held: the arm accelerates the whole time.
    let median = |v: &[&launch::faults::Facts]| {
        let mut d: Vec<f64> = v.iter().map(|f| f.drift_um.unwrap()).collect();
        d.sort_by(f64::total_cmp);
        d[d.len() / 2]
    };
    let (c, h) = (median(&coast), median(&hold));
    assert!(
        h > 10.0 * c,
        "hold's median drift {h} µm is not 10× coast's {c} µm"
    );
}

#[test]
fn a_servo_started_again_takes_over_the_running_drive_within_a_few_ms() {
    let r = run(&[FaultCase::RestartServo], "restart-servo");
    for f in facts(&r, FaultCase::RestartServo) {
        assert_eq!(f.exit, "exit 12");
        // The plant listens for a new servo every 40 ticks (1 ms) while none answers.
        let t = f.takeover_ticks.unwrap();
        assert!(t <= 2 * plant_node::node::RECONNECT_EVERY_TICKS, "{f:?}");
    }
}

#[test]
fn a_restarted_plant_and_a_non_finite_sample_are_survived() {
    let r = run(
        &[FaultCase::RestartPlant, FaultCase::NonfiniteSample],
        "restart",
    );
    for f in facts(&r, FaultCase::RestartPlant) {
        assert!(f.restarts.unwrap() >= 1);
    }
    for f in facts(&r, FaultCase::NonfiniteSample) {
        assert_eq!(f.refused, Some(1));
    }
}

#[test]
fn a_second_launch_on_a_busy_instance_is_refused_and_touches_nothing() {
    let r = run(&[FaultCase::BusyInstance], "busy");
    for f in facts(&r, FaultCase::BusyInstance) {
        assert_eq!(f.exit, "exit 15");
    }
}
