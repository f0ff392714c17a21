//! A loop's gain measured by sine injection, the way a servo engineer measures it on a
//! real drive: a sine w is added to one actuator's command (u_total = u_ctrl + w, the
//! controller unaware of w), and after the transient the loop gain at that frequency is
//! L(jω) = −U_ctrl(jω)/U_total(jω), from the single-frequency Fourier coefficients of the
//! two signals over whole periods. Nothing of the controller or the drive model is read:
//! only the two command signals, as an analyser on the amplifier's input would see them.
//!
//! [`measure_tone`] is the measurement on any loop that can be stepped with an injected
//! sample; [`measure_loop`] runs it on the in-process closed loop with the emulated drive
//! ([`ClosedLoop::step_injected`], the analysis hook), one fresh loop per frequency, and
//! [`margins`] reads crossover, phase and gain margins off the measured points.

use std::f64::consts::PI;

use plant_node::{Actuator, Complex, DriveConfig};
use rayon::prelude::*;
use serde::Serialize;
use servo_node::{Controller, ControllerConfig, Mode};

use crate::inproc::{ClosedLoop, ClosedLoopError};

/// How one frequency is measured.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Injection {
    /// Amplitude of the injected sine, V.
    pub amplitude_v: f64,
    /// Samples left to the transient before the window.
    pub settle_samples: usize,
    /// Samples of the window (an even number: its halves are compared).
    pub window_samples: usize,
}

impl Injection {
    /// The resolution of the window, Hz: every measured frequency is a whole multiple of
    /// it, so that both halves of the window hold whole periods (no leakage of the tone
    /// itself, and its harmonics fall on other bins).
    pub fn bin_hz(&self, ts_s: f64) -> f64 {
        2.0 / (self.window_samples as f64 * ts_s)
    }
}

/// The measured loop gain at one frequency.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LoopPoint {
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// Re L.
    pub re: f64,
    /// Im L.
    pub im: f64,
    /// |L|, dB.
    pub mag_db: f64,
    /// arg L, degrees, unwrapped along the grid (see [`unwrap_phase`]).
    pub phase_deg: f64,
    /// Whether the closed loop was steady over the window: the two halves agree and
    /// u_total is the tone (see [`measure_tone`]). False when the loop is unstable.
    pub steady: bool,
}

/// What [`measure_tone`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tone {
    /// L = −U_ctrl/U_total over the whole window.
    pub l: Complex<f64>,
    /// See [`LoopPoint::steady`].
    pub steady: bool,
}

/// Single-frequency Fourier coefficients Σ x_k e^{−jωkTs} of u_ctrl and u_total, and
/// Σ u_total², over one stretch of samples.
#[derive(Clone, Copy, Debug, Default)]
struct Sums {
    ctrl: Complex<f64>,
    total: Complex<f64>,
    total_sq: f64,
}

/// Two halves that disagree by more than this (relative to |L|, or absolute below 0 dB)
/// are not a steady loop: on a stable loop they differ by the sensor's quantization
/// noise through the window, well under 1 % near 0 dB at the defaults.
pub const HALVES_TOLERANCE: f64 = 0.05;
/// u_total beside its tone (RMS of the rest) above this fraction of the injected
/// amplitude is not a steady loop: a stable loop leaves only quantization noise there
/// (mV against the 0.1 V tone), an unstable one grows into saturation.
pub const RESIDUAL_TOLERANCE: f64 = 0.1;

/// Measures L at `freq_hz` on a loop stepped by `step`: called once per sample with the
/// injected w (V), it returns (u_ctrl, u_total) of that sample. `freq_hz` should be a
/// whole multiple of [`Injection::bin_hz`].
pub fn measure_tone(
    mut step: impl FnMut(f64) -> (f64, f64),
    freq_hz: f64,
    ts_s: f64,
    inj: &Injection,
) -> Tone {
    let wts = 2.0 * PI * freq_hz * ts_s;
    for k in 0..inj.settle_samples {
        step(inj.amplitude_v * (wts * k as f64).sin());
    }
    let half = inj.window_samples / 2;
    let mut halves = [Sums::default(); 2];
    for (h, sums) in halves.iter_mut().enumerate() {
        for i in 0..half {
            let k = inj.settle_samples + h * half + i;
            let phase = wts * k as f64;
            let (u_ctrl, u_total) = step(inj.amplitude_v * phase.sin());
            let e = Complex::from_polar(1.0, -phase);
            sums.ctrl += e * u_ctrl;
            sums.total += e * u_total;
            sums.total_sq += u_total * u_total;
        }
    }
    let ratio = |s: &Sums| -s.ctrl / s.total;
    let all = Sums {
        ctrl: halves[0].ctrl + halves[1].ctrl,
        total: halves[0].total + halves[1].total,
        total_sq: halves[0].total_sq + halves[1].total_sq,
    };
    let l = ratio(&all);
    let n = inj.window_samples as f64;
    // Mean square of u_total less its tone's (|U|·2/N)²/2.
    let tone_amp = 2.0 * all.total.norm() / n;
    let residual_rms = (all.total_sq / n - 0.5 * tone_amp * tone_amp)
        .max(0.0)
        .sqrt();
    // Relative to |L|, but never below 1: a gain far under 0 dB (−40 dB, say) is not
    // worth 5 % of itself, and the margins are read near 0 dB.
    let agree =
        (ratio(&halves[0]) - ratio(&halves[1])).norm() <= HALVES_TOLERANCE * l.norm().max(1.0);
    let steady = l.re.is_finite()
        && l.im.is_finite()
        && agree
        && residual_rms <= RESIDUAL_TOLERANCE * inj.amplitude_v;
    Tone { l, steady }
}

/// `n` frequencies from `lo_hz` to `hi_hz`, equally spaced on a log scale, each rounded
/// to a whole multiple of `bin_hz` (duplicates after rounding dropped).
pub fn log_grid(lo_hz: f64, hi_hz: f64, n: usize, bin_hz: f64) -> Vec<f64> {
    let mut f: Vec<f64> = (0..n)
        .map(|i| {
            let x = lo_hz * (hi_hz / lo_hz).powf(i as f64 / (n.max(2) - 1) as f64);
            (x / bin_hz).round().max(1.0) * bin_hz
        })
        .collect();
    f.dedup();
    f
}

/// Unwraps a phase sequence (degrees): each step is taken as the one within ±180° of the
/// previous point. The first point keeps arg L in (−360°, 0°]: a loop's phase lags.
pub fn unwrap_phase(points: &mut [LoopPoint]) {
    let mut prev: Option<f64> = None;
    for p in points {
        let raw = p.im.atan2(p.re).to_degrees();
        let v = match prev {
            None => {
                if raw > 0.0 {
                    raw - 360.0
                } else {
                    raw
                }
            }
            Some(q) => raw + 360.0 * ((q - raw) / 360.0).round(),
        };
        p.phase_deg = v;
        prev = Some(v);
    }
}

/// Which loop is measured: the actuator whose command carries the sine, with γ fixed
/// (1 for the PZT loop, 0 for the VCM loop).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Path {
    /// The PZT loop: w on the PZT command, γ = 1 (eq. 34's loop).
    Pzt,
    /// The VCM loop: w on the VCM command, γ = 0 (eq. 33's loop).
    Vcm,
}

impl Path {
    /// γ fixed during the measurement.
    pub fn gamma(self) -> f64 {
        match self {
            Path::Pzt => 1.0,
            Path::Vcm => 0.0,
        }
    }

    /// The drive's actuator it injects into.
    pub fn actuator(self) -> Actuator {
        match self {
            Path::Pzt => Actuator::Pzt,
            Path::Vcm => Actuator::Vcm,
        }
    }
}

/// Measures the loop `path` at every frequency of `freqs` on the in-process loop: the
/// drive `drive` (taken as given: pass it without disturbances) behind the link delay
/// `drive_delay_periods`, the controller `ctrl` (mode Proposed, γ fixed by `path`) told
/// its own `timing.delay_periods`. One fresh loop per frequency, in parallel.
pub fn measure_loop(
    drive: &DriveConfig,
    ctrl: &ControllerConfig,
    drive_delay_periods: u32,
    path: Path,
    freqs: &[f64],
    inj: &Injection,
) -> Result<Vec<LoopPoint>, ClosedLoopError> {
    let mut ctrl = ctrl.clone();
    ctrl.mode = Mode::Proposed;
    let mut points = freqs
        .par_iter()
        .map(|&freq_hz| {
            let fresh = || -> Result<ClosedLoop<Controller>, ClosedLoopError> {
                let mut cl = if drive_delay_periods == ctrl.timing.delay_periods {
                    ClosedLoop::with_paper_law(drive, &ctrl, 1)?
                } else {
                    ClosedLoop::with_untold_link_delay(drive, &ctrl, 1, drive_delay_periods)?
                };
                cl.set_gamma_override(Some(path.gamma()));
                Ok(cl)
            };
            let mut cl = fresh()?;
            let ts_s = cl.ts_s();
            let tone_on = |cl: &mut ClosedLoop<Controller>, inj: &Injection| {
                measure_tone(
                    |w| match path {
                        Path::Pzt => {
                            let u = cl.step_injected(0.0, w).output.u_pzt_v;
                            (u, u + w)
                        }
                        Path::Vcm => {
                            let u = cl.step_injected(w, 0.0).output.u_vcm_v;
                            (u, u + w)
                        }
                    },
                    freq_hz,
                    ts_s,
                    inj,
                )
            };
            let mut tone = tone_on(&mut cl, inj);
            if !tone.steady {
                // At a closed-loop resonance of a lightly damped loop u_total = w/(1 + L)
                // is many times w and saturates the command: as an engineer at the
                // analyser would, measure that point again, on a fresh loop, with a
                // quarter of the amplitude.
                let mut cl = fresh()?;
                let quarter = Injection {
                    amplitude_v: inj.amplitude_v / 4.0,
                    ..*inj
                };
                tone = tone_on(&mut cl, &quarter);
            }
            Ok(LoopPoint {
                freq_hz,
                re: tone.l.re,
                im: tone.l.im,
                mag_db: 20.0 * tone.l.norm().log10(),
                phase_deg: 0.0,
                steady: tone.steady,
            })
        })
        .collect::<Result<Vec<_>, ClosedLoopError>>()?;
    unwrap_phase(&mut points);
    Ok(points)
}

/// Crossover, phase and gain margins read off a measured loop.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Margins {
    /// Whether the closed loop is stable: steady at half the frequencies or more. An
    /// unstable loop's own growing mode, started by the injection, spoils the runs (no
    /// margins then), except where the injection moves the head by less than the ADC's
    /// 1 nm step (the VCM above 10 kHz): the loop then never sees it, and the run is
    /// "steady" at 0 V. A stable loop fails at a single frequency only, where even a
    /// quarter of the amplitude saturates the command.
    pub stable: bool,
    /// Frequencies left out of the margins because their run was not steady.
    pub points_left_out: usize,
    /// The gain crossover (|L| = 1) with the smallest phase margin, Hz.
    pub crossover_hz: Option<f64>,
    /// Phase margin at that crossover, degrees: the angle between L and −1 there. A loop
    /// with several crossovers (the PZT loop with the VCM loop closed rises through 0 dB
    /// and falls again) has the smallest of them.
    pub phase_margin_deg: Option<f64>,
    /// The phase crossover (arg L = −180° + k·360°, |L| < 1) with the smallest gain
    /// margin, Hz.
    pub phase_crossover_hz: Option<f64>,
    /// Gain margin there, dB: −20 log10 |L|.
    pub gain_margin_db: Option<f64>,
}

/// The angle from −1 to a phase `phase_deg`, in [0°, 180°].
fn angle_from_minus_one(phase_deg: f64) -> f64 {
    let x = (phase_deg + 180.0).rem_euclid(360.0);
    x.min(360.0 - x)
}

/// Margins of `points` (ascending frequency, phase unwrapped): crossings are
/// interpolated linearly in dB and degrees against log frequency between neighbours.
/// Points that were not steady are left out; no margins when none was (the closed
/// loop is unstable).
pub fn margins(points: &[LoopPoint]) -> Margins {
    let steady: Vec<LoopPoint> = points.iter().copied().filter(|p| p.steady).collect();
    let mut m = Margins {
        stable: 2 * steady.len() >= points.len().max(1),
        points_left_out: points.len() - steady.len(),
        crossover_hz: None,
        phase_margin_deg: None,
        phase_crossover_hz: None,
        gain_margin_db: None,
    };
    if !m.stable {
        return m;
    }
    let lerp_f = |a: &LoopPoint, b: &LoopPoint, t: f64| {
        (a.freq_hz.ln() + t * (b.freq_hz.ln() - a.freq_hz.ln())).exp()
    };
    for w in steady.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if (a.mag_db >= 0.0) != (b.mag_db >= 0.0) {
            let t = a.mag_db / (a.mag_db - b.mag_db);
            let pm = angle_from_minus_one(a.phase_deg + t * (b.phase_deg - a.phase_deg));
            if m.phase_margin_deg.is_none_or(|best| pm < best) {
                m.phase_margin_deg = Some(pm);
                m.crossover_hz = Some(lerp_f(a, b, t));
            }
        }
        // Every −180° + k·360° between the two phases.
        let (lo, hi) = (a.phase_deg.min(b.phase_deg), a.phase_deg.max(b.phase_deg));
        let mut k = ((lo + 180.0) / 360.0).ceil();
        while -180.0 + 360.0 * k <= hi {
            let target = -180.0 + 360.0 * k;
            let t = if hi > lo {
                (target - a.phase_deg) / (b.phase_deg - a.phase_deg)
            } else {
                0.0
            };
            let gm = -(a.mag_db + t * (b.mag_db - a.mag_db));
            if gm > 0.0 && m.gain_margin_db.is_none_or(|best| gm < best) {
                m.gain_margin_db = Some(gm);
                m.phase_crossover_hz = Some(lerp_f(a, b, t));
            }
            k += 1.0;
        }
    }
    m
}
