//! Adaptive notches: each resonance identified from the commands sent and the measured
//! position, and its notch placed on it (`[adaptive]`, [`AdaptiveConfig`]; off by default).
//!
//! One file over 600 lines: the identification, its detectors and the notch placement
//! share one state per resonance and one no-allocation contract on the hot path; split,
//! each part would reach into the others' fields.
//!
//! The paper's notch cancels a resonance exactly where it was identified and leaves an
//! almost undamped mode when the resonance has moved; a robust (split) notch survives the
//! move at a price in phase, so in PES and seek time, at every drive. Drive firmware does
//! what this module does: it identifies its resonances at spin-up, with a known
//! excitation added to the actuators, and goes on identifying them while it follows the
//! track, and places its notches there (the adaptive notch of the HDD literature; e.g.
//! Kang, Chen, Tomizuka, "Adaptive resonance compensation for HDD dual-stage servo";
//! Atsumi et al., "Resonance frequency identification for HDD notch design"). It is the
//! output-error view of an adaptive notch: rather than a notch that minimizes the power of
//! a signal (Nehorai's constrained notch, Regalia's lattice notch, which lock onto the
//! strongest narrowband component of whatever they filter, runout included), a
//! recursive least-squares fit of the resonance itself, whose regressors come from the
//! known commands through the controller's own nominal model.
//!
//! # The identification, per resonance
//!
//! Each entry of `notches.vcm` and `notches.pzt` stands for one resonance R_i(s) in
//! series with its actuator's nominal path P_a (eq. 2–7): y = Σ_a R_a P_a u_a + d, u_a the
//! command actually sent (after the notches, with the excitation). In a band around the
//! entry's design frequency f_i (`band_pct`):
//!
//! - B_i(z) = (1 − z⁻²)²/D_b(z)², a fourth-order band-pass with double zeros at DC (they
//!   cancel the VCM's double integrator) and at Nyquist, D_b the matched poles of
//!   s² + 2(band/100)ω_i s + ω_i²;
//! - x = B_i y (the measured position in the band), z_a = B_i P_a u_a (each actuator's
//!   nominal response in the band, from the exact sampled model with Td and the link
//!   delay, [`crate::estimator::DelayedZoh`], as a stable filter);
//! - x' = x − z_other = R_i z_own + B_i d (the other actuator's resonances and the
//!   actuator's other resonances are far from f_i: ≈ 1 in the band);
//! - R_i(z) = (b0 + b1 z⁻¹ + b2 z⁻²)/(1 + a1 z⁻¹ + a2 z⁻²) is fitted by recursive least
//!   squares on x'_k = −a1 x'_{k−1} − a2 x'_{k−2} + b0 z_k + b1 z_{k−1} + b2 z_{k−2}
//!   (equation error; forgetting factor `forgetting`; the covariance is not inflated
//!   beyond its initial size, so it stays bounded without excitation), on x' and z
//!   filtered by 1/D̂(z) of the current fit (Steiglitz–McBride), whose damping is held
//!   at 0.01 or more (`PREFILTER_ZETA_MIN`: an undamped prefilter locks a fit onto
//!   whatever frequency it has wandered to).
//!
//! The poles z² + a1 z + a2 are the resonance's sampled poles exactly (a zero-order hold
//! keeps the poles of what it samples). The adapted notch's zeros are those poles
//! ([`Biquad::notch_on_poles`]), its poles ζ2 = `adaptive.zeta2` at the same frequency:
//! the paper's notch, placed on the identified resonance instead of the designed one. An
//! estimate is refused unless its poles are complex, within `band_pct` of f_i and damped
//! within `zeta_range`.
//!
//! # When the notches move
//!
//! - *Spin-up*: for `spin_up_id_ms` after the controller starts (or is reset), uniform
//!   white noise of `excitation_*_v` is added to both commands (the law holds the track
//!   meanwhile; the last quarter ramps the noise down), then each identified notch is
//!   placed, and the controller holds the track `spin_up_quiet_ms` more while the ringing
//!   the noise left decays. Seeks are for after the spin-up
//!   ([`AdaptiveConfig::spin_up_samples`]); a seek during it ends it early (the notches
//!   identified so far are placed).
//! - *Track following* (`track_following`): without noise the fit does not move (the
//!   loop's own signals are mostly runout, which the loop feeds back: a fit on them is
//!   biased, and a notch that chased it would make the nominal drive worse). Instead each
//!   band has a detector, the RMS of y through its unit band-pass over about 5 ms: when
//!   one passes `trigger_nm` (a resonance that moved off its notch rings, or the loop
//!   oscillates there), every notch falls back to the file's robust one and the
//!   identification with noise runs again while the head follows the track, then the
//!   notches are placed anew. Not within `hold_ms` of a seek (a seek's own transient is
//!   in the bands).
//!
//! # Gaps in the data
//!
//! The fit needs the input that acted, and a real-time host misses ticks:
//!
//! - a command that came late (the drive held the previous one): the next sample says so
//!   (`wire::FLAG_HELD`) and [`AdaptiveNotches::held`] puts the held command in its place:
//!   exact, nothing lost;
//! - a sample the servo never saw: [`AdaptiveNotches::unseen`] advances the filters with
//!   the last measurement standing in and the held command, and the fits stop for
//!   [`AdaptiveNotches::blank_samples`] (8 time constants of the slowest band-pass,
//!   about 100 samples) while the stand-in's error leaves the band-passes;
//! - a resynchronisation (a safe output, a restarted drive, a long outage): the fits stop
//!   as long ([`AdaptiveNotches::gap`]), from each sample of it.
//!
//! One [`AdaptiveNotches::observe`] per sample: three to eight biquads and a 5×5 RLS
//! update per resonance, in fixed-size arrays; no allocation, no branch that grows with
//! time.

use std::f64::consts::PI;

use crate::config::{AdaptiveConfig, ControllerConfig, NotchSpec};
use crate::estimator::{nominal_model, DelayedZoh};
use crate::notch::{matched_quadratic, Biquad, NotchCascade, MAX_NOTCHES};

/// Most resonances identified: one per notch entry, both actuators.
pub const MAX_BANDS: usize = 2 * MAX_NOTCHES;
/// Parameters of one resonance's fit: a1, a2, b0, b1, b2.
const PARAMS: usize = 5;
/// Initial covariance of the fit (the regressors are positions in µm, 0.01–1 in the band).
const P0: f64 = 1e4;
/// The least damping of the Steiglitz–McBride prefilter 1/D̂ (the fit's own poles are not
/// bounded by it). With 1/D̂ exactly, a fit whose poles are nearly undamped makes the
/// prefilter a near-oscillator at the fit's frequency: it weights the data almost only
/// there and holds the fit where it is, so a fit that wandered onto a wrong frequency
/// locks there (on the quiet drive of member 68 of `drives/family-independent.toml`, the
/// 8.8 kHz band's fit sat at 7.84 kHz with a damping of about 0 from its first 25 ms; the
/// resonance was at 9.30 kHz). 0.01 is wider than every resonance of that family
/// (0.002–0.008) and narrower than the band (`band_pct`): over its 512 drives the
/// notches after the spin-up land within 0.32 % of their resonances on the quiet drive
/// and 0.25 % with the runout (0.005: one VCM notch 1.6 % off; 0.02: 0.97 %; without
/// the floor: 15.7 % and 6.1 %).
const PREFILTER_ZETA_MIN: f64 = 0.01;
/// Commands remembered for the link delay (D + 1 ≤ 9).
const DELAY_SLOTS: usize = node_runtime::MAX_DELAY_PERIODS as usize + 1;

/// Which actuator a resonance belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Actuator {
    /// The VCM (`notches.vcm`).
    Vcm,
    /// The PZT (`notches.pzt`).
    Pzt,
}

/// What is known of one resonance, for reports and tests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResonanceEstimate {
    /// Its actuator.
    pub actuator: Actuator,
    /// The design frequency of its notch entry, Hz.
    pub design_hz: f64,
    /// The current estimate (frequency Hz, pole damping), `None` while refused.
    pub estimate: Option<(f64, f64)>,
    /// The fit's poles as they are (frequency Hz, damping), accepted or not; `None` when
    /// they are not a complex pair inside the unit circle.
    pub fit: Option<(f64, f64)>,
    /// Where its notch is now, Hz; `None`: still the file's notch.
    pub notch_hz: Option<f64>,
    /// Times its fit left the band and started again from the design.
    pub restarts: u32,
    /// Its detector now: the RMS of y in its band over about 5 ms, nm.
    pub detector_nm: f64,
}

/// One actuator's nominal sampled path as y = z⁻¹ (n0 + n1 z⁻¹ + n2 z⁻²)/(1 + d0 z⁻¹ +
/// d1 z⁻²) u.
#[derive(Clone, Copy, Debug)]
struct Path {
    n: [f64; 3],
    d: [f64; 2],
}

fn nominal_paths(cfg: &ControllerConfig) -> [Path; 2] {
    let (a, b, _) = nominal_model(&cfg.plant);
    let z = DelayedZoh::new(&a, &b, cfg.timing.ts_s, cfg.timing.td_s);
    std::array::from_fn(|j| {
        let i = 2 * j;
        let phi = |r: usize, c: usize| z.phi[(i + r, i + c)];
        let gn = [z.gamma_new[(i, j)], z.gamma_new[(i + 1, j)]];
        let go = [z.gamma_old[(i, j)], z.gamma_old[(i + 1, j)]];
        // Markov parameters of the block with C = [1, 0]: h1 = C Γn, h2 = C (Φ Γn + Γo),
        // h3 = C Φ (Φ Γn + Γo); the numerator is D(z⁻¹)·H(z⁻¹) (finite: Cayley–Hamilton).
        let v2 = [
            phi(0, 0) * gn[0] + phi(0, 1) * gn[1] + go[0],
            phi(1, 0) * gn[0] + phi(1, 1) * gn[1] + go[1],
        ];
        let (h1, h2) = (gn[0], v2[0]);
        let h3 = phi(0, 0) * v2[0] + phi(0, 1) * v2[1];
        let d0 = -(phi(0, 0) + phi(1, 1));
        let d1 = phi(0, 0) * phi(1, 1) - phi(0, 1) * phi(1, 0);
        Path {
            n: [h1, h2 + d0 * h1, h3 + d0 * h2 + d1 * h1],
            d: [d0, d1],
        }
    })
}

/// B·P_a for one band and actuator: up to three biquads in series.
#[derive(Clone, Copy, Debug)]
struct ModelFilter {
    stages: [Biquad; 3],
}

impl ModelFilter {
    fn new(actuator: Actuator, path: &Path, band: [f64; 2]) -> Self {
        let own = Biquad::from_coefficients(path.n, band);
        match actuator {
            // (1 − z⁻¹)² of B cancels the double integrator's denominator exactly.
            Actuator::Vcm => Self {
                stages: [
                    Biquad::from_coefficients([1.0, 2.0, 1.0], band),
                    own,
                    Biquad::IDENTITY,
                ],
            },
            Actuator::Pzt => Self {
                stages: [
                    Biquad::from_coefficients([1.0, 0.0, -1.0], band),
                    Biquad::from_coefficients([1.0, 0.0, -1.0], path.d),
                    own,
                ],
            },
        }
    }

    #[inline]
    fn process(&mut self, u: f64) -> f64 {
        self.stages.iter_mut().fold(u, |v, s| s.process(v))
    }
}

/// One resonance: its band filters, its fit and what has been done with it.
#[derive(Clone, Copy, Debug)]
struct Band {
    actuator: Actuator,
    design_hz: f64,
    /// Its first stage in its actuator's cascade, and how many it has (2 when split).
    stage: usize,
    stages: usize,
    x: [Biquad; 2],
    model: [ModelFilter; 2],
    /// The sample period, s.
    ts_s: f64,
    /// The other resonances' current fits R̂_j, slot j (identity at j = this band): on the
    /// own actuator's model output for those of the same actuator, on the other's for
    /// the rest, so that the fit sees each path with every other resonance in it.
    chain: [Biquad; MAX_BANDS],
    /// 1/D̂(z) of the current fit on x' and on z (Steiglitz–McBride: the equation error
    /// weighted by 1/|D̂|² is the output error, which puts the fit's weight on the
    /// resonance instead of on the band around it).
    pre: [Biquad; 2],
    /// The largest pole radius of `pre`: e^(−ζ ω Ts) at ζ = [`PREFILTER_ZETA_MIN`] and the
    /// design frequency.
    pre_radius_max: f64,
    /// x'_{k−1}, x'_{k−2}, z_{k−1}, z_{k−2}.
    past: [f64; 4],
    theta: [f64; PARAMS],
    p: [[f64; PARAMS]; PARAMS],
    /// The fit it starts from (and goes back to when it leaves the band).
    prior: [f64; PARAMS],
    /// Times the fit went back to its prior.
    restarts: u32,
    band_pct: f64,
    notch_hz: Option<f64>,
    /// Its detector: y through the unit band-pass, and the mean square of that over
    /// about 5 ms [µm²].
    detector: Biquad,
    power_um2: f64,
}

/// The identification of every resonance and the notches it moves (see the module docs).
#[derive(Clone, Debug)]
pub struct AdaptiveNotches {
    cfg: AdaptiveConfig,
    ts_s: f64,
    bands: [Option<Band>; MAX_BANDS],
    /// Samples since the start; the identification ends at `id_samples`.
    k: usize,
    id_samples: usize,
    /// The identification and its quiet: the detectors watch from here on.
    ready_samples: usize,
    hold_samples: usize,
    /// Samples since the last seek (saturating).
    since_seek: usize,
    /// The file's notches, which a re-identification falls back on.
    fallback: [NotchCascade; 2],
    /// Re-identifications started while following the track.
    reidentifications: u32,
    /// Commands that acted, newest first, per actuator: those sent, with a held one in
    /// place of each the drive did not apply (for the link delay D, and one more: the
    /// command a hold repeats).
    sent: [[f64; DELAY_SLOTS + 1]; 2],
    /// The last measurement, which stands for an unseen sample's.
    last_y_um: f64,
    /// Samples left before the fits update again, after a gap in the data
    /// ([`AdaptiveNotches::gap`]).
    blank: usize,
    /// A gap's blank: 8 time constants of the slowest band-pass.
    blank_samples: usize,
    delay: usize,
    noise: u64,
    /// Per actuator, its bands' band-passes at unit gain (the excitation goes where the
    /// resonances are, not to the low frequencies the loop would fight).
    shaping: [[Biquad; MAX_NOTCHES]; 2],
}

const NOISE_SEED: u64 = 0x9e37_79b9_7f4a_7c15;

impl AdaptiveNotches {
    /// The identification for a validated configuration; `None` when `adaptive.enabled`
    /// is false.
    pub fn new(cfg: &ControllerConfig) -> Option<Self> {
        let a = &cfg.adaptive;
        if !a.enabled {
            return None;
        }
        let ts = cfg.timing.ts_s;
        let paths = nominal_paths(cfg);
        let mut bands = [None; MAX_BANDS];
        let mut n = 0;
        for (actuator, list) in [
            (Actuator::Vcm, &cfg.notches.vcm),
            (Actuator::Pzt, &cfg.notches.pzt),
        ] {
            let mut stage = 0;
            for spec in list {
                let stages = spec.stages().iter().flatten().count();
                bands[n] = Some(Band::new(actuator, spec, stage, stages, &paths, a, ts));
                stage += stages;
                n += 1;
            }
        }
        for band in bands.iter_mut().flatten() {
            band.detector = band.unit_band_pass();
        }
        let mut shaping = [[Biquad::from_coefficients([0.0; 3], [0.0; 2]); MAX_NOTCHES]; 2];
        let mut used = [0; 2];
        for band in bands.iter().flatten() {
            let a = match band.actuator {
                Actuator::Vcm => 0,
                Actuator::Pzt => 1,
            };
            if used[a] < MAX_NOTCHES {
                shaping[a][used[a]] = band.unit_band_pass();
                used[a] += 1;
            }
        }
        // The band-passes carry a gap's error for e^(−t/τ), τ = 1/(ζ_b ω_i), ζ_b =
        // band_pct/100 (their double poles: t·e^(−t/τ), 0.3 % of it left at 8 τ). The
        // prefilter 1/D̂ does not lengthen it: D̂ ≈ the resonance's A, and A/D̂ ≈ 1 on
        // the equation error. At the default drive's 4.2 kHz and 12 %: 101 samples.
        let blank_samples = bands
            .iter()
            .flatten()
            .map(|b| (8.0 / (a.band_pct / 100.0 * 2.0 * PI * b.design_hz * ts)).ceil() as usize)
            .max()
            .unwrap_or(0);
        Some(Self {
            last_y_um: 0.0,
            blank: 0,
            blank_samples,
            shaping,
            cfg: a.clone(),
            ts_s: ts,
            bands,
            k: 0,
            id_samples: a.id_samples(ts),
            ready_samples: a.spin_up_samples(ts),
            hold_samples: ((a.hold_ms * 1e-3) / ts).round() as usize,
            since_seek: usize::MAX,
            fallback: [
                NotchCascade::new(&cfg.notches.vcm, ts, cfg.notches.method),
                NotchCascade::new(&cfg.notches.pzt, ts, cfg.notches.method),
            ],
            reidentifications: 0,
            sent: [[0.0; DELAY_SLOTS + 1]; 2],
            delay: cfg.timing.delay_periods as usize,
            noise: NOISE_SEED,
        })
    }

    /// Whether the spin-up identification still runs (noise on the commands).
    pub fn identifying(&self) -> bool {
        self.k < self.id_samples
    }

    /// One sample: the measured position `y_meas_um` in, every fit updated with it and
    /// with the commands sent so far; the notches placed when the spin-up ends, or moved
    /// while following the track (see the module docs).
    pub fn observe(&mut self, y_meas_um: f64, vcm: &mut NotchCascade, pzt: &mut NotchCascade) {
        let u = [self.sent[0][self.delay], self.sent[1][self.delay]];
        let spin_up_ends = self.k + 1 == self.id_samples;
        let fit = self.identifying() && self.blank == 0;
        self.blank = self.blank.saturating_sub(1);
        self.last_y_um = y_meas_um;
        let mut others = [None; MAX_BANDS];
        for (slot, band) in others.iter_mut().zip(&self.bands) {
            *slot = band
                .as_ref()
                .and_then(|b| b.fitted().map(|r| (b.actuator, r)));
        }
        let mut alarm = false;
        for (me, band) in self.bands.iter_mut().enumerate() {
            let Some(band) = band.as_mut() else {
                continue;
            };
            band.update(y_meas_um, u, &others, me, fit, self.cfg.forgetting);
            alarm |= band.alarm(self.cfg.trigger_nm);
            if spin_up_ends {
                let cascade = match band.actuator {
                    Actuator::Vcm => &mut *vcm,
                    Actuator::Pzt => &mut *pzt,
                };
                band.place(cascade, &self.cfg, self.ts_s);
            }
        }
        // The detectors watch only once the spin-up's quiet is over (the ringing the
        // noise left is no resonance that moved), from a clean start.
        if self.k == self.ready_samples {
            for band in self.bands.iter_mut().flatten() {
                band.power_um2 = 0.0;
            }
        }
        let armed = self.k > self.ready_samples;
        let quiet_since_seek = self.since_seek >= self.hold_samples;
        if alarm && armed && self.cfg.track_following && quiet_since_seek {
            self.reidentify(vcm, pzt);
        }
        self.since_seek = self.since_seek.saturating_add(1);
        self.k = self.k.saturating_add(1);
    }

    /// The excitation to add to this sample's commands \[V\]: uniform white noise of peak
    /// `excitation_*_v` through the actuator's band-passes (unit gain at each band's
    /// centre) during the identification, ramped down over its last quarter; 0 after, and
    /// 0 on the PZT unless `pzt` (VCM-only control sends the PZT nothing).
    pub fn excitation(&mut self, pzt: bool) -> [f64; 2] {
        if !self.identifying() {
            return [0.0; 2];
        }
        let ramp_from = self.id_samples - self.id_samples / 4;
        let gain = if self.k < ramp_from {
            1.0
        } else {
            (self.id_samples - self.k) as f64 / (self.id_samples - ramp_from) as f64
        };
        let w = [self.uniform(), self.uniform()];
        let peak = [
            self.cfg.excitation_vcm_v,
            if pzt { self.cfg.excitation_pzt_v } else { 0.0 },
        ];
        let mut out = [0.0; 2];
        for a in 0..2 {
            let shaped: f64 = self.shaping[a].iter_mut().map(|s| s.process(w[a])).sum();
            out[a] = gain * peak[a] * shaped;
        }
        out
    }

    /// The commands this sample sent \[V\] (after the notches, with the excitation).
    pub fn sent(&mut self, u_vcm_v: f64, u_pzt_v: f64) {
        for (slots, u) in self.sent.iter_mut().zip([u_vcm_v, u_pzt_v]) {
            slots.copy_within(0..DELAY_SLOTS, 1);
            slots[0] = u;
        }
    }

    /// The sample about to be observed says that the tick before it did not apply the
    /// command due at it (`wire::FLAG_HELD`): the drive held the one it applied before.
    /// The fits take that one as the input of that tick (exact, so nothing is lost).
    /// Call before [`AdaptiveNotches::observe`].
    pub fn held(&mut self) {
        for slots in &mut self.sent {
            slots[self.delay] = slots[self.delay + 1];
        }
    }

    /// A sample the servo never saw (it fell behind; the drive held the last command
    /// over its tick): the filters advance over it with the last measurement in its
    /// place and that command, the fits stop for [`AdaptiveNotches::blank_samples`] (the
    /// band-passes forget the stand-in's error), the spin-up's clock goes on.
    pub fn unseen(&mut self, vcm: &mut NotchCascade, pzt: &mut NotchCascade) {
        self.gap();
        self.observe(self.last_y_um, vcm, pzt);
        let held = [self.sent[0][0], self.sent[1][0]];
        self.sent(held[0], held[1]);
    }

    /// The data has a gap the fits must not see (a resynchronisation: the drive applied
    /// its safe output, or it restarted, or an outage was too long): the fits stop for
    /// [`AdaptiveNotches::blank_samples`] from the next sample on.
    pub fn gap(&mut self) {
        self.blank = self.blank_samples;
    }

    /// How many samples the fits stop for after a gap in the data: 8 time constants of
    /// the slowest band-pass, 1/(ζ_b ω) with ζ_b = `band_pct`/100.
    pub fn blank_samples(&self) -> usize {
        self.blank_samples
    }

    /// A resonance has shown itself while following the track (its band's detector over
    /// `trigger_nm`): every notch goes back to the file's (robust) one, its memory kept,
    /// and the identification with noise runs again from the fits as they are.
    fn reidentify(&mut self, vcm: &mut NotchCascade, pzt: &mut NotchCascade) {
        for (cascade, fallback) in [&mut *vcm, &mut *pzt].into_iter().zip(&self.fallback) {
            for (i, stage) in fallback.stages().iter().enumerate() {
                cascade.stage_mut(i).retune(stage);
            }
        }
        for band in self.bands.iter_mut().flatten() {
            band.restart_covariance();
        }
        self.k = 0;
        self.reidentifications += 1;
    }

    /// Re-identifications started while following the track.
    pub fn reidentifications(&self) -> u32 {
        self.reidentifications
    }

    /// A seek: the identification (if it still runs) ends now, the notches identified so
    /// far are placed, and a notch moves only after `hold_ms` without a seek.
    pub fn on_seek(&mut self, vcm: &mut NotchCascade, pzt: &mut NotchCascade) {
        if self.identifying() {
            self.k = self.id_samples;
            for band in self.bands.iter_mut().flatten() {
                let cascade = match band.actuator {
                    Actuator::Vcm => &mut *vcm,
                    Actuator::Pzt => &mut *pzt,
                };
                band.place(cascade, &self.cfg, self.ts_s);
            }
        }
        self.since_seek = 0;
    }

    /// What is known of each resonance, in the order of `notches.vcm` then `notches.pzt`.
    pub fn estimates(&self) -> impl Iterator<Item = ResonanceEstimate> + '_ {
        self.bands.iter().flatten().map(|b| ResonanceEstimate {
            actuator: b.actuator,
            design_hz: b.design_hz,
            estimate: b.estimate(&self.cfg, self.ts_s),
            fit: b.poles(self.ts_s),
            notch_hz: b.notch_hz,
            restarts: b.restarts,
            detector_nm: b.power_um2.sqrt() * 1e3,
        })
    }

    /// Uniform in [−1, 1) (xorshift64*: deterministic, no allocation).
    fn uniform(&mut self) -> f64 {
        let mut x = self.noise;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.noise = x;
        let r = x.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        (r as f64) / ((1u64 << 52) as f64) - 1.0
    }
}

impl Band {
    fn new(
        actuator: Actuator,
        spec: &NotchSpec,
        stage: usize,
        stages: usize,
        paths: &[Path; 2],
        a: &AdaptiveConfig,
        ts_s: f64,
    ) -> Self {
        let w = 2.0 * PI * spec.freq_hz;
        let band = matched_quadratic(a.band_pct / 100.0, w, ts_s);
        let bp = Biquad::from_coefficients([1.0, 0.0, -1.0], band);
        // The prior: the resonance where it was designed, its poles at the notch's ζ1,
        // its zeros at ζ2 (unit DC gain).
        let poles = matched_quadratic(spec.zeta1.max(a.zeta_range[0]), w, ts_s);
        let zeros = matched_quadratic(a.zeta2, w, ts_s);
        let g = (1.0 + poles[0] + poles[1]) / (1.0 + zeros[0] + zeros[1]);
        let mut p = [[0.0; PARAMS]; PARAMS];
        for (i, row) in p.iter_mut().enumerate() {
            row[i] = P0;
        }
        Self {
            ts_s,
            actuator,
            design_hz: spec.freq_hz,
            stage,
            stages,
            x: [bp; 2],
            model: [
                ModelFilter::new(Actuator::Vcm, &paths[0], band),
                ModelFilter::new(Actuator::Pzt, &paths[1], band),
            ],
            chain: [Biquad::IDENTITY; MAX_BANDS],
            pre: [Biquad::from_coefficients([1.0, 0.0, 0.0], poles); 2],
            pre_radius_max: (-PREFILTER_ZETA_MIN * w * ts_s).exp(),
            past: [0.0; 4],
            theta: [poles[0], poles[1], g, g * zeros[0], g * zeros[1]],
            prior: [poles[0], poles[1], g, g * zeros[0], g * zeros[1]],
            restarts: 0,
            band_pct: a.band_pct,
            p,
            notch_hz: None,
            detector: Biquad::IDENTITY,
            power_um2: 0.0,
        }
    }

    /// The band's band-pass (1 − z⁻²)/D_b(z), scaled to unit gain at its centre.
    fn unit_band_pass(&self) -> Biquad {
        let bp = self.x[0];
        let g = bp.frequency_response(self.design_hz, self.ts_s).norm();
        let [b0, b1, b2, a1, a2] = bp.coefficients();
        Biquad::from_coefficients([b0 / g, b1 / g, b2 / g], [a1, a2])
    }

    /// The fit as a biquad, if its poles are stable (a fit that wandered out of the unit
    /// circle would make the other bands' chains diverge).
    fn fitted(&self) -> Option<Biquad> {
        let (a1, a2) = (self.theta[0], self.theta[1]);
        let stable = a2 < 0.9999 && a1.abs() < 1.0 + a2;
        stable.then(|| {
            Biquad::from_coefficients([self.theta[2], self.theta[3], self.theta[4]], [a1, a2])
        })
    }

    /// The band's filters and one RLS step; `others` are every band's fit (slot j).
    fn update(
        &mut self,
        y_um: f64,
        u: [f64; 2],
        others: &[Option<(Actuator, Biquad)>; MAX_BANDS],
        me: usize,
        fit: bool,
        forgetting: f64,
    ) {
        let d = self.detector.process(y_um);
        // About 5 ms of memory (200 samples).
        self.power_um2 += (d * d - self.power_um2) / 200.0;
        let x = self.x.iter_mut().fold(y_um, |v, s| s.process(v));
        let mut z = [self.model[0].process(u[0]), self.model[1].process(u[1])];
        for (j, other) in others.iter().enumerate() {
            if let (Some((actuator, r)), true) = (other, j != me) {
                let stage = &mut self.chain[j];
                stage.retune(r);
                let a = match actuator {
                    Actuator::Vcm => 0,
                    Actuator::Pzt => 1,
                };
                z[a] = stage.process(z[a]);
            }
        }
        let (own, other) = match self.actuator {
            Actuator::Vcm => (z[0], z[1]),
            Actuator::Pzt => (z[1], z[0]),
        };
        if self.fitted().is_some() {
            // The prefilter's poles are the fit's, moved in to at most `pre_radius_max`
            // (a damping of at least PREFILTER_ZETA_MIN), so that its weight stays on the
            // band around the fit.
            let (mut a1, mut a2) = (self.theta[0], self.theta[1]);
            let r_max = self.pre_radius_max;
            if a2 > r_max * r_max {
                a1 *= r_max / a2.sqrt();
                a2 = r_max * r_max;
            }
            let inverse = Biquad::from_coefficients([1.0, 0.0, 0.0], [a1, a2]);
            for p in &mut self.pre {
                p.retune(&inverse);
            }
        }
        let xr = self.pre[0].process(x - other);
        let own = self.pre[1].process(own);
        if !fit {
            self.past = [xr, self.past[0], own, self.past[2]];
            return;
        }
        let phi = [
            -self.past[0],
            -self.past[1],
            own,
            self.past[2],
            self.past[3],
        ];
        self.past = [xr, self.past[0], own, self.past[2]];
        let mut pphi = [0.0; PARAMS];
        for (i, row) in self.p.iter().enumerate() {
            pphi[i] = row.iter().zip(&phi).map(|(a, b)| a * b).sum();
        }
        let denom = forgetting + phi.iter().zip(&pphi).map(|(a, b)| a * b).sum::<f64>();
        if !(denom.is_finite() && denom > 0.0) {
            return;
        }
        let err = xr - phi.iter().zip(&self.theta).map(|(a, b)| a * b).sum::<f64>();
        // Forget only while the covariance is below its initial size: without excitation
        // it would grow without bound (wind-up).
        let trace: f64 = (0..PARAMS).map(|i| self.p[i][i]).sum();
        let lambda = if trace < P0 * PARAMS as f64 {
            forgetting
        } else {
            1.0
        };
        let before = (self.theta, self.p);
        for i in 0..PARAMS {
            let k = pphi[i] / denom;
            self.theta[i] += k * err;
            for (p_ij, pphi_j) in self.p[i].iter_mut().zip(&pphi) {
                *p_ij = (*p_ij - k * pphi_j) / lambda;
            }
        }
        // Projection: a step that takes the poles out of the unit circle (or makes them
        // real) is undone, so the prefilter 1/D̂ stays stable.
        let Some((f_hz, zeta)) = self.poles(self.ts_s).filter(|_| self.fitted().is_some()) else {
            (self.theta, self.p) = before;
            return;
        };
        // A fit that wandered out of its band (onto another resonance, or onto nothing)
        // starts again from its prior: the recursion's only unbounded failure, bounded.
        if (f_hz / self.design_hz - 1.0).abs() * 100.0 > 1.5 * self.band_pct || zeta > 0.5 {
            self.theta = self.prior;
            self.p = [[0.0; PARAMS]; PARAMS];
            for (i, row) in self.p.iter_mut().enumerate() {
                row[i] = P0;
            }
            self.restarts += 1;
        }
    }

    /// The fit's poles as (frequency Hz, damping), if acceptable (complex, in the band,
    /// damped within the range).
    fn estimate(&self, a: &AdaptiveConfig, ts_s: f64) -> Option<(f64, f64)> {
        let (f_hz, zeta) = self.poles(ts_s)?;
        let in_band = (f_hz / self.design_hz - 1.0).abs() * 100.0 <= a.band_pct;
        // Below the range the damping is taken as its lower end: a notch whose zeros are
        // damped less than the resonance's poles leaves a dip, never a peak.
        (in_band && zeta <= a.zeta_range[1]).then_some((f_hz, zeta.max(a.zeta_range[0])))
    }

    /// Whether the detector's RMS is over `trigger_nm`.
    fn alarm(&self, trigger_nm: f64) -> bool {
        self.power_um2.sqrt() * 1e3 > trigger_nm
    }

    /// A new identification: the fit keeps its parameters, its covariance starts again.
    fn restart_covariance(&mut self) {
        self.p = [[0.0; PARAMS]; PARAMS];
        for (i, row) in self.p.iter_mut().enumerate() {
            row[i] = P0;
        }
    }

    /// The fit's poles (frequency Hz, damping) when they are a complex pair inside the
    /// unit circle.
    fn poles(&self, ts_s: f64) -> Option<(f64, f64)> {
        let (a1, a2) = (self.theta[0], self.theta[1]);
        if !(a2 > 0.0 && a2 < 1.0 && a1 * a1 < 4.0 * a2) {
            return None;
        }
        let r = a2.sqrt();
        let theta = (-a1 / (2.0 * r)).acos();
        let sigma = r.ln() / ts_s;
        let wd = theta / ts_s;
        let wn = (sigma * sigma + wd * wd).sqrt();
        Some((wn / (2.0 * PI), -sigma / wn))
    }

    /// Places the notch on the estimate, if there is one.
    fn place(&mut self, cascade: &mut NotchCascade, a: &AdaptiveConfig, ts_s: f64) {
        let Some((f_hz, zeta)) = self.estimate(a, ts_s) else {
            return;
        };
        let poles = matched_quadratic(zeta, 2.0 * PI * f_hz, ts_s);
        let notch = Biquad::notch_on_poles(poles, f_hz, a.zeta2, ts_s);
        cascade.stage_mut(self.stage).retune(&notch);
        for extra in 1..self.stages {
            cascade
                .stage_mut(self.stage + extra)
                .retune(&Biquad::IDENTITY);
        }
        self.notch_hz = Some(f_hz);
    }
}
