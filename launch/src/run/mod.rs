//! Running a scenario: in process, or as separate node processes over iceoryx2.
//!
//! An ipc run starts the servo-node, waits until it is ready (its command publisher
//! exists), sends it the whole seek schedule on the reference service, starts the
//! monitor if asked, then the plant-node, which is the clock master and ends the run.
//! The launcher forwards Ctrl-C (SIGINT/SIGTERM) to its children, stops every child on
//! the first one's failure, reaps them all (a zombie still holds iceoryx2's node lock)
//! and makes sure no shared-memory resource of the instance is left behind. Each child
//! also gets SIGTERM from the kernel if the launcher itself dies (PR_SET_PDEATHSIG).
//!
//! The node processes are this same executable started as `plant-node`, `servo-node` or
//! `monitor` (see [`crate::cli`]), so `cargo run -p launch` needs nothing else built.

mod args;
pub mod bridge;
pub mod diverged;
mod host;
mod supervise;
mod tap;

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use node_runtime::host::sched::HostSample;
use node_runtime::ExitCode;
use wire::trace::{read_csv, write_csv};
use wire::{PlantTruth, ServoTelemetry};

use crate::report::{self, RunReport};
use crate::scenario::{seek_requests, Scenario, Transport};

pub use args::{monitor_args, plant_args, servo_args};
use supervise::run_ipc;

/// The launcher's iceoryx2 node role (`launch.{instance}`, made while it supervises an
/// ipc run).
pub const LAUNCH_ROLE: &str = "launch";
/// The roles whose live nodes make an instance busy: a launcher, a plant, a servo (the
/// processes of a loop; observers such as a monitor or a probe never do).
pub const LOOP_ROLES: [&str; 3] = [LAUNCH_ROLE, loop_ipc::PLANT_ROLE, loop_ipc::SERVO_ROLE];

/// Which process of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The emulated drive.
    Plant,
    /// The controller (servo-node).
    Servo,
    /// A servo of the user's own: the scenario's `[servo] command`.
    ExternalServo,
    /// The recorder.
    Monitor,
    /// The DSP bridge, in the plant's place (a `[bridge]` run).
    Bridge,
    /// The board emulator behind the bridge.
    Board,
}

impl Role {
    /// The node's name.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Plant => "plant-node",
            Role::Servo => "servo-node",
            Role::ExternalServo => "external-servo",
            Role::Monitor => "monitor",
            Role::Bridge => "bridge-node",
            Role::Board => "board-emu",
        }
    }

    /// The launcher's exit code when this child failed.
    pub fn failure_exit_code(self) -> ExitCode {
        match self {
            // The bridge and its board are the plant side of the loop.
            Role::Plant | Role::Bridge | Role::Board => ExitCode::PlantFailed,
            Role::Servo | Role::ExternalServo => ExitCode::ServoFailed,
            Role::Monitor => ExitCode::MonitorFailed,
        }
    }
}

/// Why a run did not complete.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Setting the run up failed (run directory, iceoryx2, a config mismatch).
    #[error("{0}")]
    Setup(String),
    /// A child process failed; the others were stopped.
    #[error("{role} failed ({status}); the other processes were stopped")]
    Child {
        /// Which.
        role: &'static str,
        /// How it ended.
        status: String,
        /// The launcher's exit code for it.
        code: ExitCode,
    },
    /// The servo failed during a run whose plant keeps running without it
    /// (`servo_exit = "keep-running"`); the plant ran to its end in its safe state.
    #[error("the servo failed ({0}); the plant ran to its end in its safe state (servo_exit = \"keep-running\"), and the report above is the plant's")]
    ServoFailed(String),
    /// The bridge faulted the link (its error counter passed its limit) and asked the
    /// board for its safe state; the report covers the run up to the fault.
    #[error("the bridge faulted the link ({0}): its error counter passed its limit and the board was asked for its safe state; the report above covers the run up to the fault")]
    LinkFaulted(String),
    /// The monitor failed during the run; the loop ran to its end without it.
    #[error("the monitor failed ({0}); the loop ran to its end without it, and the report above comes from the nodes' complete traces")]
    MonitorFailed(String),
    /// The run was interrupted (SIGINT/SIGTERM); every child was stopped.
    #[error("interrupted; every process was stopped")]
    Interrupted,
    /// Shared-memory resources of the instance were left behind.
    #[error("iceoryx2 resources of instance `{0}` were left behind and could not be removed")]
    Leftovers(String),
    /// Live processes hold the instance: nothing was started, nothing of theirs touched.
    #[error("refusing to start: {0}")]
    InstanceBusy(wire::WireError),
    /// The closed loop diverged or the arm hit a crash stop (the loop lost the head): the
    /// report could not be built from its traces.
    #[error("{what} (traces in {})", traces.display())]
    Diverged {
        /// What diverged first, or where the arm hit the stop, in words.
        what: String,
        /// The run directory that keeps the traces.
        traces: PathBuf,
    },
    /// The servo speaks another contract version (or its services another quality of
    /// service's types): refused before the plant started, both versions named.
    #[error("refusing the servo: {}", contract_words(.0))]
    Contract(wire::WireError),
}

impl RunError {
    /// The launcher's exit code: failure (setup), plant/servo/monitor failed (a monitor
    /// that fails during the run stops nothing), interrupted, leftovers, instance busy,
    /// diverged, contract mismatch.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            RunError::Setup(_) => ExitCode::Failure,
            RunError::Child { code, .. } => *code,
            RunError::MonitorFailed(_) => ExitCode::MonitorFailed,
            RunError::ServoFailed(_) => ExitCode::ServoFailed,
            RunError::LinkFaulted(_) => ExitCode::PlantFailed,
            RunError::Interrupted => ExitCode::Interrupted,
            RunError::Leftovers(_) => ExitCode::Leftovers,
            RunError::InstanceBusy(_) => ExitCode::InstanceBusy,
            RunError::Diverged { .. } => ExitCode::Diverged,
            RunError::Contract(_) => ExitCode::Contract,
        }
    }
}

/// A servo's contract mismatch in the launcher's words: both versions and type names,
/// and what to do.
fn contract_words(e: &wire::WireError) -> String {
    match e {
        wire::WireError::ContractMismatch {
            service,
            ours,
            theirs,
            our_type,
            their_type,
        } => format!(
            "it speaks {theirs} ({their_type}) on `{service}`, this run (plant-node, the \
             monitor, the launcher) speaks contract v{ours} ({our_type}): give the servo \
             the type names of contract v{ours} (crates/wire/CONTRACT.md)"
        ),
        e => e.to_string(),
    }
}

/// What the caller may change about a scenario for one run (beside the scenario itself).
#[derive(Debug, Clone, Default)]
pub struct LaunchOptions {
    /// The run directory (default: `<output_dir>/<name>-<UTC timestamp>`).
    pub run_dir: Option<PathBuf>,
    /// The executable that serves as the node processes (default: this one).
    pub node_exe: Option<PathBuf>,
}

/// Runs a scenario in process (lockstep): the traces the nodes would write, from the
/// same tasks the nodes run ([`lab::inproc::run_schedule`], with this executable's law:
/// [`crate::law::servo_law`]).
pub fn run_inproc(s: &Scenario) -> Result<(Vec<PlantTruth>, Vec<ServoTelemetry>), RunError> {
    (crate::law::servo_law().run_schedule)(
        &s.drive,
        &s.controller,
        s.file.seed,
        s.file.disturbances_from_sample,
        s.file.samples,
        &seek_requests(s),
    )
    .map_err(|e| RunError::Setup(e.to_string()))
}

/// UTC `YYYYmmddTHHMMSS` of now (for run directory names).
pub fn utc_stamp() -> String {
    let format = time::macros::format_description!("[year][month][day]T[hour][minute][second]");
    time::OffsetDateTime::now_utc()
        .format(&format)
        .unwrap_or_else(|_| "unknown-time".into())
}

fn make_run_dir(s: &Scenario, opts: &LaunchOptions) -> Result<PathBuf, RunError> {
    let dir = match &opts.run_dir {
        Some(d) => d.clone(),
        None => {
            let base = s
                .file
                .output_dir
                .join(format!("{}-{}", s.file.name, utc_stamp()));
            // Two runs in the same second get distinct directories.
            let mut dir = base.clone();
            let mut i = 1;
            while dir.exists() {
                dir = PathBuf::from(format!("{}-{i}", base.display()));
                i += 1;
            }
            dir
        }
    };
    std::fs::create_dir_all(&dir).map_err(|e| {
        RunError::Setup(format!(
            "cannot create the run directory {}: {e}",
            dir.display()
        ))
    })?;
    let text = toml::to_string(&s.file).map_err(|e| RunError::Setup(e.to_string()))?;
    std::fs::write(dir.join("scenario.toml"), text)
        .map_err(|e| RunError::Setup(format!("cannot write into {}: {e}", dir.display())))?;
    Ok(dir)
}

/// Runs a scenario as its file says, writes the run directory and returns the report.
///
/// An ipc run first claims its instance ([`loop_ipc::guard::claim_instance`] for the
/// [`LOOP_ROLES`]): while live processes of a loop hold it the run is refused with [`RunError::InstanceBusy`] before anything
/// (the run directory included) is made; the stale resources of the instance's dead
/// nodes (a run that was killed) are removed, and said on stderr.
pub fn run(s: &Scenario, opts: &LaunchOptions, stop: &AtomicBool) -> Result<RunReport, RunError> {
    check_timing(s)?;
    // The servo's law must accept the controller file before anything starts (an
    // external servo's law is its own: the file gives the loop's timing and pitch).
    let law = crate::law::servo_law();
    if s.servo.is_none() {
        (law.check)(&s.controller)
            .map_err(|e| RunError::Setup(format!("the controller file for {}: {e}", law.name)))?;
    }
    if s.file.transport == Transport::Ipc {
        claim(&s.instance)?;
    }
    let dir = make_run_dir(s, opts)?;
    // Real time only: what this host can do, before the nodes start; they embed it.
    let doctor = if needs_doctor(s) {
        Some(crate::doctor::quick(&dir, s.file.cpu.plant).map_err(RunError::Setup)?)
    } else {
        None
    };
    let mut rep = match s.file.transport {
        Transport::Inproc => {
            let (truth, tele) = run_inproc(s)?;
            write_csv(&dir.join("truth.csv"), &truth)
                .map_err(|e| RunError::Setup(e.to_string()))?;
            write_csv(&dir.join("telemetry.csv"), &tele)
                .map_err(|e| RunError::Setup(e.to_string()))?;
            check_divergence(&truth, &tele, &dir)?;
            report::build(s, &truth, &tele, &[], false).map_err(RunError::Setup)?
        }
        Transport::Ipc => {
            let without = run_ipc(s, &dir, opts, stop)?;
            ipc_report(s, &dir, without)?
        }
    };
    rep.run_dir = Some(dir.display().to_string());
    rep.doctor = doctor;
    let json = serde_json::to_string_pretty(&rep).map_err(|e| RunError::Setup(e.to_string()))?;
    std::fs::write(dir.join("report.json"), json + "\n")
        .map_err(|e| RunError::Setup(format!("cannot write the report: {e}")))?;
    Ok(rep)
}

/// The plant side's trace of an ipc run: plant-node's or the emulator's `truth.csv`;
/// for a board that writes no truth (a `[bridge]` run without `truth.csv`), the bridge's
/// link trace ([`bridge::LINK_CSV`]), which the report reads as the measured view.
fn plant_side_trace(s: &Scenario, dir: &std::path::Path) -> Result<Vec<PlantTruth>, RunError> {
    let truth = dir.join("truth.csv");
    if s.file.bridge.is_some() && !truth.exists() {
        let link = dir.join(bridge::LINK_CSV);
        return read_csv(&link).map_err(|e| {
            RunError::Setup(format!(
                "reading the bridge's link trace (the board wrote no truth.csv): {e}"
            ))
        });
    }
    read_csv(&truth).map_err(|e| RunError::Setup(format!("reading the plant's trace: {e}")))
}

/// The report of an ipc run from its run directory: the traces, the host samples, the
/// nodes' real-time knobs, the link, the monitor's brief, and what ran on without whom.
fn ipc_report(
    s: &Scenario,
    dir: &std::path::Path,
    without: supervise::RanOnWithout,
) -> Result<RunReport, RunError> {
    let mut monitor_failed = without.monitor;
    let truth = plant_side_trace(s, dir)?;
    let tele_path = dir.join("telemetry.csv");
    let tele: Vec<ServoTelemetry> = if without.servo.is_some() && !tele_path.exists() {
        // A servo that was killed wrote no trace: the report is the plant's.
        Vec::new()
    } else {
        read_csv(&tele_path)
            .map_err(|e| RunError::Setup(format!("reading the servo's trace: {e}")))?
    };
    // What an external servo sends is the drive's business: its NaN is a refused
    // command in the plant's trace, not a divergence of the project's loop.
    let servo_tele: &[ServoTelemetry] = if s.servo.is_some() { &[] } else { &tele };
    check_divergence(&truth, servo_tele, dir)?;
    let host_path = dir.join(host::HOST_CSV);
    let samples: Vec<HostSample> = if host_path.exists() {
        read_csv(&host_path)
            .map_err(|e| RunError::Setup(format!("reading {}: {e}", host::HOST_CSV)))?
    } else {
        Vec::new()
    };
    let mut rep = report::build(s, &truth, &tele, &samples, true).map_err(RunError::Setup)?;
    let read = |f: &str| -> Option<serde_json::Value> {
        serde_json::from_str(&std::fs::read_to_string(dir.join(f)).ok()?).ok()
    };
    let mut rt = serde_json::Map::new();
    for (node, file) in [("plant", "plant.json"), ("servo", "servo.json")] {
        if let Some(v) = read(file).and_then(|v| v.get("rt").cloned()) {
            rt.insert(node.into(), v);
        }
    }
    rep.safety.commands = read("plant.json")
        .as_ref()
        .and_then(crate::report::CommandsBrief::of_plant_summary);
    rep.rt = Some(serde_json::Value::Object(rt));
    if s.file.bridge.is_some() {
        rep.link = read("bridge.json");
    }
    if monitor_failed.is_none() && s.file.monitor.enabled {
        // The monitor's summary as its type: a summary it could not write whole, or one
        // that does not read, is the monitor's failure, said with the file.
        match crate::report::MonitorBrief::read(&dir.join("monitor")) {
            Ok(m) => rep.monitor = Some(m),
            Err(e) => monitor_failed = Some(format!("its summary does not read: {e}")),
        }
    }
    rep.monitor_failed = monitor_failed;
    rep.servo_failed = without.servo;
    rep.link_failed = without.link;
    Ok(rep)
}

/// Whether a run gets the quick doctor (and its nodes `--doctor`): an ipc run in real
/// time. Lockstep and in-process runs have no real time to judge.
pub fn needs_doctor(s: &Scenario) -> bool {
    s.file.transport == Transport::Ipc && s.file.clock == node_runtime::ClockMode::Realtime
}

/// What diverged first in a run's traces (a non-finite value, or the arm at a crash
/// stop), in words; `None` for a loop that held. The check of every run before its
/// report (and of the Python package's in-process runs).
pub fn divergence(truth: &[PlantTruth], tele: &[ServoTelemetry]) -> Option<String> {
    // A loop that diverges drives the arm into a crash stop first (the stops hold it),
    // so both end the run the same way, with what happened first.
    diverged::first_divergence(truth, tele).or_else(|| diverged::first_crash_stop(truth))
}

/// A diverged loop is an error that names what diverged (the traces stay in the run
/// directory), not a report of NaN figures.
fn check_divergence(
    truth: &[PlantTruth],
    tele: &[ServoTelemetry],
    dir: &std::path::Path,
) -> Result<(), RunError> {
    match divergence(truth, tele) {
        Some(what) => Err(RunError::Diverged {
            what,
            traces: dir.to_path_buf(),
        }),
        None => Ok(()),
    }
}

/// Claims the instance for an ipc run; says on stderr what stale resources were removed.
fn claim(instance: &wire::Instance) -> Result<(), RunError> {
    let cleaned = loop_ipc::guard::claim_instance(instance, &LOOP_ROLES).map_err(|e| match e {
        e @ wire::WireError::InstanceBusy { .. } => RunError::InstanceBusy(e),
        e => RunError::Setup(e.to_string()),
    })?;
    if let Some(msg) = cleaned.message(instance) {
        eprintln!("launch: {msg}");
    }
    Ok(())
}

fn check_timing(s: &Scenario) -> Result<(), RunError> {
    // plant-node is the emulated drive: D = 0, its own contract; a board behind the
    // bridge runs the [bridge] table's D.
    let d = &s.drive.timing;
    let delay = s.file.bridge.as_ref().map_or(0, |b| b.delay_periods);
    let plant = node_runtime::LoopDelay::new(d.ts_s, d.td_s).with_delay_periods(delay);
    node_runtime::check_timing(plant, s.controller.timing.loop_delay())
        .map_err(|e| RunError::Setup(e.to_string()))
}
