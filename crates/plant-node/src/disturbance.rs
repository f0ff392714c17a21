//! The seeded disturbance generators: RRO, NRRO, measurement noise and VCM force.
//!
//! Each random generator has its own ChaCha8 stream of the one seed (NRRO, measurement
//! noise and force are streams 1, 2 and 3), so switching one off does not change the
//! numbers the others draw, and the same seed gives the same numbers on every machine.

use std::f64::consts::TAU;

use nalgebra::{DVector, SymmetricEigen, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::model::{NrroModel, RroModel};
use crate::zoh::Segment;

/// ChaCha8 stream of the NRRO driving noise (and its initial state).
const STREAM_NRRO: u64 = 1;
/// ChaCha8 stream of the measurement noise.
const STREAM_SENSOR: u64 = 2;
/// ChaCha8 stream of the VCM force noise.
const STREAM_FORCE: u64 = 3;

/// Samples between exact re-evaluations of the RRO phasors (which are otherwise rotated
/// by one multiplication per sample, so a sample costs no `sin`). The re-evaluation depends
/// only on k, so the sequence is deterministic; between two of them the rotation adds at
/// most ~1e-13 relative error.
const RRO_RENORM_SAMPLES: u64 = 1024;

pub(crate) fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// One RRO harmonic as a rotating phasor (cos θ_k, sin θ_k).
#[derive(Clone, Debug)]
pub(crate) struct Phasor {
    amp_um: f64,
    /// Cycles per sample of this harmonic (f · Ts).
    cycles_per_sample: f64,
    /// Phase at t = 0, cycles.
    phase_cycles: f64,
    rot_cos: f64,
    rot_sin: f64,
    cos: f64,
    sin: f64,
}

impl Phasor {
    fn set_exact(&mut self, k: u64) {
        let cycles = k as f64 * self.cycles_per_sample + self.phase_cycles;
        let (s, c) = (TAU * (cycles - cycles.floor())).sin_cos();
        self.cos = c;
        self.sin = s;
    }
}

/// Repeatable runout generator, evaluated at the sample instants.
#[derive(Clone, Debug)]
pub(crate) enum Rro {
    Off,
    Harmonics(Vec<Phasor>),
    Table {
        /// Spindle revolutions per sample.
        rev_per_sample: f64,
        values_um: Vec<f64>,
    },
}

impl Rro {
    pub fn new(model: &RroModel, ts_s: f64) -> Self {
        match model {
            RroModel::Off => Rro::Off,
            RroModel::Harmonics(h) => Rro::Harmonics(
                h.iter()
                    .map(|&(f_hz, amp_um, phase_rad)| {
                        let cycles_per_sample = f_hz * ts_s;
                        let (rot_sin, rot_cos) = (TAU * cycles_per_sample).sin_cos();
                        let mut p = Phasor {
                            amp_um,
                            cycles_per_sample,
                            phase_cycles: phase_rad / TAU,
                            rot_cos,
                            rot_sin,
                            cos: 1.0,
                            sin: 0.0,
                        };
                        p.set_exact(0);
                        p
                    })
                    .collect(),
            ),
            RroModel::Table { rev_hz, values_um } => Rro::Table {
                rev_per_sample: rev_hz * ts_s,
                values_um: values_um.clone(),
            },
        }
    }

    /// RRO at sample k (µm). For the harmonics, the phasors must be at k.
    #[inline]
    pub fn value_um(&self, k: u64) -> f64 {
        match self {
            Rro::Off => 0.0,
            Rro::Harmonics(h) => h.iter().map(|p| p.amp_um * p.sin).sum(),
            Rro::Table {
                rev_per_sample,
                values_um,
            } => {
                let n = values_um.len();
                let rev = k as f64 * rev_per_sample;
                let pos = (rev - rev.floor()) * n as f64;
                // pos can round to n when rev is just below an integer.
                let i = (pos.floor() as usize).min(n - 1);
                let frac = pos - i as f64;
                let next = if i + 1 == n { 0 } else { i + 1 };
                values_um[i] + (values_um[next] - values_um[i]) * frac
            }
        }
    }

    /// Moves the phasors from sample k−1 to sample `k`.
    #[inline]
    pub fn advance_to(&mut self, k: u64) {
        if let Rro::Harmonics(h) = self {
            if k.is_multiple_of(RRO_RENORM_SAMPLES) {
                h.iter_mut().for_each(|p| p.set_exact(k));
            } else {
                for p in h.iter_mut() {
                    let c = p.cos * p.rot_cos - p.sin * p.rot_sin;
                    let s = p.sin * p.rot_cos + p.cos * p.rot_sin;
                    p.cos = c;
                    p.sin = s;
                }
            }
        }
    }
}

/// Non-repeatable runout: unit white noise through the scaled shaping sections.
#[derive(Clone, Debug)]
pub(crate) struct Nrro {
    sections: Vec<(Segment, Vector2<f64>)>,
    rng: ChaCha8Rng,
}

impl Nrro {
    /// Starts in the stationary distribution (state drawn from the stationary covariance),
    /// so the NRRO has its configured variance from sample 0 on.
    pub fn new(model: Option<&NrroModel>, seed: u64) -> Self {
        let mut rng = stream(seed, STREAM_NRRO);
        let Some(model) = model else {
            return Nrro {
                sections: Vec::new(),
                rng,
            };
        };
        let n = model.covariance.nrows();
        let eig = SymmetricEigen::new(model.covariance.clone());
        let z = DVector::from_iterator(n, (0..n).map(|_| StandardNormal.sample(&mut rng)));
        let scaled = DVector::from_iterator(
            n,
            eig.eigenvalues
                .iter()
                .zip(z.iter())
                .map(|(l, zi): (&f64, &f64)| l.max(0.0).sqrt() * zi),
        );
        let x0 = &eig.eigenvectors * scaled;
        let sections = model
            .segments
            .iter()
            .enumerate()
            .map(|(i, s)| (*s, Vector2::new(x0[2 * i], x0[2 * i + 1])))
            .collect();
        Nrro { sections, rng }
    }

    #[inline]
    pub fn value_um(&self) -> f64 {
        self.sections.iter().map(|(_, x)| x[0]).sum()
    }

    #[inline]
    pub fn advance(&mut self) {
        if self.sections.is_empty() {
            return;
        }
        let w: f64 = StandardNormal.sample(&mut self.rng);
        for (seg, x) in self.sections.iter_mut() {
            *x = seg.apply(x, w);
        }
    }
}

/// White Gaussian noise of a given standard deviation (0 = off, draws nothing).
#[derive(Clone, Debug)]
pub(crate) struct WhiteNoise {
    std: f64,
    rng: ChaCha8Rng,
}

impl WhiteNoise {
    pub fn sensor(std_um: f64, seed: u64) -> Self {
        WhiteNoise {
            std: std_um,
            rng: stream(seed, STREAM_SENSOR),
        }
    }

    pub fn force(std_v: f64, seed: u64) -> Self {
        WhiteNoise {
            std: std_v,
            rng: stream(seed, STREAM_FORCE),
        }
    }

    #[inline]
    pub fn draw(&mut self) -> f64 {
        if self.std == 0.0 {
            0.0
        } else {
            let w: f64 = StandardNormal.sample(&mut self.rng);
            self.std * w
        }
    }
}
