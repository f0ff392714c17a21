//! The paper's results reproduced on the emulated drive: Table I (settling times of
//! conventional and proposed control for seeks of 0.5 to 10 µm) and the track-following
//! comparison (PES 3σ with the VCM alone and with both stages).
//!
//! Everything runs in-process on the full emulated drive: its resonances, the
//! controller's notches, the estimator, the computation delay Td and the sensor's
//! quantization. Seeks run without runout (±5 % of a 0.5 µm seek is 25 nm, far below
//! the runout, so the paper's settling criterion only makes sense on a quiet drive);
//! track following runs with the drive's default runout and noise.
//!
//! Beside the paper's two controls, the same seeks and track following with servo-node's
//! second built-in law, the linear decoupled master–slave loop (`mode = "decoupled"`,
//! [`servo_node::decoupled`]): the industry's baseline, not in the paper
//! ([`DecoupledRows`]).
//!
//! When the executable runs a law of your own ([`crate::law::LabLaw`], `launch::law`),
//! [`reproduce_with`] adds its Table I row and track following by the same protocols
//! ([`UserLawRows`]), after the paper's tables (which stay as they are).

use monitor::{pes_stats, welch_psd, SeekMetrics};
use plant_node::DriveConfig;
use serde::Serialize;
use servo_node::law::{BuildLaw, BuiltinLaw};
use servo_node::{ControllerConfig, Mode};

use crate::decoupled::LoopsSummary;
use crate::inproc::{ClosedLoop, ClosedLoopError, Trace};
use crate::law::LabLaw;
use crate::seek::{SeekProtocol, SeekRunError};

/// The seek lengths of the paper's Table I, µm.
pub const TABLE1_LENGTHS_UM: [f64; 6] = [0.5, 2.0, 3.0, 5.0, 7.0, 10.0];
/// The paper's settling times for conventional control, ms (Table I).
pub const PAPER_CONVENTIONAL_MS: [f64; 6] = [0.25, 0.38, 0.40, 0.42, 0.41, 0.45];
/// The paper's settling times for the proposed control, ms (Table I).
pub const PAPER_PROPOSED_MS: [f64; 6] = [0.25, 0.30, 0.30, 0.36, 0.40, 0.45];
/// The paper's track-following PES 3σ with the VCM alone, nm.
pub const PAPER_PES_3SIGMA_VCM_ONLY_NM: f64 = 167.1;
/// The paper's track-following PES 3σ with both stages, nm.
pub const PAPER_PES_3SIGMA_DUAL_NM: f64 = 143.4;

/// Why the reproduction gave no report.
#[derive(Debug, thiserror::Error)]
pub enum PaperError {
    /// A seek could not be run or has no figures (the loop diverged).
    #[error(transparent)]
    Seek(#[from] SeekRunError),
    /// The loop could not be built.
    #[error(transparent)]
    Loop(#[from] ClosedLoopError),
    /// The decoupled law refused the controller file.
    #[error("the decoupled law: {0}")]
    Decoupled(#[from] servo_node::ControllerConfigError),
    /// The track-following PES has no statistics: the loop diverged (a position went
    /// non-finite) with this drive and controller.
    #[error("track following with {law} control diverged: {source}")]
    Diverged {
        /// The law that ran (its mode, for a built-in law).
        law: String,
        /// What the statistics refused.
        source: monitor::MetricsError,
    },
}

/// What to run and on what.
#[derive(Clone, Debug)]
pub struct PaperSetup {
    /// The drive (default: the paper's drive with its reconstructed resonances).
    pub drive: DriveConfig,
    /// The controller parameters (default: the paper's). Its `mode` is overridden per run.
    pub controller: ControllerConfig,
    /// Seed of every disturbance of the drive.
    pub seed: u64,
    /// Length of each track-following run, s.
    pub track_following_s: f64,
    /// Start-up transient left out of the track-following statistics, s.
    pub track_following_discard_s: f64,
}

impl Default for PaperSetup {
    fn default() -> Self {
        Self {
            drive: DriveConfig::default(),
            controller: ControllerConfig::default(),
            seed: 1,
            // 2 s = 240 revolutions at 7200 rpm: the 3σ estimate of a PES whose
            // correlation time is well under 1 ms is good to about 1 %.
            track_following_s: 2.0,
            track_following_discard_s: 0.05,
        }
    }
}

/// One row of Table I as reproduced.
#[derive(Clone, Debug, Serialize)]
pub struct SeekRow {
    /// Seek length, µm.
    pub length_um: f64,
    /// Settling time with conventional control (ζ1 = 0.9), ms; null if it never settled.
    pub conventional_ms: Option<f64>,
    /// Settling time with the proposed control, ms; null if it never settled.
    pub proposed_ms: Option<f64>,
    /// Settling time with the proposed control but without the prediction over Td, ms.
    pub proposed_no_delay_prediction_ms: Option<f64>,
    /// The paper's conventional settling time, ms.
    pub paper_conventional_ms: f64,
    /// The paper's proposed settling time, ms.
    pub paper_proposed_ms: f64,
    /// Full metrics of the conventional seek.
    pub conventional: SeekMetrics,
    /// Full metrics of the proposed seek.
    pub proposed: SeekMetrics,
}

/// The track-following comparison as reproduced.
#[derive(Clone, Debug, Serialize)]
pub struct TrackFollowing {
    /// PES 3σ with the VCM alone, nm.
    pub pes_3sigma_vcm_only_nm: f64,
    /// PES 3σ with both stages (proposed control at yr = 0), nm.
    pub pes_3sigma_dual_nm: f64,
    /// The paper's VCM-only PES 3σ, nm.
    pub paper_vcm_only_nm: f64,
    /// The paper's dual-stage PES 3σ, nm.
    pub paper_dual_nm: f64,
    /// Largest |yP| during the dual-stage run, µm (the PZT stroke used).
    pub pzt_stroke_used_um: f64,
    /// Frequency below which the dual stage's PES spectrum is lower than the VCM-only
    /// one (first crossing of the two Welch PSDs, smoothed), Hz.
    pub dual_better_below_hz: Option<f64>,
}

/// One row of Table I with the decoupled law.
#[derive(Clone, Debug, Serialize)]
pub struct DecoupledSeekRow {
    /// Seek length, µm.
    pub length_um: f64,
    /// Settling time, ms; null if it never settled.
    pub decoupled_ms: Option<f64>,
    /// Full metrics of the seek.
    pub metrics: SeekMetrics,
}

/// The decoupled law (not the paper's: the industry's linear baseline,
/// [`servo_node::decoupled`]) on the same drive, seeks and runout, with the conventional
/// control's track following beside it.
#[derive(Clone, Debug, Serialize)]
pub struct DecoupledRows {
    /// Its Table I row.
    pub seek: Vec<DecoupledSeekRow>,
    /// Its track-following PES 3σ, nm.
    pub pes_3sigma_nm: f64,
    /// Largest |yP| during its track following, µm.
    pub pzt_stroke_used_um: f64,
    /// The conventional control's track-following PES 3σ, nm (before any seek it runs
    /// the proposed control's gains, ζ1 = `schedule.track_following_zeta1`).
    pub pes_3sigma_conventional_nm: f64,
    /// Its loops on the nominal model ([`crate::decoupled::nominal`]).
    pub loops: LoopsSummary,
}

/// One row of Table I with a law of your own.
#[derive(Clone, Debug, Serialize)]
pub struct UserLawSeekRow {
    /// Seek length, µm.
    pub length_um: f64,
    /// Settling time, ms; null if it never settled.
    pub settling_ms: Option<f64>,
    /// Full metrics of the seek.
    pub metrics: SeekMetrics,
}

/// The executable's own law (not built in: `launch::cli::main_with_law`) on the same
/// drive, seeks and runout, by the same protocols as the paper's rows.
#[derive(Clone, Debug, Serialize)]
pub struct UserLawRows {
    /// The law's label ([`BuildLaw::label`] of the controller file).
    pub label: String,
    /// Its Table I row.
    pub seek: Vec<UserLawSeekRow>,
    /// Its track-following PES 3σ, nm.
    pub pes_3sigma_nm: f64,
    /// Largest |yP| during its track following, µm.
    pub pzt_stroke_used_um: f64,
}

/// The whole reproduction.
#[derive(Clone, Debug, Serialize)]
pub struct PaperReport {
    /// Table I.
    pub seek: Vec<SeekRow>,
    /// The decoupled law beside it.
    pub decoupled: DecoupledRows,
    /// The track-following comparison.
    pub track_following: TrackFollowing,
    /// The executable's own law, when it is not the built-in one ([`reproduce_with`]);
    /// absent from the JSON otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub user_law: Option<UserLawRows>,
}

/// Track following by the paper's protocol with one law: [`run_track_following_with`]
/// for a law type, as a plain function pointer.
pub type TrackRunner = fn(&PaperSetup, &ControllerConfig) -> Result<Trace, ClosedLoopError>;

/// Runs one seek of `length_um` from rest at 0 with `mode`, returning the trace from the
/// seek instant on and its metrics: [`crate::seek::run_seek`] with the paper's protocol
/// (the one `launch sweep` runs too).
pub fn run_seek(
    setup: &PaperSetup,
    mode: Mode,
    predict_delay: bool,
    length_um: f64,
) -> Result<(Trace, SeekMetrics), SeekRunError> {
    let mut ctrl = setup.controller.clone();
    ctrl.mode = mode;
    ctrl.predict_delay = predict_delay;
    let run = crate::seek::run_seek(
        &setup.drive,
        &ctrl,
        setup.seed,
        length_um,
        &SeekProtocol::default(),
    )?;
    Ok((run.trace, run.metrics))
}

/// Runs track following at yr = 0 with `mode` on the drive with its runout; returns the
/// trace after the start-up transient (and after an adaptive controller's spin-up).
pub fn run_track_following(setup: &PaperSetup, mode: Mode) -> Result<Trace, ClosedLoopError> {
    let mut ctrl = setup.controller.clone();
    ctrl.mode = mode;
    run_track_following_with::<BuiltinLaw>(setup, &ctrl)
}

/// Track following at yr = 0 with the law `L` built from `ctrl` ([`BuildLaw::build`])
/// on `setup`'s drive with its runout; the trace after the start-up transient (and after
/// an adaptive controller's spin-up).
pub fn run_track_following_with<L: BuildLaw>(
    setup: &PaperSetup,
    ctrl: &ControllerConfig,
) -> Result<Trace, ClosedLoopError> {
    let law = L::build(ctrl)?;
    let mut cl = ClosedLoop::with_law(&setup.drive, law, ctrl, setup.seed)?;
    // An adaptive controller's spin-up (its identification noise) is no part of track
    // following: it is left out with the start-up transient.
    let discard = ((setup.track_following_discard_s / cl.ts_s()).round() as usize)
        .max(ctrl.adaptive.spin_up_samples(cl.ts_s()));
    let n = (setup.track_following_s / cl.ts_s()).round() as usize;
    let mut warm = Trace::default();
    cl.run_into(discard, &mut warm);
    let mut trace = Trace::default();
    cl.run_into(n, &mut trace);
    Ok(trace)
}

/// Settling time in ms, rounded to the ns so that a whole number of 25 µs samples prints
/// as such (0.3, not 0.30000000000000004).
fn ms(m: &SeekMetrics) -> Option<f64> {
    m.settling_time_s.map(|s| (s * 1e6).round() / 1e3)
}

/// Runs Table I and the track-following comparison.
pub fn reproduce(setup: &PaperSetup) -> Result<PaperReport, PaperError> {
    let mut seek = Vec::with_capacity(TABLE1_LENGTHS_UM.len());
    for (i, &length_um) in TABLE1_LENGTHS_UM.iter().enumerate() {
        let (_, conventional) = run_seek(setup, Mode::Conventional, true, length_um)?;
        let (_, proposed) = run_seek(setup, Mode::Proposed, true, length_um)?;
        let (_, no_pred) = run_seek(setup, Mode::Proposed, false, length_um)?;
        seek.push(SeekRow {
            length_um,
            conventional_ms: ms(&conventional),
            proposed_ms: ms(&proposed),
            proposed_no_delay_prediction_ms: ms(&no_pred),
            paper_conventional_ms: PAPER_CONVENTIONAL_MS[i],
            paper_proposed_ms: PAPER_PROPOSED_MS[i],
            conventional,
            proposed,
        });
    }

    let vcm = run_track_following(setup, Mode::VcmOnly)?;
    let dual = run_track_following(setup, Mode::Proposed)?;
    let pes_vcm = vcm.pes_um(0);
    let pes_dual = dual.pes_um(0);
    let s_vcm = pes_3sigma(&pes_vcm, Mode::VcmOnly)?;
    let s_dual = pes_3sigma(&pes_dual, Mode::Proposed)?;
    let stroke = max_abs(&dual.yp_um);
    let fs_hz = 1.0 / setup.drive.timing.ts_s;
    let crossing = psd_crossing_hz(&pes_vcm, &pes_dual, fs_hz);
    Ok(PaperReport {
        seek,
        decoupled: decoupled_rows(setup)?,
        track_following: TrackFollowing {
            pes_3sigma_vcm_only_nm: s_vcm,
            pes_3sigma_dual_nm: s_dual,
            paper_vcm_only_nm: PAPER_PES_3SIGMA_VCM_ONLY_NM,
            paper_dual_nm: PAPER_PES_3SIGMA_DUAL_NM,
            pzt_stroke_used_um: stroke,
            dual_better_below_hz: crossing,
        },
        user_law: None,
    })
}

/// [`reproduce`], and, when `law` is not the built-in one, that law's Table I row and
/// track following ([`UserLawRows`]), built from `setup.controller` as is. The paper's
/// own rows run the same file without its `[user_law]` table (the paper's controller
/// refuses one), so they are [`reproduce`]'s for the file's other sections.
pub fn reproduce_with(setup: &PaperSetup, law: &LabLaw) -> Result<PaperReport, PaperError> {
    if law.builtin {
        return reproduce(setup);
    }
    let mut paper = setup.clone();
    paper.controller.user_law.clear();
    let mut report = reproduce(&paper)?;
    let label = (law.label)(&setup.controller);
    let runs = law_runs(setup, &setup.controller, law, &label)?;
    report.user_law = Some(UserLawRows {
        label,
        seek: runs
            .seek
            .into_iter()
            .map(|(length_um, metrics)| UserLawSeekRow {
                length_um,
                settling_ms: ms(&metrics),
                metrics,
            })
            .collect(),
        pes_3sigma_nm: runs.pes_3sigma_nm,
        pzt_stroke_used_um: runs.pzt_stroke_used_um,
    });
    Ok(report)
}

/// PES 3σ of a track-following run with `mode`, nm.
fn pes_3sigma(pes_um: &[f64], mode: Mode) -> Result<f64, PaperError> {
    law_pes_3sigma(pes_um, mode.as_str())
}

/// PES 3σ of a track-following run with the law named `law`, nm.
fn law_pes_3sigma(pes_um: &[f64], law: &str) -> Result<f64, PaperError> {
    let s = pes_stats(pes_um).map_err(|source| PaperError::Diverged {
        law: law.to_owned(),
        source,
    })?;
    Ok(s.three_sigma * 1e3)
}

/// What another law than the paper's two controls gives by the paper's protocols.
struct LawRuns {
    /// Each Table I length and its seek's metrics.
    seek: Vec<(f64, SeekMetrics)>,
    /// Track-following PES 3σ, nm.
    pes_3sigma_nm: f64,
    /// Largest |yP| during track following, µm.
    pzt_stroke_used_um: f64,
}

/// Another law's Table I seeks and track following ([`LabLaw`] built from `ctrl`), on
/// `setup`'s drive and seed: the decoupled law's rows and a law of your own's.
fn law_runs(
    setup: &PaperSetup,
    ctrl: &ControllerConfig,
    law: &LabLaw,
    label: &str,
) -> Result<LawRuns, PaperError> {
    let mut seek = Vec::with_capacity(TABLE1_LENGTHS_UM.len());
    for &length_um in &TABLE1_LENGTHS_UM {
        let run = (law.seek)(
            &setup.drive,
            ctrl,
            setup.seed,
            length_um,
            &SeekProtocol::default(),
        )?;
        seek.push((length_um, run.metrics));
    }
    let tf = (law.track_following)(setup, ctrl)?;
    Ok(LawRuns {
        seek,
        pes_3sigma_nm: law_pes_3sigma(&tf.pes_um(0), label)?,
        pzt_stroke_used_um: max_abs(&tf.yp_um),
    })
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |m, v| m.max(v.abs()))
}

/// The decoupled law's Table I row, its track following and the conventional control's,
/// and its nominal loops.
pub fn decoupled_rows(setup: &PaperSetup) -> Result<DecoupledRows, PaperError> {
    let mut ctrl = setup.controller.clone();
    ctrl.mode = Mode::Decoupled;
    ctrl.predict_delay = true;
    let runs = law_runs(setup, &ctrl, &LabLaw::builtin(), Mode::Decoupled.as_str())?;
    let seek = runs
        .seek
        .into_iter()
        .map(|(length_um, metrics)| DecoupledSeekRow {
            length_um,
            decoupled_ms: ms(&metrics),
            metrics,
        })
        .collect();
    let conventional = run_track_following(setup, Mode::Conventional)?;
    let freqs = crate::decoupled::grid(setup.drive.timing.ts_s);
    Ok(DecoupledRows {
        seek,
        pes_3sigma_nm: runs.pes_3sigma_nm,
        pzt_stroke_used_um: runs.pzt_stroke_used_um,
        pes_3sigma_conventional_nm: pes_3sigma(&conventional.pes_um(0), Mode::Conventional)?,
        loops: crate::decoupled::nominal(&setup.controller, &freqs)?.summary(),
    })
}

/// The first frequency above 100 Hz at which the dual-stage PES spectrum rises above the
/// VCM-only one (the waterbed crossing), from Welch PSDs of 4096-sample segments
/// (≈ 10 Hz resolution) smoothed over ±4 bins.
fn psd_crossing_hz(pes_vcm: &[f64], pes_dual: &[f64], fs_hz: f64) -> Option<f64> {
    let nperseg = 4096.min(pes_vcm.len()).min(pes_dual.len());
    let a = welch_psd(pes_vcm, fs_hz, nperseg).ok()?;
    let b = welch_psd(pes_dual, fs_hz, nperseg).ok()?;
    let smooth = |v: &[f64], i: usize| {
        let lo = i.saturating_sub(4);
        let hi = (i + 5).min(v.len());
        v[lo..hi].iter().sum::<f64>() / (hi - lo) as f64
    };
    (0..a.freq_hz.len())
        .filter(|&i| a.freq_hz[i] > 100.0)
        .find(|&i| smooth(&b.density, i) > smooth(&a.density, i))
        .map(|i| a.freq_hz[i])
}

fn fmt_ms(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_string(), |x| format!("{x:.3}"))
}

/// Renders the report as the tables a reader compares with the paper.
pub fn render_text(r: &PaperReport) -> String {
    let mut s = String::new();
    s.push_str("Table I: settling time (enter and stay within ±5 % of the seek length), ms\n");
    s.push_str(
        "seek_um  conventional  proposed  improvement | paper: conv  prop  impr | proposed w/o Td prediction\n",
    );
    for row in &r.seek {
        let impr = match (row.conventional_ms, row.proposed_ms) {
            (Some(c), Some(p)) => format!("{:>6.1} %", 100.0 * (c - p) / c),
            _ => "     n/a".to_string(),
        };
        let paper_impr =
            100.0 * (row.paper_conventional_ms - row.paper_proposed_ms) / row.paper_conventional_ms;
        s.push_str(&format!(
            "{:>7.1}  {:>12}  {:>8}  {:>11} | {:>11.2}  {:>4.2}  {:>4.0} % | {:>8}\n",
            row.length_um,
            fmt_ms(row.conventional_ms),
            fmt_ms(row.proposed_ms),
            impr,
            row.paper_conventional_ms,
            row.paper_proposed_ms,
            paper_impr,
            fmt_ms(row.proposed_no_delay_prediction_ms),
        ));
    }
    let t = &r.track_following;
    s.push_str("\nTrack following (yr = 0, default runout), PES = y − d, 3σ in nm\n");
    s.push_str(&format!(
        "VCM only    {:>7.1}   (paper {:.1})\n",
        t.pes_3sigma_vcm_only_nm, t.paper_vcm_only_nm
    ));
    s.push_str(&format!(
        "dual stage  {:>7.1}   (paper {:.1})\n",
        t.pes_3sigma_dual_nm, t.paper_dual_nm
    ));
    s.push_str(&format!(
        "improvement {:>6.1} %  (paper {:.1} %)\n",
        100.0 * (t.pes_3sigma_vcm_only_nm - t.pes_3sigma_dual_nm) / t.pes_3sigma_vcm_only_nm,
        100.0 * (t.paper_vcm_only_nm - t.paper_dual_nm) / t.paper_vcm_only_nm
    ));
    s.push_str(&format!(
        "PZT stroke used {:.3} µm (paper: ±0.5 µm)\n",
        t.pzt_stroke_used_um
    ));
    match t.dual_better_below_hz {
        Some(f) => s.push_str(&format!(
            "dual stage better than VCM only below {f:.0} Hz (paper: about 2.5 kHz)\n"
        )),
        None => s.push_str("dual stage better than VCM only at every frequency\n"),
    }
    render_decoupled(&mut s, r);
    if let Some(u) = &r.user_law {
        let intro = format!(
            "\nNot in the paper: this executable's own law, {} (not built in),\nthe same drive, seeks and runout\n",
            u.label
        );
        let rows = u.seek.iter().map(|row| (row.settling_ms, &row.metrics));
        render_law(
            &mut s,
            r,
            &intro,
            &u.label,
            rows,
            u.pes_3sigma_nm,
            u.pzt_stroke_used_um,
        );
    }
    s
}

/// The decoupled law's section, after the paper's (the lines above stay as they were).
fn render_decoupled(s: &mut String, r: &PaperReport) {
    let d = &r.decoupled;
    let rows = d.seek.iter().map(|row| (row.decoupled_ms, &row.metrics));
    render_law(
        s,
        r,
        "\nNot in the paper: the decoupled master-slave law (mode = \"decoupled\", the linear \
         dual-stage baseline),\nthe same drive, seeks and runout\n",
        "decoupled",
        rows,
        d.pes_3sigma_nm,
        d.pzt_stroke_used_um,
    );
    s.push_str(&crate::decoupled::render_summary(
        "its loops on the nominal model",
        &d.loops,
    ));
}

/// Another law's section (the decoupled law's, a law of your own's): `intro`, its Table
/// I row (`rows`: settling and metrics per Table I length) beside the paper's controls,
/// its track-following PES 3σ beside theirs and its PZT stroke, the law called `name`.
fn render_law<'a>(
    s: &mut String,
    r: &PaperReport,
    intro: &str,
    name: &str,
    rows: impl Iterator<Item = (Option<f64>, &'a SeekMetrics)>,
    pes_3sigma_nm: f64,
    pzt_stroke_used_um: f64,
) {
    s.push_str(intro);
    s.push_str("Table I, settling time into ±5 %, ms\n");
    s.push_str(&format!(
        "seek_um  {name}  proposed  conventional | overshoot %  PZT stroke µm\n"
    ));
    let w = name.chars().count();
    for ((settling_ms, metrics), paper) in rows.zip(&r.seek) {
        s.push_str(&format!(
            "{:>7.1}  {:>w$}  {:>8}  {:>12} | {:>11.1}  {:>13.3}\n",
            paper.length_um,
            fmt_ms(settling_ms),
            fmt_ms(paper.proposed_ms),
            fmt_ms(paper.conventional_ms),
            metrics.overshoot_pct,
            metrics.pzt_stroke_um.unwrap_or(0.0),
        ));
    }
    let t = &r.track_following;
    s.push_str(&format!(
        "Track following PES 3σ, nm: {name} {:.1} | proposed {:.1} | conventional {:.1} | VCM only {:.1}\n",
        pes_3sigma_nm,
        t.pes_3sigma_dual_nm,
        r.decoupled.pes_3sigma_conventional_nm,
        t.pes_3sigma_vcm_only_nm
    ));
    s.push_str(&format!(
        "{name} PZT stroke used {pzt_stroke_used_um:.3} µm\n"
    ));
}
