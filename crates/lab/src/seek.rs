//! The one seek protocol of the in-process tools: `launch paper`'s Table I and every
//! case of `launch sweep` run a seek this way, so the two cannot disagree.
//!
//! The loop runs an adaptive controller's spin-up (`[adaptive]`: the identification of
//! its resonances, none for any other controller), then [`SeekProtocol::pre_seek_samples`]
//! at rest at yr = 0 (the estimator and the notches settle), the reference steps to the seek length, and
//! [`SeekProtocol::record_samples`] are recorded from that instant on. The figures are
//! the monitor's [`seek_metrics`] on the head against the track, e = y − d (on the
//! paper's quiet drive d = 0, so e = y bit for bit), from the last sample at rest.
//!
//! The protocol runs any law built from a controller file ([`run_seek_with`] for a
//! [`BuildLaw`]); [`run_seek`] is its built-in case (the law of the file's `mode`), and
//! [`SeekRunner`] is the one as a plain function pointer, which a sweep's worker threads
//! and the launcher's law hook carry ([`crate::law::LabLaw`]).

use monitor::report::PAPER_BAND_FRACTION;
use monitor::{seek_metrics, MetricsError, SeekMetrics};
use plant_node::DriveConfig;
use servo_node::law::{BuildLaw, BuiltinLaw};
use servo_node::ControllerConfig;

use crate::inproc::{ClosedLoop, ClosedLoopError, Trace};

/// Samples at rest before a seek (1 ms at 40 kHz).
pub const PRE_SEEK_SAMPLES: usize = 40;
/// Samples recorded from a seek on (5 ms at 40 kHz: every Table I seek settles within).
pub const SEEK_RECORD_SAMPLES: usize = 200;

/// How a seek is run: samples at rest first, samples recorded, disturbances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeekProtocol {
    /// Samples of the loop at rest before the seek.
    pub pre_seek_samples: usize,
    /// Samples recorded from the seek instant on.
    pub record_samples: usize,
    /// Whether runout and noise act (otherwise the drive is made quiet).
    pub disturbances: bool,
}

impl Default for SeekProtocol {
    /// `launch paper`'s: 40 samples at rest, 5 ms recorded, a quiet drive.
    fn default() -> Self {
        Self {
            pre_seek_samples: PRE_SEEK_SAMPLES,
            record_samples: SEEK_RECORD_SAMPLES,
            disturbances: false,
        }
    }
}

/// One seek, recorded.
#[derive(Clone, Debug)]
pub struct SeekRun {
    /// The samples from the seek instant on.
    pub trace: Trace,
    /// e = y − d of the last sample at rest, µm.
    pub start_um: f64,
    /// e = y − d from the seek instant on, µm.
    pub error_um: Vec<f64>,
    /// The sample period, s.
    pub ts_s: f64,
    /// The ±5 % figures (the paper's band).
    pub metrics: SeekMetrics,
}

/// Why a seek gave no figures.
#[derive(Debug, thiserror::Error)]
pub enum SeekRunError {
    /// The loop could not be built.
    #[error(transparent)]
    Loop(#[from] ClosedLoopError),
    /// The record has no figures: the loop diverged (a position went non-finite), or
    /// the record is empty.
    #[error("the seek of {length_um} µm has no figures (the loop diverged?): {source}")]
    Metrics {
        /// The seek length, µm.
        length_um: f64,
        /// What the metrics refused.
        source: MetricsError,
    },
}

/// A seek by the protocol with one law: [`run_seek_with`] for a law type, as a plain
/// function pointer (`Send + Sync`: rayon's workers share it).
pub type SeekRunner =
    fn(&DriveConfig, &ControllerConfig, u64, f64, &SeekProtocol) -> Result<SeekRun, SeekRunError>;

/// One seek from rest at 0 to `length_um` on `drive` with the built-in law of `ctrl`
/// (its mode, Td and prediction as given), by `protocol`: [`run_seek_with`] for
/// [`BuiltinLaw`].
pub fn run_seek(
    drive: &DriveConfig,
    ctrl: &ControllerConfig,
    seed: u64,
    length_um: f64,
    protocol: &SeekProtocol,
) -> Result<SeekRun, SeekRunError> {
    run_seek_with::<BuiltinLaw>(drive, ctrl, seed, length_um, protocol)
}

/// One seek from rest at 0 to `length_um` on `drive` with the law `L` built from `ctrl`
/// ([`BuildLaw::build`]; `ctrl`'s timing, edge checks and write gate around it), by
/// `protocol`.
///
/// # Errors
/// [`SeekRunError::Loop`] if the law refuses `ctrl` or the loop cannot be built,
/// [`SeekRunError::Metrics`] if the record has no figures.
pub fn run_seek_with<L: BuildLaw>(
    drive: &DriveConfig,
    ctrl: &ControllerConfig,
    seed: u64,
    length_um: f64,
    protocol: &SeekProtocol,
) -> Result<SeekRun, SeekRunError> {
    let quiet;
    let drive = if protocol.disturbances {
        drive
    } else {
        quiet = drive.clone().without_disturbances();
        &quiet
    };
    let law = L::build(ctrl).map_err(ClosedLoopError::from)?;
    let mut cl = ClosedLoop::with_law(drive, law, ctrl, seed)?;
    // An adaptive controller identifies its resonances first (its spin-up), as a drive
    // does before it seeks; every other controller has none.
    let spin_up = ctrl.adaptive.spin_up_samples(cl.ts_s());
    let mut pre = Trace::default();
    cl.run_into(spin_up + protocol.pre_seek_samples, &mut pre);
    let start_um = pre.pes_um(0).last().copied().unwrap_or(0.0);
    cl.seek(length_um).map_err(ClosedLoopError::from)?;
    let mut trace = Trace::default();
    cl.run_into(protocol.record_samples, &mut trace);
    let error_um = trace.pes_um(0);
    let ts_s = cl.ts_s();
    let metrics = seek_metrics(
        &error_um,
        Some(&trace.yp_um),
        ts_s,
        start_um,
        length_um,
        PAPER_BAND_FRACTION,
    )
    .map_err(|source| SeekRunError::Metrics { length_um, source })?;
    Ok(SeekRun {
        trace,
        start_um,
        error_um,
        ts_s,
        metrics,
    })
}
