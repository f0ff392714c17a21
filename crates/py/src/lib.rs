//! `hddservo._native`: the Rust side of the Python package `hddservo` (PyO3, abi3).
//!
//! Every function here calls the one implementation the command line calls, and adds
//! only the conversion: the drive's and the controller's loaders (plant-node's
//! `DriveConfig::load`, servo-node's `ControllerConfig::load` and `validate`), the
//! drive's Bode table and replay (plant-node's `bode` and `replay` modules), the loop
//! gain by sine injection (`lab::delay::measure`), the in-process run of a scenario
//! (`launch::run::run_inproc`, what `launch run --transport inproc` runs, and its
//! report, `launch::report::build`), the paper's reproduction (`lab::paper::reproduce`)
//! and sweeps (`lab::sweep`). Records come back as tables, a list of `(name, dtype,
//! bytearray)` per column that the Python side views as numpy arrays without a copy
//! ([`columns`]); nested results as JSON text that the Python side parses.
//!
//! Long calls release the GIL (`Python::detach`): other Python threads run meanwhile.
//! Errors are the exceptions of [`errors`], with the Rust message.
//!
//! The Python API, its units and its examples are in `crates/py/python/hddservo` and
//! `docs/reference.md` ("The Python package").
#![deny(missing_docs)]

mod columns;
mod errors;

use std::path::{Path, PathBuf};

use lab::delay::loopgain::{log_grid, margins, Path as LoopPath};
use lab::delay::DelaySetup;
use lab::paper::PaperSetup;
use lab::sweep::grid::{GridError, Plan, SweepFile};
use launch::scenario::Scenario;
use plant_node::replay::{ReplayRow, OUTPUT_HEADER};
use plant_node::{bode, replay, Drive, DriveConfig};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict, PyList};
use serde::Serialize;
use servo_node::ControllerConfig;
use wire::trace::CsvRecord;
use wire::{Command, Message, PlantTruth, PositionSample, SeekRequest, ServoTelemetry};

use columns::{to_columns, Values};
use errors::{
    config_error, controller_error, drive_error, loop_error, run_error, scenario_error,
    ConfigError, RunError,
};

/// The most points of a Bode table or a loop measurement.
const MAX_POINTS: usize = 1_000_000;

/// A table for Python: one `(name, dtype, bytearray)` per column, in order
/// (`hddservo._tables.from_native` makes it a dict of numpy arrays).
type Table<'py> = Bound<'py, PyList>;

fn table<'py>(py: Python<'py>, cols: Vec<(&str, Values)>) -> PyResult<Table<'py>> {
    let list = PyList::empty(py);
    for (name, values) in cols {
        let (dtype, bytes) = values.into_bytes();
        list.append((name, dtype, PyByteArray::new(py, &bytes)))?;
    }
    Ok(list)
}

/// `records` as a table, one column per field, in field order.
fn records_table<'py, T: Serialize>(py: Python<'py>, records: &[T]) -> PyResult<Table<'py>> {
    table(py, to_columns(records).map_err(run_error)?)
}

/// Messages as a table: [`records_table`], and for no messages the columns of a default
/// message, empty (each with its type).
fn messages_table<'py, T: Serialize + Default>(
    py: Python<'py>,
    records: &[T],
) -> PyResult<Table<'py>> {
    if !records.is_empty() {
        return records_table(py, records);
    }
    let cols = to_columns(&[T::default()])
        .map_err(run_error)?
        .into_iter()
        .map(|(n, v)| (n, v.emptied()))
        .collect();
    table(py, cols)
}

/// Columns of `f64` computed from `rows`, named by a CSV header.
fn f64_table<'py, R>(
    py: Python<'py>,
    header: &str,
    rows: &[R],
    fields: &[fn(&R) -> f64],
) -> PyResult<Table<'py>> {
    let cols = header
        .split(',')
        .zip(fields)
        .map(|(name, f)| (name, Values::F64(rows.iter().map(f).collect())))
        .collect();
    table(py, cols)
}

fn to_json(v: &impl Serialize) -> PyResult<String> {
    serde_json::to_string(v).map_err(run_error)
}

/// The drive file at `path`, or the paper's drive.
fn drive_config(path: Option<&Path>) -> PyResult<DriveConfig> {
    match path {
        Some(p) => DriveConfig::load(p).map_err(drive_error),
        None => Ok(DriveConfig::default()),
    }
}

/// The controller that `path` names, a built-in name (`adaptive`, ...) or a file (read,
/// then every value checked, as servo-node's `--controller` is), or the paper's
/// controller.
fn controller_config(path: Option<&Path>) -> PyResult<ControllerConfig> {
    let Some(p) = path else {
        return Ok(ControllerConfig::default());
    };
    let source = node_runtime::config_file::Source::parse(&p.to_string_lossy());
    let c = ControllerConfig::from_source(&source).map_err(controller_error)?;
    c.validate().map_err(controller_error)?;
    Ok(c)
}

/// Loads and checks a drive file (plant-node's loader); returns it as JSON text, every
/// key resolved (a relative RRO table made relative to the file).
#[pyfunction]
fn load_drive(path: PathBuf) -> PyResult<String> {
    to_json(&drive_config(Some(&path))?)
}

/// Loads and checks a controller, built in by name or a file (servo-node's loader and its
/// checks); returns it as JSON text with every default filled in.
#[pyfunction]
fn load_controller(path: PathBuf) -> PyResult<String> {
    to_json(&controller_config(Some(&path))?)
}

fn count_arg(name: &str, n: usize, min: usize) -> PyResult<()> {
    if (min..=MAX_POINTS).contains(&n) {
        Ok(())
    } else {
        Err(config_error(
            format!("{name} = {n} is out of range (allowed: {min}..={MAX_POINTS})"),
            Some(name),
        ))
    }
}

/// The drive's Bode table (plant-node's `bode`): `points` log-spaced frequencies from
/// 100 Hz to 20 kHz; columns `freq_hz`, `vcm_mag_db`, `vcm_phase_deg`, `pzt_mag_db`,
/// `pzt_phase_deg` (dB of µm/V, degrees unwrapped).
#[pyfunction]
#[pyo3(signature = (drive, points, compensated))]
fn bode_table<'py>(
    py: Python<'py>,
    drive: Option<PathBuf>,
    points: usize,
    compensated: bool,
) -> PyResult<Table<'py>> {
    // As `plant-node bode --points`.
    count_arg("points", points, 2)?;
    let cfg = drive_config(drive.as_deref())?;
    let drive = Drive::new(&cfg, 0).map_err(drive_error)?;
    let rows = py.detach(|| bode::bode(&drive, points, compensated));
    f64_table(
        py,
        bode::BODE_HEADER,
        &rows,
        &[
            |p| p.freq_hz,
            |p| p.vcm_mag_db,
            |p| p.vcm_phase_deg,
            |p| p.pzt_mag_db,
            |p| p.pzt_phase_deg,
        ],
    )
}

/// The loop gain of one path measured by sine injection on the in-process loop
/// (`lab::delay::measure`, as `launch delay` measures it): returns the points (columns
/// `freq_hz`, `re`, `im`, `mag_db`, `phase_deg`, `steady`) and the margins as JSON.
#[allow(clippy::too_many_arguments)]
#[pyfunction]
#[pyo3(signature = (path, drive, controller, delay_periods, told, from_hz, to_hz, points))]
fn loop_gain<'py>(
    py: Python<'py>,
    path: &str,
    drive: Option<PathBuf>,
    controller: Option<PathBuf>,
    delay_periods: u32,
    told: bool,
    from_hz: f64,
    to_hz: f64,
    points: usize,
) -> PyResult<(Table<'py>, String)> {
    let path = match path {
        "pzt" => LoopPath::Pzt,
        "vcm" => LoopPath::Vcm,
        other => {
            return Err(config_error(
                format!("path = {other:?} is not a loop (allowed: \"pzt\", \"vcm\")"),
                Some("path"),
            ))
        }
    };
    count_arg("points", points, 1)?;
    if delay_periods > node_runtime::MAX_DELAY_PERIODS {
        return Err(config_error(
            format!(
                "delay_periods = {delay_periods} is out of range (allowed: 0..={})",
                node_runtime::MAX_DELAY_PERIODS
            ),
            Some("delay_periods"),
        ));
    }
    let mut setup = DelaySetup::default();
    let nyquist_hz = 0.5 / setup.paper.drive.timing.ts_s;
    if !(from_hz > 0.0 && from_hz < to_hz && to_hz < nyquist_hz) {
        return Err(config_error(
            format!(
                "from_hz = {from_hz}, to_hz = {to_hz}: allowed 0 < from_hz < to_hz < {nyquist_hz} (the Nyquist frequency)"
            ),
            Some("from_hz"),
        ));
    }
    setup.paper.drive = drive_config(drive.as_deref())?;
    setup.paper.controller = controller_config(controller.as_deref())?;
    let ts_s = setup.paper.drive.timing.ts_s;
    // The grid of `launch delay`: log-spaced, on whole bins of both injections' windows.
    let freqs = log_grid(
        from_hz,
        to_hz,
        points,
        setup.pzt.bin_hz(ts_s).max(setup.vcm.bin_hz(ts_s)),
    );
    let measured = py
        .detach(|| lab::delay::measure(&setup, delay_periods, path, told, &freqs))
        .map_err(loop_error)?;
    Ok((records_table(py, &measured)?, to_json(&margins(&measured))?))
}

/// The columns of `plant-node replay`'s output file.
fn replay_table<'py>(py: Python<'py>, samples: &[plant_node::Sample]) -> PyResult<Table<'py>> {
    f64_table(
        py,
        OUTPUT_HEADER,
        samples,
        &[
            |s| s.t_s,
            |s| s.y_um,
            |s| s.yv_um,
            |s| s.yp_um,
            |s| s.y_meas_um,
            |s| s.d_um,
        ],
    )
}

/// `f64`s in this machine's byte order (a float64 numpy array's `tobytes()`), checked
/// finite; `name` is the argument's, for the errors.
fn f64s(name: &str, bytes: &[u8]) -> PyResult<Vec<f64>> {
    if bytes.len() % 8 != 0 {
        return Err(config_error(
            format!(
                "{name}: {} bytes is not a whole number of float64s",
                bytes.len()
            ),
            Some(name),
        ));
    }
    let v: Vec<f64> = bytes
        .chunks_exact(8)
        .map(|c| f64::from_ne_bytes(c.try_into().expect("chunks of 8")))
        .collect();
    if let Some((k, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(config_error(
            format!("{name}[{k}] = {x} is not finite"),
            Some(name),
        ));
    }
    Ok(v)
}

/// Drives the drive open loop (plant-node's `replay`) with the commands `u_vcm_v[k]`,
/// `u_pzt_v[k]` for sample k (float64 bytes, V); returns the record of `plant-node
/// replay` (columns `t_s`, `y_um`, `yv_um`, `yp_um`, `y_meas_um`, `d_um`): row k is
/// the sample at t_k, before command k acts.
#[pyfunction]
#[pyo3(signature = (drive, u_vcm_v, u_pzt_v, seed))]
fn replay_commands<'py>(
    py: Python<'py>,
    drive: Option<PathBuf>,
    u_vcm_v: &[u8],
    u_pzt_v: &[u8],
    seed: u64,
) -> PyResult<Table<'py>> {
    let (vcm, pzt) = (f64s("u_vcm_v", u_vcm_v)?, f64s("u_pzt_v", u_pzt_v)?);
    if vcm.len() != pzt.len() {
        return Err(config_error(
            format!(
                "u_vcm_v has {} samples, u_pzt_v {}: one command of each per sample",
                vcm.len(),
                pzt.len()
            ),
            Some("u_pzt_v"),
        ));
    }
    let cfg = drive_config(drive.as_deref())?;
    let mut drive = Drive::new(&cfg, seed).map_err(drive_error)?;
    let ts_s = drive.ts_s();
    let rows: Vec<ReplayRow> = vcm
        .iter()
        .zip(pzt.iter())
        .enumerate()
        .map(|(k, (&u_vcm_v, &u_pzt_v))| ReplayRow {
            t_s: k as f64 * ts_s,
            u_vcm_v,
            u_pzt_v,
        })
        .collect();
    let samples = py.detach(|| replay::replay(&mut drive, &rows));
    replay_table(py, &samples)
}

/// [`replay_commands`] from a command file (CSV `t_s,u_vcm_v,u_pzt_v`, checked line by
/// line as `plant-node replay --input` checks it).
#[pyfunction]
#[pyo3(signature = (drive, input, seed))]
fn replay_file<'py>(
    py: Python<'py>,
    drive: Option<PathBuf>,
    input: PathBuf,
    seed: u64,
) -> PyResult<Table<'py>> {
    let cfg = drive_config(drive.as_deref())?;
    let mut drive = Drive::new(&cfg, seed).map_err(drive_error)?;
    let rows = replay::read_input(&input, drive.ts_s()).map_err(|e| {
        let field = matches!(e, replay::ReplayError::Malformed { .. }).then_some("input");
        config_error(e.to_string(), field)
    })?;
    let samples = py.detach(|| replay::replay(&mut drive, &rows));
    replay_table(py, &samples)
}

/// The scenario (a file, TOML text, or the default scenario) as the launcher checks it,
/// then as `launch run --transport inproc --clock lockstep` runs it, with its seed
/// replaced by `seed` if given.
fn scenario_in_process(
    path: Option<&Path>,
    toml: Option<&str>,
    seed: Option<u64>,
) -> PyResult<Scenario> {
    let (s, shown, base) = match (path, toml) {
        (Some(p), None) => (
            Scenario::load(p),
            p.to_path_buf(),
            p.parent().unwrap_or(Path::new(".")).to_path_buf(),
        ),
        (None, Some(t)) => {
            let shown = PathBuf::from("(scenario text)");
            (
                Scenario::from_toml_str(t, &shown, Path::new(".")),
                shown,
                ".".into(),
            )
        }
        (None, None) => (
            Scenario::default_scenario(),
            "launch/scenarios/default.toml".into(),
            ".".into(),
        ),
        (Some(_), Some(_)) => {
            return Err(config_error(
                "give a scenario file or its text, not both".into(),
                Some("toml"),
            ))
        }
    };
    let mut file = s.map_err(scenario_error)?.file.in_process();
    if let Some(seed) = seed {
        file.seed = seed;
    }
    Scenario::from_file(file, &shown, &base).map_err(scenario_error)
}

/// Runs a scenario in process (`launch::run::run_inproc`, what `launch run --transport
/// inproc` runs) and builds its report (`launch::report::build`, report.json's); returns
/// the truth and telemetry tables (`truth.csv`'s and `telemetry.csv`'s columns) and the
/// report as JSON. A loop that diverged raises `RunError` with the tables as its `truth`
/// and `telemetry` attributes.
#[pyfunction]
#[pyo3(signature = (path, toml, seed))]
fn run_scenario<'py>(
    py: Python<'py>,
    path: Option<PathBuf>,
    toml: Option<String>,
    seed: Option<u64>,
) -> PyResult<(Table<'py>, Table<'py>, String)> {
    let s = scenario_in_process(path.as_deref(), toml.as_deref(), seed)?;
    let (truth, tele) = py
        .detach(|| launch::run::run_inproc(&s))
        .map_err(run_error)?;
    let truth_cols = messages_table(py, &truth)?;
    let tele_cols = messages_table(py, &tele)?;
    if let Some(what) = launch::run::divergence(&truth, &tele) {
        let err = RunError::new_err(what);
        err.value(py).setattr("truth", &truth_cols)?;
        err.value(py).setattr("telemetry", &tele_cols)?;
        return Err(err);
    }
    let report = py
        .detach(|| launch::report::build(&s, &truth, &tele, &[], false))
        .map_err(run_error)?;
    Ok((truth_cols, tele_cols, to_json(&report)?))
}

/// The paper's Table I and track-following comparison (`lab::paper::reproduce`, `launch
/// paper`'s), as JSON.
#[pyfunction]
#[pyo3(signature = (drive, controller, seed))]
fn paper_report(
    py: Python<'_>,
    drive: Option<PathBuf>,
    controller: Option<PathBuf>,
    seed: u64,
) -> PyResult<String> {
    let setup = PaperSetup {
        drive: drive_config(drive.as_deref())?,
        controller: controller_config(controller.as_deref())?,
        seed,
        ..PaperSetup::default()
    };
    let report = py
        .detach(|| lab::paper::reproduce(&setup))
        .map_err(|e| match e {
            lab::paper::PaperError::Loop(e) => loop_error(e),
            e => run_error(e),
        })?;
    to_json(&report)
}

fn grid_error(e: GridError) -> PyErr {
    match e {
        GridError::OutOfRange { ref field, .. } | GridError::Invalid { ref field, .. } => {
            let field = field.clone();
            config_error(e.to_string(), Some(&field))
        }
        e => config_error(e.to_string(), None),
    }
}

/// A sweep (`launch sweep`'s grid and cases, on `jobs` threads, default every core): the
/// sweep file at `path`, or the sweep file's keys as JSON `spec`, or every key at its
/// default. Returns `cases.csv`'s text, the resolved grid (`sweep.json`'s) as JSON and
/// the summary tables (`summary.txt`'s).
#[pyfunction]
#[pyo3(signature = (path, spec, jobs))]
fn sweep_cases(
    py: Python<'_>,
    path: Option<PathBuf>,
    spec: Option<String>,
    jobs: Option<usize>,
) -> PyResult<(String, String, String)> {
    let file = match (path, spec) {
        (Some(p), None) => SweepFile::load(&p).map_err(grid_error)?,
        (None, Some(j)) => serde_json::from_str::<SweepFile>(&j)
            .map_err(|e| config_error(format!("sweep: {e}"), None))?,
        (None, None) => SweepFile::default(),
        (Some(_), Some(_)) => {
            return Err(config_error(
                "give a sweep file or its keys, not both".into(),
                Some("spec"),
            ))
        }
    };
    let plan = Plan::resolve(&file).map_err(grid_error)?;
    let indices: Vec<usize> = (0..plan.grid.cases).collect();
    let pool =
        lab::sweep::run::pool(jobs).map_err(|e| config_error(e.to_string(), Some("jobs")))?;
    let rows = py
        .detach(|| {
            let hidden = lab::sweep::run::progress_bar(indices.len(), false);
            pool.install(|| lab::sweep::run::run_cases(&plan, &indices, &hidden))
        })
        .map_err(loop_error)?;
    Ok((
        lab::sweep::csv::to_string(&rows),
        to_json(&plan.grid)?,
        lab::sweep::summary::render(&rows),
    ))
}

/// The service name of `topic` (`sample`, `command`, `telemetry`, `truth`, `reference`)
/// for an instance, as every node names it (`hdd-servo/{instance}/{topic}`).
#[pyfunction]
fn service_name(instance: &str, topic: &str) -> PyResult<String> {
    let inst =
        wire::Instance::new(instance).map_err(|e| config_error(e.to_string(), Some("instance")))?;
    let topics = [
        PositionSample::TOPIC,
        Command::TOPIC,
        ServoTelemetry::TOPIC,
        PlantTruth::TOPIC,
        SeekRequest::TOPIC,
    ];
    match topics.iter().find(|t| t.as_str() == topic) {
        Some(t) => Ok(inst.service_name(*t)),
        None => Err(config_error(
            format!(
                "topic = {topic:?} is not a topic (allowed: {})",
                topics.map(|t| t.as_str()).join(", ")
            ),
            Some("topic"),
        )),
    }
}

/// The layout of each message of the contract, from the Rust types themselves: its type
/// name, topic, size and alignment in bytes, and its fields in layout order (the CSV
/// header) with each field's type (`u64`, `i64`, `u32`, `f64`).
fn messages(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    fn one<'py, T: Message + CsvRecord + Serialize>(
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("type_name", T::TYPE_NAME)?;
        d.set_item("topic", T::TOPIC.as_str())?;
        d.set_item("size", std::mem::size_of::<T>())?;
        d.set_item("align", std::mem::align_of::<T>())?;
        d.set_item("columns", T::COLUMNS.to_vec())?;
        let fields: Vec<(&str, &str)> = to_columns(&[T::default()])
            .map_err(run_error)?
            .iter()
            .map(|(name, v)| (*name, v.kind()))
            .collect();
        d.set_item("fields", fields)?;
        Ok(d)
    }
    let d = PyDict::new(py);
    d.set_item("PositionSample", one::<PositionSample>(py)?)?;
    d.set_item("Command", one::<Command>(py)?)?;
    d.set_item("ServoTelemetry", one::<ServoTelemetry>(py)?)?;
    d.set_item("PlantTruth", one::<PlantTruth>(py)?)?;
    d.set_item("SeekRequest", one::<SeekRequest>(py)?)?;
    Ok(d)
}

/// The module `hddservo._native`.
#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    m.add("CONTRACT_VERSION", wire::CONTRACT_VERSION)?;
    m.add("MESSAGES", messages(py)?)?;
    m.add_function(wrap_pyfunction!(load_drive, m)?)?;
    m.add_function(wrap_pyfunction!(load_controller, m)?)?;
    m.add_function(wrap_pyfunction!(bode_table, m)?)?;
    m.add_function(wrap_pyfunction!(loop_gain, m)?)?;
    m.add_function(wrap_pyfunction!(replay_commands, m)?)?;
    m.add_function(wrap_pyfunction!(replay_file, m)?)?;
    m.add_function(wrap_pyfunction!(run_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(paper_report, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_cases, m)?)?;
    m.add_function(wrap_pyfunction!(service_name, m)?)?;
    Ok(())
}
