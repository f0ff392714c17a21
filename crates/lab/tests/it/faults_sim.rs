//! The physics of each fault, in simulated time: the in-process loop (the same
//! `PlantTask` and `ServoTask` the node processes run) with the fault injected at an
//! exact tick ([`ClosedLoop::step_faulted`], [`ClosedLoop::restart_servo`],
//! [`ClosedLoop::restart_plant`]). What `launch faults` checks against the real
//! processes at a random moment of wall-clock time is asserted here to the tick, on any
//! host, however busy: the watchdog at the M-th missed command, a coasting arm in free
//! flight, a held arm drifting away, a hot restart of the servo, a restarted drive met
//! with a resynchronisation, a non-finite sample refused at the servo's edge, a late
//! command the estimator takes as held.
//!
//! The real-time suite (`tests/tests/it/faults.rs`, and `launch faults` with its table)
//! checks what any host gives the processes: nothing left behind, ticks = answered +
//! missed, the safe state taken, the exit codes.

use lab::inproc::{ClosedLoop, TickFault};
use node_runtime::safety::SafeOutput;
use plant_node::protection::{
    coast_drift, ticks_to_safe_state, verify_trace, Protection, FREE_FLIGHT_RESIDUAL_UM,
};
use plant_node::DriveConfig;
use servo_node::ControllerConfig;
use wire::{PlantTruth, SeekRequest, ServoTelemetry, EVENT_RECOVERED, SAFE_COAST, SAFE_NONE};

/// Ticks of a run (0.4 s), as a `launch faults` trial.
const SAMPLES: u64 = 16_000;
/// The drive is quiet before this tick (as a trial's `disturbances_from_sample`).
const QUIET: u64 = 4_000;
/// A 1 µm seek at this tick; track following from 6000 on.
const SEEK_AT: u64 = 2_000;
/// The fault's tick, in the track following.
const FAULT_AT: u64 = 8_000;
/// A silence of 50 ms (a `stop-servo` trial's SIGSTOP).
const SILENT_TICKS: u64 = 2_000;
const SEED: u64 = 20_261_223;

/// A run of the paper's drive and controller, with `fault(k, loop)` called before tick
/// k to choose that tick's fault (and to restart a task).
struct Run {
    truth: Vec<PlantTruth>,
    tele: Vec<ServoTelemetry>,
    cl: ClosedLoop,
}

fn run(drive: &DriveConfig, mut fault: impl FnMut(u64, &mut ClosedLoop) -> TickFault) -> Run {
    let mut cl = ClosedLoop::new(drive, &ControllerConfig::default(), SEED).unwrap();
    cl.set_disturbances_from(QUIET);
    cl.request_seek(&SeekRequest {
        request_id: 1,
        yr_um: 1.0,
        at_seq: SEEK_AT,
    });
    let (mut truth, mut tele) = (Vec::new(), Vec::new());
    for k in 0..SAMPLES {
        let f = fault(k, &mut cl);
        let (t, s) = cl.step_faulted(k + 1 == SAMPLES, f);
        truth.push(t);
        tele.extend(s);
    }
    Run { truth, tele, cl }
}

fn silent_from(k: u64, at: u64, ticks: u64) -> TickFault {
    if (at..at + ticks).contains(&k) {
        TickFault::ServoSilent
    } else {
        TickFault::None
    }
}

fn drive_with(output: SafeOutput) -> (DriveConfig, Protection) {
    let mut d = DriveConfig::default();
    d.protection.safe_output = output;
    let p = Protection::from_config(&d.protection, d.vcm.amplifier_limit_v).unwrap();
    (d, p)
}

/// The RMS of the true PES (y − d against the reference the servo had) over `range`, µm.
fn pes_rms_um(r: &Run, yr_um: f64, range: std::ops::Range<usize>) -> f64 {
    let n = range.len() as f64;
    let s: f64 = r.truth[range]
        .iter()
        .map(|t| (t.y_um - t.d_um - yr_um).powi(2))
        .sum();
    (s / n).sqrt()
}

#[test]
fn a_servo_silent_for_2000_ticks_trips_the_watchdog_at_the_mth_miss_and_the_arm_coasts_in_free_flight(
) {
    let (drive, p) = drive_with(SafeOutput::Coast);
    let m = u64::from(p.trip_after_misses);
    let r = run(&drive, |k, _| silent_from(k, FAULT_AT, SILENT_TICKS));
    let (at, end) = (FAULT_AT as usize, (FAULT_AT + SILENT_TICKS) as usize);

    // Exactly the silent ticks were missed, and every tick is answered or missed.
    let c = r.cl.plant().counts();
    assert_eq!(c.missed, SILENT_TICKS);
    assert_eq!(c.ticks, c.answered + c.missed + c.priming);
    assert_eq!(c.ticks, SAMPLES);
    assert!(r.truth[..at].iter().all(|t| t.miss == 0));
    assert!(r.truth[at..end].iter().all(|t| t.miss == 1));

    // The watchdog: the safe state from the M-th missed command on, not before.
    let safety = verify_trace(&r.truth, &p).unwrap();
    assert_eq!(safety.trips, 1);
    assert_eq!(ticks_to_safe_state(&r.truth, at), Some(m));
    assert!(r.truth[at..at + m as usize - 1]
        .iter()
        .all(|t| t.safe_state == SAFE_NONE));
    assert!(r.truth[at + m as usize - 1..end]
        .iter()
        .all(|t| t.safe_state == SAFE_COAST));

    // Coasting: 0 V from the trip's Td on, and the arm in free flight (yV a straight
    // line to within the resonance's ringing), its drift inside the free-flight bound.
    assert!(r.truth[at + m as usize..end]
        .iter()
        .all(|t| t.u_vcm_applied_v == 0.0 && t.u_pzt_applied_v == 0.0));
    let d = coast_drift(&r.truth).unwrap();
    assert!(d.residual_um <= FREE_FLIGHT_RESIDUAL_UM, "{d:?}");
    assert!(d.drift_um <= d.bound_um, "{d:?}");

    // The servo's first answer gives the drive back at once (event recovered), and the
    // loop follows the track again within 50 ms: its PES RMS over the last 100 ms is
    // within 10 % of the same stretch of a run without the fault (the disturbances are
    // the same, seeded; the estimator was resynchronised).
    assert_eq!(r.truth[end].miss, 0);
    assert_eq!(r.truth[end].safe_state, SAFE_NONE);
    assert_ne!(r.truth[end].events & EVENT_RECOVERED, 0);
    assert_eq!(r.tele.len() as u64, SAMPLES - SILENT_TICKS);
    let clean = run(&drive, |_, _| TickFault::None);
    let tail = (SAMPLES - 4_000) as usize..SAMPLES as usize;
    let (faulted, nominal) = (
        pes_rms_um(&r, 1.0, tail.clone()),
        pes_rms_um(&clean, 1.0, tail),
    );
    assert!(
        (faulted - nominal).abs() <= 0.1 * nominal,
        "PES RMS {faulted} µm after the outage, {nominal} µm without it"
    );
    assert_eq!(c.crash_stops, 0);
}

#[test]
fn held_through_the_same_silence_the_arm_drifts_ten_times_farther_than_coasting() {
    let drift = |output| {
        let (drive, _) = drive_with(output);
        let r = run(&drive, |k, _| silent_from(k, FAULT_AT, SILENT_TICKS));
        let y0 = r.truth[FAULT_AT as usize].y_um;
        r.truth[FAULT_AT as usize..(FAULT_AT + SILENT_TICKS) as usize]
            .iter()
            .map(|t| (t.y_um - y0).abs())
            .fold(0.0, f64::max)
    };
    let (coast, hold) = (drift(SafeOutput::Coast), drift(SafeOutput::Hold));
    assert!(
        hold > 10.0 * coast,
        "hold drifted {hold} µm, coast {coast} µm"
    );
}

#[test]
fn a_servo_restarted_after_a_kill_takes_the_running_drive_over_at_its_first_answer() {
    let (drive, p) = drive_with(SafeOutput::Coast);
    let m = u64::from(p.trip_after_misses);
    // Killed at FAULT_AT, a new servo 10 ms later (a hot restart by hand).
    let gap = 400;
    let r = run(&drive, |k, cl| {
        if k == FAULT_AT + gap {
            cl.restart_servo(&ControllerConfig::default()).unwrap();
        }
        silent_from(k, FAULT_AT, gap)
    });
    let (at, back) = (FAULT_AT as usize, (FAULT_AT + gap) as usize);
    verify_trace(&r.truth, &p).unwrap();
    assert_eq!(ticks_to_safe_state(&r.truth, at), Some(m));
    assert_eq!(r.truth[back - 1].safe_state, SAFE_COAST);
    // Its first command is applied at the tick it answers (in process there is no
    // reconnect cadence: the plant process listens every 40 ticks).
    assert_eq!(r.truth[back].miss, 0);
    assert_eq!(r.truth[back].safe_state, SAFE_NONE);
    assert!(r.truth[back..].iter().all(|t| t.miss == 0));
    // A new servo starts from the drive's measurement (a plant already past seq 0) and
    // knows no seek: it holds the head where it found it. No crash stop, commands
    // finite, and it follows the track to the end.
    let s = r.cl.servo().counts();
    assert_eq!(s.first_seq, Some(back as u64));
    assert_eq!(s.answered, SAMPLES - back as u64);
    assert_eq!(r.cl.plant().counts().crash_stops, 0);
    assert!(r.truth.iter().all(|t| t.u_vcm_applied_v.is_finite()));
    let last = r.tele.last().unwrap();
    let end = r.truth.last().unwrap();
    assert!(
        (end.y_um - end.d_um - last.yr_um).abs() < 1.0,
        "the new servo lost the track: y − d = {} µm against yr = {} µm",
        end.y_um - end.d_um,
        last.yr_um
    );
}

#[test]
fn a_restarted_drive_is_met_with_a_resynchronisation_and_counted_once() {
    let (drive, p) = drive_with(SafeOutput::Coast);
    let r = run(&drive, |k, cl| {
        if k == FAULT_AT {
            let run_id = cl.plant().run_id() ^ 0x5a5a;
            cl.restart_plant(&drive, SEED + 1, run_id).unwrap();
        }
        TickFault::None
    });
    let s = r.cl.servo().counts();
    assert_eq!(s.plant_restarts, 1);
    assert_eq!(r.tele.last().unwrap().plant_restarts_total, 1);
    // The new drive starts at tick 0: every one of its ticks is answered, at once.
    let new = &r.truth[FAULT_AT as usize..];
    assert_eq!(new[0].seq, 0);
    assert!(new.iter().all(|t| t.miss == 0));
    assert_eq!(r.cl.plant().counts().answered, SAMPLES - FAULT_AT);
    verify_trace(new, &p).unwrap();
    assert!(r
        .truth
        .iter()
        .all(|t| t.u_vcm_applied_v.is_finite() && t.u_pzt_applied_v.is_finite()));
    assert_eq!(r.cl.plant().counts().crash_stops, 0);
}

#[test]
fn one_non_finite_sample_is_refused_at_the_servos_edge_and_the_last_command_held() {
    let (drive, p) = drive_with(SafeOutput::Coast);
    let r = run(&drive, |k, _| {
        if k == FAULT_AT {
            TickFault::NonfiniteSample
        } else {
            TickFault::None
        }
    });
    let s = r.cl.servo().counts();
    assert_eq!((s.refused, s.refused_held, s.refused_silent), (1, 1, 0));
    assert_eq!(r.tele.last().unwrap().samples_refused_total, 1);
    // The held command reached the drive: no miss, no safe state, all inputs finite.
    assert!(r.truth.iter().all(|t| t.miss == 0));
    verify_trace(&r.truth, &p).unwrap();
    assert!(r
        .truth
        .iter()
        .all(|t| t.u_vcm_applied_v.is_finite() && t.u_pzt_applied_v.is_finite()));
    let k = FAULT_AT as usize;
    assert_eq!(
        (r.tele[k].u_vcm_v, r.tele[k].u_pzt_v),
        (r.tele[k - 1].u_vcm_v, r.tele[k - 1].u_pzt_v),
        "the refused sample's command is the last one, held"
    );
}

#[test]
fn a_faulted_run_is_the_same_to_the_bit_for_the_same_seed() {
    let (drive, _) = drive_with(SafeOutput::Coast);
    let a = run(&drive, |k, _| silent_from(k, FAULT_AT, SILENT_TICKS));
    let b = run(&drive, |k, _| silent_from(k, FAULT_AT, SILENT_TICKS));
    assert_eq!(a.truth, b.truth);
    assert_eq!(a.tele, b.tele);
}

#[test]
fn a_late_command_leaves_the_estimate_on_the_true_head_position() {
    // A 2 µm seek on the quiet drive (no noise: the estimate is the truth to the ADC's
    // 1 nm step) with one command late at tick 2, 4, 6 or 10 of it, where the commands
    // change fastest: the drive holds the previous one and says so (FLAG_HELD), and the
    // estimator takes the held command as the one that acted. Measured: the estimate
    // stays within 1.1 nm of the true position (0.5 nm without a miss); taking the late
    // command as applied, it was up to 3.2 nm off.
    let ctrl = ControllerConfig::default();
    let drive = DriveConfig::default().without_disturbances();
    let start = 400;
    let mut worst_nm = 0.0f64;
    for late_at in [2, 4, 6, 10] {
        let mut cl = ClosedLoop::new(&drive, &ctrl, 1).unwrap();
        for k in 0..start + 80 {
            if k == start {
                cl.seek(2.0).unwrap();
            }
            let fault = if k == start + late_at {
                TickFault::CommandLate
            } else {
                TickFault::None
            };
            let (truth, tele) = cl.step_faulted(false, fault);
            let tele = tele.expect("the servo answers every sample");
            if k >= start {
                let e_nm = (tele.yv_hat_um + tele.yp_hat_um - truth.y_um).abs() * 1e3;
                worst_nm = worst_nm.max(e_nm);
            }
        }
        assert_eq!(cl.plant().counts().late, 1, "tick {late_at}");
    }
    assert!(worst_nm < 1.5, "{worst_nm} nm");
}
