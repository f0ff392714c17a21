//! The fault-injection suite (`launch faults`) against the real processes, a few seeded
//! trials of every case, checking only what any host gives, however busy
//! ([`FaultChecks::AnyHost`]): the exit codes, nothing left running or in shared memory,
//! ticks = answered + missed, the survivors' records complete, the arm inside its
//! stroke, the safe state at the M-th missed command of every run of misses
//! (`plant_node::protection::verify_trace`).
//!
//! What depends on how the host schedules the processes in wall-clock time (a 50 ms
//! stop seen as one outage of 2000 ticks, the arm's free flight over it, a take-over's
//! ticks) is asserted exactly in simulated time, with the fault at a tick
//! (`crates/lab/tests/it/faults_sim.rs`); `launch faults` runs every check, longer, with its
//! table.
//!
//! The cases run one at a time (the serial lock): each trial is a real-time loop that
//! busy-polls both cores.

use launch::faults::{render_text, run_faults, FaultCase, FaultChecks, FaultsOptions, TrialResult};

/// Trials of each case here (each is a real-time run of 0.4 s, with its start and end).
const TRIALS: u32 = 3;

fn run(cases: &[FaultCase], tag: &str) -> Vec<TrialResult> {
    let _serial = test_support::serial();
    let dir = test_support::Scratch::new(tag);
    let opts = FaultsOptions {
        cases: cases.to_vec(),
        trials: TRIALS,
        seed: 20261215,
        exe: env!("CARGO_BIN_EXE_hil").into(),
        out: dir.path("trials"),
        checks: FaultChecks::AnyHost,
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
        // Counted in the plant's own ticks from its last answered one: the same on any
        // host.
        assert_eq!(f.detect_ticks, Some(4), "{f:?}");
        assert_eq!(f.safe_state.as_deref(), Some("coast"), "{f:?}");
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
fn a_stopped_servo_is_survived_with_every_run_of_misses_safe_and_no_crash_stop() {
    let r = run(
        &[FaultCase::StopServo, FaultCase::StopServoHold],
        "stop-servo",
    );
    for f in facts(&r, FaultCase::StopServo) {
        assert_eq!(f.exit, "exit 0", "{f:?}");
        assert_eq!(f.crash_stops, Some(0), "{f:?}");
    }
    // Held, the arm may reach a crash stop: the launcher then says it lost the head.
    for f in facts(&r, FaultCase::StopServoHold) {
        let want = if f.crash_stops == Some(0) {
            "exit 0"
        } else {
            "exit 16"
        };
        assert_eq!(f.exit, want, "{f:?}");
    }
}

#[test]
fn a_servo_started_again_takes_over_the_running_drive() {
    let r = run(&[FaultCase::RestartServo], "restart-servo");
    for f in facts(&r, FaultCase::RestartServo) {
        assert_eq!(f.exit, "exit 12");
        assert!(f.takeover_ticks.is_some(), "{f:?}");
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
