//! The discretized drive: state, disturbance generators and the per-sample step.

use nalgebra::{Complex, Vector2};

use crate::config::DriveConfig;
use crate::disturbance::{Nrro, Rro, WhiteNoise};
use crate::error::DriveModelError;
use crate::model::{ActuatorModel, DriveModel};
use crate::zoh::{self, Segment};

/// Which actuator (input path) a frequency response refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Actuator {
    /// The voice-coil motor: u_vcm_v → yV.
    Vcm,
    /// The piezo-electric micro-actuator: u_pzt_v → yP.
    Pzt,
}

/// What the sensor and the truth say at one sample instant t_k.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Sample index k.
    pub k: u64,
    /// t_k = k · Ts, s.
    pub t_s: f64,
    /// Head position y = yV + yP, µm (truth).
    pub y_um: f64,
    /// VCM contribution yV, µm (truth).
    pub yv_um: f64,
    /// PZT contribution yP, µm (truth).
    pub yp_um: f64,
    /// Track runout d = RRO + NRRO, µm (truth).
    pub d_um: f64,
    /// Measured position y − d + noise, ADC-quantized, µm (what a controller sees; with a
    /// reference of 0 it is the position error signal, PES).
    pub y_meas_um: f64,
}

/// The inputs that actually reached the actuators in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Applied {
    /// VCM driver output after the amplifier clip (and DAC quantization), V.
    pub u_vcm_v: f64,
    /// PZT amplifier output after the clip (and DAC quantization), V.
    pub u_pzt_v: f64,
    /// Force disturbance added to the VCM input over this sample, equivalent V.
    pub force_v: f64,
    /// The arm hit a crash stop in this step (an impact; resting against a stop is not
    /// one).
    pub crash_stop: bool,
}

/// One of the two crash stops (with the protections that define them).
pub use crate::protection::Stop;

/// How close to a stop the arm counts as resting against it, µm: the impact sets yV to
/// the stop to within a few ulps of its value (about 1e-11 µm at 30 000 µm), so a
/// crash stop holds the arm to within this of the stop.
pub const STOP_TOLERANCE_UM: f64 = 1e-9;

/// One plant block with its two segment transitions and its state.
#[derive(Clone, Debug)]
struct PlantBlock {
    /// [t_k, t_k + Td): previous command.
    first: Segment,
    /// [t_k + Td, t_{k+1}): new command.
    second: Segment,
    /// Output row: the block's contribution to the position is c0 x₁ + c1 x₂.
    c: Vector2<f64>,
    x: Vector2<f64>,
    /// A rigid body (A = [[0, 1], [0, 0]]: x₂ is a rate, nothing pulls x₁ back).
    rigid: bool,
}

fn blocks(actuator: &ActuatorModel, td_s: f64, ts_s: f64) -> Vec<PlantBlock> {
    actuator
        .blocks
        .iter()
        .map(|b| PlantBlock {
            first: zoh::zoh(b, td_s),
            second: zoh::zoh(b, ts_s - td_s),
            c: b.c,
            x: Vector2::zeros(),
            rigid: b.a[(1, 0)] == 0.0 && b.a[(1, 1)] == 0.0,
        })
        .collect()
}

/// Amplifier clip, then optional DAC quantization. A NaN command (a broken controller)
/// is taken as 0 V: no amplifier outputs NaN.
#[inline]
fn amplify(u_v: f64, limit_v: f64, dac_bits: Option<u32>) -> f64 {
    let u = if u_v.is_nan() {
        0.0
    } else {
        u_v.clamp(-limit_v, limit_v)
    };
    match dac_bits {
        None => u,
        Some(bits) => {
            let levels = (1u64 << bits) as f64;
            let step = 2.0 * limit_v / levels;
            (u / step).round().clamp(-levels / 2.0, levels / 2.0 - 1.0) * step
        }
    }
}

/// The emulated dual-stage drive: the exactly discretized continuous model of both
/// actuators (`docs/paper-notes.md`, eq. 1–7, as parallel 2-state blocks: modes, and
/// series resonances expanded in partial fractions), the computation-delay split of each
/// sample, amplifier clip and DAC, the disturbance generators and the sensor.
///
/// The loop is: read [`Drive::sample`] at t_k, compute a command, call [`Drive::step`].
/// Construction discretizes everything; `sample` and `step` allocate nothing.
#[derive(Clone, Debug)]
pub struct Drive {
    model: DriveModel,
    vcm: Vec<PlantBlock>,
    pzt: Vec<PlantBlock>,
    /// False when Td = 0 (the first segment is the identity and is skipped).
    split: bool,
    /// Command held from the previous sample (after clip and DAC), V.
    held_vcm_v: f64,
    held_pzt_v: f64,
    rro: Rro,
    nrro: Nrro,
    sensor_noise: WhiteNoise,
    force_noise: WhiteNoise,
    /// First sample at which runout, VCM force and sensor noise act (0: always).
    disturbances_from_k: u64,
    /// Sensor noise drawn for the current instant, µm.
    last_noise_um: f64,
    current: Sample,
    /// The stop the arm rests against, if any.
    at_stop: Option<Stop>,
    /// Crash-stop impacts so far.
    crash_stops_total: u64,
}

impl Drive {
    /// Validates `cfg` and builds the drive at rest (all plant states zero, commands held
    /// at 0 V) at k = 0. `seed` seeds every random disturbance (ChaCha8; the NRRO starts in
    /// its stationary distribution). Reads the RRO table if the config names one.
    pub fn new(cfg: &DriveConfig, seed: u64) -> Result<Drive, DriveModelError> {
        let model = DriveModel::from_config(cfg)?;
        let (ts, td) = (model.ts_s, model.td_s);
        let mut drive = Drive {
            vcm: blocks(&model.vcm, td, ts),
            pzt: blocks(&model.pzt, td, ts),
            split: td > 0.0,
            held_vcm_v: 0.0,
            held_pzt_v: 0.0,
            rro: Rro::new(&model.rro, ts),
            nrro: Nrro::new(model.nrro.as_ref(), seed),
            sensor_noise: WhiteNoise::sensor(model.noise_std_um, seed),
            force_noise: WhiteNoise::force(model.force.map_or(0.0, |f| f.1), seed),
            disturbances_from_k: 0,
            last_noise_um: 0.0,
            current: Sample {
                k: 0,
                t_s: 0.0,
                y_um: 0.0,
                yv_um: 0.0,
                yp_um: 0.0,
                d_um: 0.0,
                y_meas_um: 0.0,
            },
            at_stop: None,
            crash_stops_total: 0,
            model,
        };
        drive.arrive(0);
        Ok(drive)
    }

    /// Keeps the drive quiet before sample `k`: until then the runout, the VCM force
    /// disturbance and the sensor noise are zero (their generators still run, so from `k`
    /// on the disturbances are exactly those of a drive that had them from the start).
    /// Seeks of a scenario can then run on a quiet drive, as the paper's Table I does,
    /// and track following on the full one. Call it before the first [`Drive::step`].
    pub fn set_disturbances_from(&mut self, k: u64) {
        self.disturbances_from_k = k;
        let k0 = self.current.k;
        self.arrive_again(k0);
    }

    /// The first sample with disturbances (see [`Drive::set_disturbances_from`]).
    pub fn disturbances_from(&self) -> u64 {
        self.disturbances_from_k
    }

    /// Sample period Ts, s.
    pub fn ts_s(&self) -> f64 {
        self.model.ts_s
    }

    /// Computation delay Td, s: command k acts from t_k + Td.
    pub fn td_s(&self) -> f64 {
        self.model.td_s
    }

    /// The measurement and the truth at the current instant t_k. The noise of instant k
    /// was drawn when the state arrived at k, so this is pure: calling it twice gives the
    /// same sample.
    #[inline]
    pub fn sample(&self) -> Sample {
        self.current
    }

    /// Applies the command computed for sample k and advances the drive to k + 1.
    ///
    /// The commands are clipped to the amplifier limits (and quantized by the DAC if
    /// enabled); a NaN command is taken as 0 V. Over [t_k, t_k + Td) the previous command
    /// is held, over [t_k + Td, t_{k+1}) the new one; both segments are integrated exactly
    /// (ZOH). The VCM force disturbance of sample k is added to the VCM input over the
    /// whole sample. Returns what reached the actuators.
    #[inline]
    pub fn step(&mut self, u_vcm_v: f64, u_pzt_v: f64) -> Applied {
        let bits = self.model.dac_bits;
        let u_vcm = amplify(u_vcm_v, self.model.vcm.limit_v, bits);
        let u_pzt = amplify(u_pzt_v, self.model.pzt.limit_v, bits);
        let quiet = self.current.k < self.disturbances_from_k;
        let force_v = match self.model.force {
            Some((bias_v, _)) => {
                let f = bias_v + self.force_noise.draw();
                if quiet {
                    0.0
                } else {
                    f
                }
            }
            None => 0.0,
        };
        let (old_vcm, old_pzt) = (self.held_vcm_v + force_v, self.held_pzt_v);
        let new_vcm = u_vcm + force_v;
        let split = self.split;
        for b in self.vcm.iter_mut() {
            if split {
                b.x = b.first.apply(&b.x, old_vcm);
            }
            b.x = b.second.apply(&b.x, new_vcm);
        }
        for b in self.pzt.iter_mut() {
            if split {
                b.x = b.first.apply(&b.x, old_pzt);
            }
            b.x = b.second.apply(&b.x, u_pzt);
        }
        self.held_vcm_v = u_vcm;
        self.held_pzt_v = u_pzt;
        let crash_stop = self.crash_stops();
        let k = self.current.k + 1;
        self.nrro.advance();
        self.rro.advance_to(k);
        self.arrive(k);
        Applied {
            u_vcm_v: u_vcm,
            u_pzt_v: u_pzt,
            force_v,
            crash_stop,
        }
    }

    /// The crash stops, at the end of a step: an arm past a stop is put at the stop,
    /// dead (an inelastic impact: [`Drive::stop_dead_at`]); `true` for an impact (the arm
    /// was not already resting against that stop).
    #[inline]
    fn crash_stops(&mut self) -> bool {
        let p = self.model.protection;
        let out = |b: &PlantBlock| b.c[0] * b.x[0] + b.c[1] * b.x[1];
        let yv_um: f64 = self.vcm.iter().map(out).sum();
        let (stop, stop_um) = if yv_um < p.inner_um {
            (Stop::Inner, p.inner_um)
        } else if yv_um > p.outer_um {
            (Stop::Outer, p.outer_um)
        } else {
            let resting = match self.at_stop {
                Some(Stop::Inner) => yv_um - p.inner_um <= STOP_TOLERANCE_UM,
                Some(Stop::Outer) => p.outer_um - yv_um <= STOP_TOLERANCE_UM,
                None => false,
            };
            if !resting {
                self.at_stop = None;
            }
            return false;
        };
        self.stop_dead_at(stop_um);
        let impact = self.at_stop != Some(stop);
        self.at_stop = Some(stop);
        if impact {
            self.crash_stops_total += 1;
        }
        impact
    }

    /// An inelastic impact at `stop_um`: the arm stops dead there. Every rate state of
    /// the rigid-body blocks (A = [[0, 1], [0, 0]]) is zeroed, the flexible blocks lose
    /// their energy in the impact (state zeroed), and the rigid positions are scaled so
    /// that yV equals the stop (a drive without a rigid body: the first block that has a
    /// position output takes the stop's deflection).
    fn stop_dead_at(&mut self, stop_um: f64) {
        for b in self.vcm.iter_mut() {
            if b.rigid {
                b.x[1] = 0.0;
            } else {
                b.x = Vector2::zeros();
            }
        }
        let y0: f64 = self.vcm.iter().map(|b| b.c[0] * b.x[0]).sum();
        if y0.abs() > 0.0 && y0.is_finite() {
            let f = stop_um / y0;
            for b in self.vcm.iter_mut() {
                b.x[0] *= f;
            }
        } else if let Some(b) = self.vcm.iter_mut().find(|b| b.c[0] != 0.0) {
            b.x[0] = stop_um / b.c[0];
        }
    }

    /// The crash stop the arm rests against now, if any.
    pub fn at_stop(&self) -> Option<Stop> {
        self.at_stop
    }

    /// Crash-stop impacts so far.
    pub fn crash_stops_total(&self) -> u64 {
        self.crash_stops_total
    }

    /// The drive's validated protections (crash stops, watchdog, safe output).
    pub fn protection(&self) -> &crate::protection::Protection {
        &self.model.protection
    }

    /// The state has reached t_k: evaluate truth, runout and the (noisy) measurement.
    #[inline]
    fn arrive(&mut self, k: u64) {
        let noise_um = self.sensor_noise.draw();
        self.last_noise_um = noise_um;
        self.evaluate(k, noise_um);
    }

    /// Re-evaluates instant k with the noise already drawn for it (after a change of the
    /// quiet period).
    fn arrive_again(&mut self, k: u64) {
        self.evaluate(k, self.last_noise_um);
    }

    #[inline]
    fn evaluate(&mut self, k: u64, noise_um: f64) {
        let out = |b: &PlantBlock| b.c[0] * b.x[0] + b.c[1] * b.x[1];
        let yv_um: f64 = self.vcm.iter().map(out).sum();
        let yp_um: f64 = self.pzt.iter().map(out).sum();
        let y_um = yv_um + yp_um;
        let quiet = k < self.disturbances_from_k;
        let (d_um, noise_um) = if quiet {
            (0.0, 0.0)
        } else {
            (self.rro.value_um(k) + self.nrro.value_um(), noise_um)
        };
        let raw = y_um - d_um + noise_um;
        let step = self.model.adc_step_um;
        let y_meas_um = if step > 0.0 {
            (raw / step).round() * step
        } else {
            raw
        };
        self.current = Sample {
            k,
            t_s: k as f64 * self.model.ts_s,
            y_um,
            yv_um,
            yp_um,
            d_um,
            y_meas_um,
        };
    }

    fn actuator(&self, path: Actuator) -> &ActuatorModel {
        match path {
            Actuator::Vcm => &self.model.vcm,
            Actuator::Pzt => &self.model.pzt,
        }
    }

    /// Frequency response of the continuous model (the actuator's nominal part plus modes,
    /// times its series resonances, eq. 1) from input voltage to head position, µm/V, at
    /// `freq_hz`. No clip, sampling or delay: the plant as a control engineer would draw
    /// its Bode plot.
    pub fn frequency_response(&self, freq_hz: f64, path: Actuator) -> Complex<f64> {
        let s = Complex::new(0.0, std::f64::consts::TAU * freq_hz);
        self.actuator(path)
            .blocks
            .iter()
            .map(|b| b.response(s))
            .sum()
    }

    /// Response of the resonance-compensation notches of `path` at `freq_hz`
    /// (`docs/paper-notes.md`, §II-A): F(s) = Π (s² + 2ζ1 ω s + ω²)/(s² + 2ζ2 ω s + ω²), one notch per mode with
    /// a non-zero frequency (not the nominal part nor a 0 Hz rigid body) and one per series
    /// resonance, ω its frequency, ζ1 its (pole) damping and ζ2 the actuator's
    /// `notch_damping` (defaults 0.05 VCM and 0.05 PZT, the controller's default notches in
    /// crates/servo-node; on the default drive they cancel the resonances exactly).
    pub fn notch_response(&self, freq_hz: f64, path: Actuator) -> Complex<f64> {
        let s = Complex::new(0.0, std::f64::consts::TAU * freq_hz);
        self.actuator(path)
            .notches
            .iter()
            .map(|n| n.response(s))
            .product()
    }

    /// The plant behind its notches: `frequency_response × notch_response`, µm/V (what
    /// the controller's law sees, the shape of the paper's Fig. 2).
    pub fn compensated_response(&self, freq_hz: f64, path: Actuator) -> Complex<f64> {
        self.frequency_response(freq_hz, path) * self.notch_response(freq_hz, path)
    }

    /// The command now held (after clip and DAC), (VCM V, PZT V): what acts on
    /// [t_k, t_k + Td). Stepping with it again is the deadline-miss case (command held).
    pub fn held_command_v(&self) -> (f64, f64) {
        (self.held_vcm_v, self.held_pzt_v)
    }

    /// Amplifier limit of `path`, V (commands beyond it are clipped).
    pub fn amplifier_limit_v(&self, path: Actuator) -> f64 {
        self.actuator(path).limit_v
    }
}
