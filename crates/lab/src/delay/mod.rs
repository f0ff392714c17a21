//! `launch delay`: what the paper's controller does behind a link delay of D whole
//! periods (the command answering sample k acts at t_k + Td + D·Ts), for D = 0 up to
//! `--max-delay`, in process on the emulated drive, with the controller told D
//! (`timing.delay_periods` = D) and, for the loops, not told (`timing.delay_periods` = 0
//! while the drive runs D).
//!
//! - the PZT loop (γ fixed to 1) and the VCM loop (γ = 0), each measured by sine
//!   injection at its actuator's command on the quiet drive ([`loopgain`]): crossover,
//!   phase margin, gain margin;
//! - track following with every disturbance on, `launch paper`'s run
//!   ([`crate::paper::run_track_following`]): PES 3σ by the monitor's [`pes_stats`];
//! - the paper's Table I seeks, `launch paper`'s protocol ([`crate::paper::run_seek`]):
//!   settling times by the monitor's `seek_metrics`.
//!
//! On the nominal model a told controller loses nothing (its loop is the undelayed one
//! shifted by D samples, `crates/servo-node/tests/it/delay.rs`); what D costs shows on
//! the emulated drive and in the margins measured here.
//!
//! [`render`] prints the tables.

pub mod loopgain;
pub mod render;

use monitor::pes_stats;
use plant_node::DriveConfig;
use serde::Serialize;
use servo_node::{ControllerConfig, Mode};

use crate::inproc::ClosedLoopError;
use crate::paper::{run_seek, run_track_following, PaperSetup, TABLE1_LENGTHS_UM};
use crate::seek::SeekRunError;
use loopgain::{log_grid, margins, measure_loop, Injection, LoopPoint, Margins, Path};

pub use render::render_text;

/// The phase margin below which a loop is called marginal, degrees (the usual design
/// floor of a servo loop).
pub const MARGINAL_PHASE_MARGIN_DEG: f64 = 30.0;

/// `launch delay` options.
#[derive(clap::Args, Debug, Clone)]
pub struct DelayArgs {
    /// The largest link delay D studied, whole periods (0..=8): D = 0, 1, …, this.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(0..=8))]
    pub max_delay: u32,
    /// Seed of the drive's runout and noise (track following).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the results as JSON instead of tables (with every measured point).
    #[arg(long)]
    pub json: bool,
}

/// What to run.
#[derive(Clone, Debug)]
pub struct DelaySetup {
    /// The drive and controller (`launch paper`'s), the seed and the track-following
    /// window. The controller's `timing.delay_periods` is set per D.
    pub paper: PaperSetup,
    /// D = 0 ..= this.
    pub max_delay: u32,
    /// The frequency grid: from, to (Hz) and number of points (log-spaced).
    pub grid: (f64, f64, usize),
    /// The PZT loop's injection.
    pub pzt: Injection,
    /// The VCM loop's injection.
    pub vcm: Injection,
}

impl Default for DelaySetup {
    fn default() -> Self {
        Self {
            paper: PaperSetup::default(),
            max_delay: 4,
            // Below 200 Hz both loops are far above 0 dB or far below; 15 kHz is 0.75 of
            // Nyquist. 48 points: 6.5 % apart, so a delay of Td + 4 Ts (110 µs) turns the
            // phase by under 60° from one point to the next even at 15 kHz (unwrapping
            // needs < 180°).
            grid: (200.0, 15_000.0, 48),
            // 0.1 V is 8 % of the PZT law's saturation ū2 = 1.25 V (linear, with the loop's
            // own command far from it), and 43 nm of PZT at DC: 40 times the ADC's 1 nm.
            // 100 ms of transient: a loop with 1° of phase margin at 2.4 kHz (ζ ≈ 0.01,
            // τ ≈ 7 ms) has decayed by e^-15; then a 100 ms window (20 Hz bins, whole
            // periods in each half).
            pzt: Injection {
                amplitude_v: 0.1,
                settle_samples: 4000,
                window_samples: 4000,
            },
            // 0.02 V on the VCM (ū1 = 3 V): b1/ω² makes it 2 µm of head motion at 200 Hz
            // open-loop, inside PTOS's ±9 µm linear region.
            vcm: Injection {
                amplitude_v: 0.02,
                settle_samples: 4000,
                window_samples: 4000,
            },
        }
    }
}

/// One loop at one D, told and not told.
#[derive(Clone, Debug, Serialize)]
pub struct LoopPair {
    /// The controller told D.
    pub told: Margins,
    /// The controller not told (it assumes D = 0).
    pub not_told: Margins,
}

/// How a seek ended.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "outcome")]
pub enum SeekOutcome {
    /// Entered and stayed within ±5 % of the length, ms after the seek was asked.
    Settled {
        /// Settling time, ms.
        ms: f64,
    },
    /// Still outside ±5 % at the end of the 5 ms record.
    DoesNotSettle,
    /// The loop diverged (a position went non-finite).
    Unstable,
}

/// Everything at one D.
#[derive(Clone, Debug, Serialize)]
pub struct DelayRow {
    /// The link delay D, periods.
    pub delay_periods: u32,
    /// The PZT loop (γ = 1).
    pub pzt: LoopPair,
    /// The VCM loop (γ = 0).
    pub vcm: LoopPair,
    /// Track-following PES 3σ with every disturbance on, controller told D, nm; `None`
    /// if the loop diverged.
    pub pes_3sigma_nm: Option<f64>,
    /// Table I seeks with the proposed control, controller told D, in the order of
    /// [`TABLE1_LENGTHS_UM`].
    pub seeks: Vec<SeekOutcome>,
}

/// The first D at which a condition holds, for the summary lines.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Thresholds {
    /// First D whose PZT-loop phase margin is below 30° (or unstable).
    pub pzt_below_30_deg: Option<u32>,
    /// First D whose PZT loop is unstable.
    pub pzt_unstable: Option<u32>,
}

/// The whole study.
#[derive(Clone, Debug, Serialize)]
pub struct DelayReport {
    /// One row per D.
    pub rows: Vec<DelayRow>,
    /// The seek lengths, µm.
    pub seek_lengths_um: Vec<f64>,
    /// Thresholds with the controller told D.
    pub told: Thresholds,
    /// Thresholds with the controller not told.
    pub not_told: Thresholds,
    /// The measurement: grid and injections.
    pub measurement: Measurement,
    /// Every measured point, for `--json` readers who want the Bode plots.
    pub points: Vec<MeasuredLoop>,
}

/// How the loops were measured.
#[derive(Clone, Debug, Serialize)]
pub struct Measurement {
    /// The frequencies, Hz.
    pub freqs_hz: Vec<f64>,
    /// The PZT loop's injection.
    pub pzt: Injection,
    /// The VCM loop's injection.
    pub vcm: Injection,
}

/// One measured loop's points.
#[derive(Clone, Debug, Serialize)]
pub struct MeasuredLoop {
    /// D.
    pub delay_periods: u32,
    /// Which loop.
    pub path: Path,
    /// Whether the controller was told D.
    pub told: bool,
    /// L at each frequency.
    pub points: Vec<LoopPoint>,
}

/// Why the study gave no report.
#[derive(Debug, thiserror::Error)]
pub enum DelayError {
    /// A loop could not be built.
    #[error(transparent)]
    Loop(#[from] ClosedLoopError),
    /// A seek could not be run.
    #[error(transparent)]
    Seek(#[from] SeekRunError),
}

fn with_delay(ctrl: &ControllerConfig, d: u32) -> ControllerConfig {
    let mut c = ctrl.clone();
    c.timing.delay_periods = d;
    c
}

/// Measures one loop on the quiet drive at D, told or not.
pub fn measure(
    setup: &DelaySetup,
    d: u32,
    path: Path,
    told: bool,
    freqs: &[f64],
) -> Result<Vec<LoopPoint>, ClosedLoopError> {
    let quiet: DriveConfig = setup.paper.drive.clone().without_disturbances();
    let ctrl = with_delay(&setup.paper.controller, if told { d } else { 0 });
    let inj = match path {
        Path::Pzt => &setup.pzt,
        Path::Vcm => &setup.vcm,
    };
    measure_loop(&quiet, &ctrl, d, path, freqs, inj)
}

fn first_d(rows: &[DelayRow], pick: impl Fn(&DelayRow) -> &Margins, below: f64) -> Option<u32> {
    rows.iter()
        .find(|r| {
            let m = pick(r);
            !m.stable || m.phase_margin_deg.is_some_and(|pm| pm < below)
        })
        .map(|r| r.delay_periods)
}

fn thresholds(rows: &[DelayRow], pick: impl Fn(&DelayRow) -> &Margins + Copy) -> Thresholds {
    Thresholds {
        pzt_below_30_deg: first_d(rows, pick, MARGINAL_PHASE_MARGIN_DEG),
        pzt_unstable: rows
            .iter()
            .find(|r| !pick(r).stable)
            .map(|r| r.delay_periods),
    }
}

/// Runs the study.
pub fn run(setup: &DelaySetup) -> Result<DelayReport, DelayError> {
    let (lo, hi, n) = setup.grid;
    let ts_s = setup.paper.drive.timing.ts_s;
    let freqs = log_grid(
        lo,
        hi,
        n,
        setup.pzt.bin_hz(ts_s).max(setup.vcm.bin_hz(ts_s)),
    );
    let mut rows = Vec::new();
    let mut points = Vec::new();
    for d in 0..=setup.max_delay {
        let mut pair = |path| -> Result<LoopPair, ClosedLoopError> {
            let mut m = [None, None];
            for (i, told) in [true, false].into_iter().enumerate() {
                let p = measure(setup, d, path, told, &freqs)?;
                m[i] = Some(margins(&p));
                points.push(MeasuredLoop {
                    delay_periods: d,
                    path,
                    told,
                    points: p,
                });
            }
            Ok(LoopPair {
                told: m[0].expect("measured"),
                not_told: m[1].expect("measured"),
            })
        };
        let pzt = pair(Path::Pzt)?;
        let vcm = pair(Path::Vcm)?;

        let mut paper = setup.paper.clone();
        paper.controller = with_delay(&paper.controller, d);
        let tf = run_track_following(&paper, Mode::Proposed)?;
        let pes_3sigma_nm = pes_stats(&tf.pes_um(0)).ok().map(|s| s.three_sigma * 1e3);
        let mut seeks = Vec::with_capacity(TABLE1_LENGTHS_UM.len());
        for &len in &TABLE1_LENGTHS_UM {
            seeks.push(match run_seek(&paper, Mode::Proposed, true, len) {
                Ok((_, m)) => match m.settling_time_s {
                    // Rounded to the ns, as `launch paper` prints it.
                    Some(s) => SeekOutcome::Settled {
                        ms: (s * 1e6).round() / 1e3,
                    },
                    None => SeekOutcome::DoesNotSettle,
                },
                Err(SeekRunError::Metrics { .. }) => SeekOutcome::Unstable,
                Err(e) => return Err(e.into()),
            });
        }
        rows.push(DelayRow {
            delay_periods: d,
            pzt,
            vcm,
            pes_3sigma_nm,
            seeks,
        });
    }
    Ok(DelayReport {
        told: thresholds(&rows, |r| &r.pzt.told),
        not_told: thresholds(&rows, |r| &r.pzt.not_told),
        seek_lengths_um: TABLE1_LENGTHS_UM.to_vec(),
        measurement: Measurement {
            freqs_hz: freqs,
            pzt: setup.pzt,
            vcm: setup.vcm,
        },
        points,
        rows,
    })
}

/// `launch delay`.
pub fn main(args: &DelayArgs) -> anyhow::Result<()> {
    let setup = DelaySetup {
        max_delay: args.max_delay,
        paper: PaperSetup {
            seed: args.seed,
            ..PaperSetup::default()
        },
        ..DelaySetup::default()
    };
    let report = run(&setup)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", render_text(&report));
    }
    Ok(())
}
