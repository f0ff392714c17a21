//! Whether a run's closed loop diverged, and what diverged first.
//!
//! A drive or controller file can make the loop unstable: an estimate, a command or a
//! position then grows without bound and ends non-finite. The report of such a run
//! would be figures of NaN, so the launcher says instead what diverged, where, and exits
//! [`node_runtime::ExitCode::Diverged`].

use monitor::report::PositionSource;
use wire::{PlantTruth, ServoTelemetry};

/// A position beyond this is a divergence although it is finite, µm: a metre, far beyond
/// any drive's stroke (the scenarios' references stop at 30 mm).
pub const POSITION_LIMIT_UM: f64 = 1e6;

/// The first sample at which the arm hit a crash stop, in words: the loop lost the head
/// (a diverging loop, or an outage the drive held through). `None` when it never did.
pub fn first_crash_stop(truth: &[PlantTruth]) -> Option<String> {
    let t = truth
        .iter()
        .find(|t| t.events & wire::EVENT_CRASH_STOP != 0)?;
    Some(format!(
        "the loop lost the head: the arm hit a crash stop at sample {} (t = {:.3} ms, yV = {:.3} µm; {} impacts in the run)",
        t.seq,
        t.t_s * 1e3,
        t.yv_um,
        truth.last().map_or(0, |l| l.crash_stops_total)
    ))
}

/// A named value of a trace row.
type Signal<'a> = (&'a str, f64);

/// The first sample at which the loop diverged, in words: the signal, its value, the
/// sample and its time. `None` when every value of both traces is finite and every
/// position within [`POSITION_LIMIT_UM`]. A truth trace without physics (a board that
/// writes no truth: [`PositionSource::Measured`]) is judged by what it has, the measured
/// position and the time.
pub fn first_divergence(truth: &[PlantTruth], telemetry: &[ServoTelemetry]) -> Option<String> {
    let measured = PositionSource::of_truth(truth).is_measured();
    let plant = truth.iter().find_map(|t| {
        let (positions, others): (&[Signal], &[Signal]) = if measured {
            (&[("y_meas_um", t.y_meas_um)], &[("t_s", t.t_s)])
        } else {
            (
                &[("y_um", t.y_um), ("yv_um", t.yv_um), ("yp_um", t.yp_um)],
                &[
                    ("t_s", t.t_s),
                    ("d_um", t.d_um),
                    ("y_meas_um", t.y_meas_um),
                    ("u_vcm_applied_v", t.u_vcm_applied_v),
                    ("u_pzt_applied_v", t.u_pzt_applied_v),
                ],
            )
        };
        positions
            .iter()
            .find(|(_, v)| !v.is_finite() || v.abs() > POSITION_LIMIT_UM)
            .or_else(|| others.iter().find(|(_, v)| !v.is_finite()))
            .map(|&(name, v)| {
                let what = if v.is_finite() {
                    format!("the plant's {name} = {v:.3}, beyond ±{POSITION_LIMIT_UM} µm")
                } else {
                    format!("the plant's {name} = {v}")
                };
                (t.seq, what)
            })
    });
    let servo = telemetry.iter().find_map(|t| {
        [
            ("yv_hat_um", t.yv_hat_um),
            ("vv_hat_um_per_s", t.vv_hat_um_per_s),
            ("yp_hat_um", t.yp_hat_um),
            ("vp_hat_um_per_s", t.vp_hat_um_per_s),
            ("gamma", t.gamma),
            ("zeta1", t.zeta1),
            ("u1_law_v", t.u1_law_v),
            ("u2_law_v", t.u2_law_v),
            ("u_vcm_v", t.u_vcm_v),
            ("u_pzt_v", t.u_pzt_v),
        ]
        .iter()
        .find(|(_, v)| !v.is_finite())
        .map(|&(name, v)| (t.seq, format!("the servo's {name} = {v}")))
    });
    let (seq, what) = match (plant, servo) {
        (Some(p), Some(s)) => {
            if s.0 < p.0 {
                s
            } else {
                p
            }
        }
        (p, s) => p.or(s)?,
    };
    let t_ms = truth
        .iter()
        .find(|t| t.seq == seq)
        .map(|t| t.t_s * 1e3)
        .filter(|t| t.is_finite());
    let at = match t_ms {
        Some(t) => format!("sample {seq} (t = {t:.3} ms)"),
        None => format!("sample {seq}"),
    };
    Some(format!(
        "the closed loop diverged: {what} at {at}; the drive and controller files do not make a stable loop"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(seq: u64, y_um: f64) -> PlantTruth {
        PlantTruth {
            seq,
            t_s: seq as f64 * 25e-6,
            y_um,
            ..PlantTruth::default()
        }
    }

    #[test]
    fn a_finite_bounded_run_has_not_diverged() {
        let t: Vec<_> = (0..10).map(|k| truth(k, 1.0)).collect();
        assert_eq!(first_divergence(&t, &[ServoTelemetry::default()]), None);
    }

    #[test]
    fn the_first_crash_stop_is_named_with_its_sample() {
        let mut t: Vec<_> = (0..10).map(|k| truth(k, 1.0)).collect();
        assert_eq!(first_crash_stop(&t), None);
        t[6].events = wire::EVENT_CRASH_STOP;
        t[6].yv_um = 30_000.0;
        t[9].crash_stops_total = 2;
        let e = first_crash_stop(&t).unwrap();
        assert!(
            e.contains("crash stop at sample 6") && e.contains("2 impacts"),
            "{e}"
        );
    }

    #[test]
    fn the_first_non_finite_or_runaway_value_is_named() {
        let mut t: Vec<_> = (0..10).map(|k| truth(k, 1.0)).collect();
        t[7].y_um = 2e6;
        t[8].y_um = f64::NAN;
        let tele: Vec<_> = (0..10)
            .map(|k| ServoTelemetry {
                seq: k,
                u_vcm_v: if k >= 4 { f64::INFINITY } else { 0.0 },
                ..ServoTelemetry::default()
            })
            .collect();
        let msg = first_divergence(&t, &tele).unwrap();
        assert!(
            msg.contains("u_vcm_v = inf") && msg.contains("sample 4"),
            "{msg}"
        );
        let msg = first_divergence(&t, &[]).unwrap();
        assert!(
            msg.contains("y_um = 2000000.000, beyond") && msg.contains("sample 7"),
            "{msg}"
        );
    }

    #[test]
    fn a_trace_without_physics_is_judged_by_its_measured_position() {
        // A bridge's link trace: the physics NaN throughout, which is no divergence.
        let mut t: Vec<_> = (0..10)
            .map(|k| PlantTruth {
                y_meas_um: 0.5,
                ..truth(k, f64::NAN)
            })
            .collect();
        for x in &mut t {
            (x.yv_um, x.yp_um, x.d_um) = (f64::NAN, f64::NAN, f64::NAN);
        }
        assert_eq!(first_divergence(&t, &[]), None);
        t[5].y_meas_um = f64::NAN;
        let msg = first_divergence(&t, &[]).unwrap();
        assert!(
            msg.contains("y_meas_um = NaN") && msg.contains("sample 5"),
            "{msg}"
        );
    }
}
