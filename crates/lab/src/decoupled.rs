//! The decoupled law's loops ([`servo_node::decoupled`]): crossover, margins and the
//! sensitivity peak, on its nominal design and measured on the emulated drive.
//!
//! Three loops, as a servo engineer reads a decoupled design (eq. D6):
//!
//! - the VCM loop L_V = C_V G_V, broken at the VCM command: the decoupling makes the
//!   loop seen from there exactly L_V (the PZT's part of the error cancels against its
//!   model), so a sine injected at the VCM command measures it;
//! - the whole loop L = L_V + L_P + L_V L_P, broken at the sensor
//!   ([`ClosedLoop::step_sensor_injected`]): L = −Y/(Y + W);
//! - the PZT loop L_P = (1 + L)/(1 + L_V) − 1 from the two measured ones (S_P = S/S_V).
//!
//! The nominal ones are [`servo_node::decoupled::DecoupledLaw::loop_response`] on the
//! same grid; behind the default drive's notches the drive is the nominal model, so the
//! two agree there to the measurement's noise (a test checks it). The margins are read
//! by [`margins`], the reading of `launch delay`.

use plant_node::DriveConfig;
use serde::Serialize;
use servo_node::decoupled::DecoupledLaw;
use servo_node::{Complex, ControllerConfig, ControllerConfigError, Mode};

use crate::delay::loopgain::{
    log_grid, margins, measure_tone, unwrap_phase, Injection, LoopPoint, Margins,
};
use crate::inproc::{ClosedLoop, ClosedLoopError};

/// The frequency grid of [`measure`] and [`nominal`]: from, to (Hz), points (log-spaced,
/// rounded to the injection's bin). From 200 Hz, below which the three loops are far
/// above 0 dB, to 15 kHz (0.75 of Nyquist), past the PZT loop's phase crossover near
/// 6 kHz; 64 points, 7 % apart.
pub const GRID: (f64, f64, usize) = (200.0, 15_000.0, 64);

/// The injections of [`measure`]: at the sensor 0.02 µm (20 ADC steps, far from the
/// PZT's ±0.5 µm stroke and either command's limit), at the VCM command 0.02 V (as
/// `launch delay`); 4000 samples (0.1 s) of transient, 4000 in the window (bins of 20 Hz).
pub const SENSOR_INJECTION: Injection = Injection {
    amplitude_v: 0.02,
    settle_samples: 4000,
    window_samples: 4000,
};
/// See [`SENSOR_INJECTION`].
pub const VCM_INJECTION: Injection = Injection {
    amplitude_v: 0.02,
    settle_samples: 4000,
    window_samples: 4000,
};

/// One loop's margins and its points.
#[derive(Clone, Debug, Serialize)]
pub struct LoopFigures {
    /// Crossover, phase and gain margins.
    pub margins: Margins,
    /// The points, ascending in frequency, phase unwrapped.
    pub points: Vec<LoopPoint>,
}

/// The decoupled law's three loops and what a design is judged by.
#[derive(Clone, Debug, Serialize)]
pub struct DecoupledLoops {
    /// The whole loop L, broken at the sensor.
    pub total: LoopFigures,
    /// The VCM loop L_V.
    pub vcm: LoopFigures,
    /// The PZT loop L_P.
    pub pzt: LoopFigures,
    /// Largest |S| = |1/(1 + L)| on the grid, dB.
    pub sensitivity_peak_db: f64,
    /// Where it is, Hz.
    pub sensitivity_peak_hz: f64,
    /// The hand-off: the lowest grid frequency at which |L_P| ≥ |L_V| (the PZT branch
    /// takes over), Hz; `None` if the VCM branch dominates on the whole grid.
    pub hand_off_hz: Option<f64>,
    /// arg(L_P/L_V) there, degrees in (−180, 180]: the two branches' phase difference
    /// (the textbook's rule: at most 120° in magnitude).
    pub hand_off_phase_deg: Option<f64>,
}

/// What [`DecoupledLoops`] says without its points (`launch paper --json`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LoopsSummary {
    /// The whole loop's margins.
    pub total: Margins,
    /// The VCM loop's.
    pub vcm: Margins,
    /// The PZT loop's.
    pub pzt: Margins,
    /// See [`DecoupledLoops::sensitivity_peak_db`].
    pub sensitivity_peak_db: f64,
    /// See [`DecoupledLoops::sensitivity_peak_hz`].
    pub sensitivity_peak_hz: f64,
    /// See [`DecoupledLoops::hand_off_hz`].
    pub hand_off_hz: Option<f64>,
    /// See [`DecoupledLoops::hand_off_phase_deg`].
    pub hand_off_phase_deg: Option<f64>,
}

impl DecoupledLoops {
    /// The figures without the points.
    pub fn summary(&self) -> LoopsSummary {
        LoopsSummary {
            total: self.total.margins,
            vcm: self.vcm.margins,
            pzt: self.pzt.margins,
            sensitivity_peak_db: self.sensitivity_peak_db,
            sensitivity_peak_hz: self.sensitivity_peak_hz,
            hand_off_hz: self.hand_off_hz,
            hand_off_phase_deg: self.hand_off_phase_deg,
        }
    }
}

fn point(freq_hz: f64, l: Complex<f64>, steady: bool) -> LoopPoint {
    LoopPoint {
        freq_hz,
        re: l.re,
        im: l.im,
        mag_db: 20.0 * l.norm().log10(),
        phase_deg: 0.0,
        steady,
    }
}

fn figures(mut points: Vec<LoopPoint>) -> LoopFigures {
    unwrap_phase(&mut points);
    LoopFigures {
        margins: margins(&points),
        points,
    }
}

/// The three loops from L and L_V at each frequency of `freqs` (with whether each
/// measurement was steady).
fn assemble(rows: &[(f64, Complex<f64>, Complex<f64>, bool)]) -> DecoupledLoops {
    let one = Complex::new(1.0, 0.0);
    let mut total = Vec::new();
    let mut vcm = Vec::new();
    let mut pzt = Vec::new();
    let mut peak = (f64::NEG_INFINITY, 0.0);
    let mut hand_off = None;
    for &(f, l, l_v, steady) in rows {
        let l_p = (one + l) / (one + l_v) - one;
        total.push(point(f, l, steady));
        vcm.push(point(f, l_v, steady));
        pzt.push(point(f, l_p, steady));
        let s_db = -20.0 * (one + l).norm().log10();
        if steady && s_db > peak.0 {
            peak = (s_db, f);
        }
        if hand_off.is_none() && l_p.norm() >= l_v.norm() {
            hand_off = Some((f, (l_p / l_v).arg().to_degrees()));
        }
    }
    DecoupledLoops {
        total: figures(total),
        vcm: figures(vcm),
        pzt: figures(pzt),
        sensitivity_peak_db: peak.0,
        sensitivity_peak_hz: peak.1,
        hand_off_hz: hand_off.map(|h| h.0),
        hand_off_phase_deg: hand_off.map(|h| h.1),
    }
}

/// The grid of [`GRID`] at the injections' bin.
pub fn grid(ts_s: f64) -> Vec<f64> {
    let (lo, hi, n) = GRID;
    log_grid(lo, hi, n, SENSOR_INJECTION.bin_hz(ts_s))
}

/// The law of `ctrl` with `mode = "decoupled"` (whatever mode the file gives).
fn decoupled(ctrl: &ControllerConfig) -> ControllerConfig {
    ControllerConfig {
        mode: Mode::Decoupled,
        ..ctrl.clone()
    }
}

/// The nominal loops of the decoupled law of `ctrl` on `freqs` (the model exact).
pub fn nominal(
    ctrl: &ControllerConfig,
    freqs: &[f64],
) -> Result<DecoupledLoops, ControllerConfigError> {
    let law = DecoupledLaw::new(&decoupled(ctrl))?;
    let rows: Vec<_> = freqs
        .iter()
        .map(|&f| {
            let r = law.loop_response(f);
            (f, r.total, r.vcm, true)
        })
        .collect();
    Ok(assemble(&rows))
}

/// The loops of the decoupled law of `ctrl` measured on `drive` (taken as given: pass it
/// without disturbances) by sine injection at each frequency of `freqs`, one fresh loop
/// per frequency and injection point, in parallel.
pub fn measure(
    drive: &DriveConfig,
    ctrl: &ControllerConfig,
    freqs: &[f64],
) -> Result<DecoupledLoops, ClosedLoopError> {
    use rayon::prelude::*;
    let ctrl = decoupled(ctrl);
    let rows = freqs
        .par_iter()
        .map(|&f| {
            let mut cl = ClosedLoop::new(drive, &ctrl, 1)?;
            let ts = cl.ts_s();
            let total = measure_tone(
                |w| {
                    let y = cl.step_sensor_injected(w).sample.y_meas_um;
                    (y, y + w)
                },
                f,
                ts,
                &SENSOR_INJECTION,
            );
            let mut cl = ClosedLoop::new(drive, &ctrl, 1)?;
            let vcm = measure_tone(
                |w| {
                    let u = cl.step_injected(w, 0.0).output.u_vcm_v;
                    (u, u + w)
                },
                f,
                ts,
                &VCM_INJECTION,
            );
            Ok((f, total.l, vcm.l, total.steady && vcm.steady))
        })
        .collect::<Result<Vec<_>, ClosedLoopError>>()?;
    Ok(assemble(&rows))
}

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or_else(|| "-".to_owned(), |x| format!("{x:.prec$}"))
}

/// One line per loop: crossover, phase margin, gain margin (and where), then the
/// sensitivity peak and the hand-off.
pub fn render(title: &str, l: &DecoupledLoops) -> String {
    render_summary(title, &l.summary())
}

/// [`render`] of a summary.
pub fn render_summary(title: &str, l: &LoopsSummary) -> String {
    let mut s = format!("{title}\n");
    for (name, m) in [
        ("whole loop L (at the sensor)", &l.total),
        ("VCM loop L_V", &l.vcm),
        ("PZT loop L_P", &l.pzt),
    ] {
        s.push_str(&format!(
            "  {name:<29} crossover {:>6} Hz  PM {:>5}°  GM {:>5} dB at {:>6} Hz\n",
            opt(m.crossover_hz, 0),
            opt(m.phase_margin_deg, 1),
            opt(m.gain_margin_db, 1),
            opt(m.phase_crossover_hz, 0),
        ));
    }
    s.push_str(&format!(
        "  sensitivity peak |S| {:.1} dB at {:.0} Hz; hand-off |L_P| = |L_V| at {} Hz, phase difference {}°\n",
        l.sensitivity_peak_db,
        l.sensitivity_peak_hz,
        opt(l.hand_off_hz, 0),
        opt(l.hand_off_phase_deg, 0),
    ));
    s
}
