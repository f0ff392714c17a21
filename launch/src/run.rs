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

use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::PortFactory;
use node_runtime::{ExitCode, RtArgs};
use wire::services::{create_node, instance_services_exist, open_pubsub, Ipc};
use wire::trace::{read_csv, write_csv};
use wire::{Command, PlantTruth, SeekRequest, ServoTelemetry};

use crate::report::{self, RunReport};
use crate::scenario::{Scenario, Source, Transport};

/// Which process of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The emulated drive.
    Plant,
    /// The controller.
    Servo,
    /// The recorder.
    Monitor,
}

impl Role {
    /// The node's name.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Plant => "plant-node",
            Role::Servo => "servo-node",
            Role::Monitor => "monitor",
        }
    }

    /// The launcher's exit code when this child failed.
    pub fn failure_exit_code(self) -> ExitCode {
        match self {
            Role::Plant => ExitCode::PlantFailed,
            Role::Servo => ExitCode::ServoFailed,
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
    /// The monitor failed during the run; the loop ran to its end without it.
    #[error("the monitor failed ({0}); the loop ran to its end without it, and the report above comes from the nodes' complete traces")]
    MonitorFailed(String),
    /// The run was interrupted (SIGINT/SIGTERM); every child was stopped.
    #[error("interrupted; every process was stopped")]
    Interrupted,
    /// Shared-memory resources of the instance were left behind.
    #[error("iceoryx2 resources of instance `{0}` were left behind and could not be removed")]
    Leftovers(String),
}

impl RunError {
    /// The launcher's exit code: failure (setup), plant/servo/monitor failed (a monitor
    /// that fails during the run stops nothing), interrupted, leftovers.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            RunError::Setup(_) => ExitCode::Failure,
            RunError::Child { code, .. } => *code,
            RunError::MonitorFailed(_) => ExitCode::MonitorFailed,
            RunError::Interrupted => ExitCode::Interrupted,
            RunError::Leftovers(_) => ExitCode::Leftovers,
        }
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
/// same tasks the nodes run ([`crate::inproc::run_schedule`]).
pub fn run_inproc(s: &Scenario) -> Result<(Vec<PlantTruth>, Vec<ServoTelemetry>), RunError> {
    crate::inproc::run_schedule(
        &s.drive,
        &s.controller,
        s.file.seed,
        s.file.disturbances_from_sample,
        s.file.samples,
        &seek_requests(s),
    )
    .map_err(|e| RunError::Setup(e.to_string()))
}

/// The scenario's seek schedule as the requests the launcher sends the servo.
pub fn seek_requests(s: &Scenario) -> Vec<SeekRequest> {
    s.file
        .seek
        .iter()
        .enumerate()
        .map(|(i, e)| SeekRequest {
            request_id: i as u64,
            yr_um: e.yr_um,
            at_seq: e.at_sample,
        })
        .collect()
}

/// UTC `YYYYmmddTHHMMSS` of now (for run directory names).
fn utc_stamp() -> String {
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
pub fn run(s: &Scenario, opts: &LaunchOptions, stop: &AtomicBool) -> Result<RunReport, RunError> {
    check_timing(s)?;
    let dir = make_run_dir(s, opts)?;
    let (mut rep, truth, tele) = match s.file.transport {
        Transport::Inproc => {
            let (truth, tele) = run_inproc(s)?;
            let rep = report::build(s, &truth, &tele, false).map_err(RunError::Setup)?;
            (rep, truth, tele)
        }
        Transport::Ipc => {
            let mut monitor_failed = run_ipc(s, &dir, opts, stop)?;
            let truth: Vec<PlantTruth> = read_csv(&dir.join("truth.csv"))
                .map_err(|e| RunError::Setup(format!("reading the plant's trace: {e}")))?;
            let tele: Vec<ServoTelemetry> = read_csv(&dir.join("telemetry.csv"))
                .map_err(|e| RunError::Setup(format!("reading the servo's trace: {e}")))?;
            let mut rep = report::build(s, &truth, &tele, true).map_err(RunError::Setup)?;
            let read = |f: &str| -> Option<serde_json::Value> {
                serde_json::from_str(&std::fs::read_to_string(dir.join(f)).ok()?).ok()
            };
            let mut rt = serde_json::Map::new();
            for (node, file) in [("plant", "plant.json"), ("servo", "servo.json")] {
                if let Some(v) = read(file).and_then(|v| v.get("rt").cloned()) {
                    rt.insert(node.into(), v);
                }
            }
            rep.rt = Some(serde_json::Value::Object(rt));
            if monitor_failed.is_none() && s.file.monitor.enabled {
                // The monitor's summary as its type: a summary it could not write whole,
                // or one that does not read, is the monitor's failure, said with the file.
                match crate::report::MonitorBrief::read(&dir.join("monitor")) {
                    Ok(m) => rep.monitor = Some(m),
                    Err(e) => monitor_failed = Some(format!("its summary does not read: {e}")),
                }
            }
            rep.monitor_failed = monitor_failed;
            (rep, truth, tele)
        }
    };
    if s.file.transport == Transport::Inproc {
        write_csv(&dir.join("truth.csv"), &truth).map_err(|e| RunError::Setup(e.to_string()))?;
        write_csv(&dir.join("telemetry.csv"), &tele).map_err(|e| RunError::Setup(e.to_string()))?;
    }
    rep.run_dir = Some(dir.display().to_string());
    let json = serde_json::to_string_pretty(&rep).map_err(|e| RunError::Setup(e.to_string()))?;
    std::fs::write(dir.join("report.json"), json + "\n")
        .map_err(|e| RunError::Setup(format!("cannot write the report: {e}")))?;
    Ok(rep)
}

fn check_timing(s: &Scenario) -> Result<(), RunError> {
    let (d, c) = (&s.drive.timing, &s.controller.timing);
    node_runtime::check_timing(d.ts_s, d.td_s, c.ts_s, c.td_s)
        .map_err(|e| RunError::Setup(e.to_string()))
}

struct Running {
    role: Role,
    child: Child,
    status: Option<ExitStatus>,
}

fn spawn(exe: &Path, role: Role, args: &[String], dir: &Path) -> Result<Running, RunError> {
    let out = File::create(dir.join(format!("{}.out", role.as_str())))
        .map_err(|e| RunError::Setup(format!("cannot create {}.out: {e}", role.as_str())))?;
    let mut cmd = Process::new(exe);
    cmd.arg(role.as_str())
        .args(args)
        .stdin(Stdio::null())
        .stdout(out);
    // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            Ok(())
        });
    }
    let child = cmd.spawn().map_err(|e| {
        RunError::Setup(format!(
            "cannot start {} ({}): {e}",
            role.as_str(),
            exe.display()
        ))
    })?;
    Ok(Running {
        role,
        child,
        status: None,
    })
}

fn signal(r: &Running, sig: i32) {
    if r.status.is_none() {
        // SAFETY: kill with a pid we own and have not reaped.
        unsafe { libc::kill(r.child.id() as i32, sig) };
    }
}

fn poll(r: &mut Running) -> Option<ExitStatus> {
    if r.status.is_none() {
        if let Ok(Some(st)) = r.child.try_wait() {
            r.status = Some(st);
        }
    }
    r.status
}

fn describe(st: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (st.code(), st.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "ended".into(),
    }
}

/// Stops every child still running: SIGINT, then SIGKILL after `grace`; reaps all.
fn stop_all(children: &mut [Running], grace: Duration) {
    for c in children.iter() {
        signal(c, libc::SIGINT);
    }
    let t0 = Instant::now();
    while children.iter_mut().any(|c| poll(c).is_none()) && t0.elapsed() < grace {
        std::thread::sleep(Duration::from_millis(2));
    }
    for c in children.iter_mut() {
        if poll(c).is_none() {
            signal(c, libc::SIGKILL);
            c.status = c.child.wait().ok();
        }
    }
}

fn rt_of(s: &Scenario, cpu: Option<usize>) -> RtArgs {
    RtArgs {
        cpu,
        lock_memory: s.file.realtime.lock_memory,
        priority: s.file.realtime.priority,
    }
}

/// The servo's options for this run (its command line is their [`to_args`]).
///
/// [`to_args`]: servo_node::node::RunArgs::to_args
pub fn servo_args(s: &Scenario, dir: &Path) -> servo_node::node::RunArgs {
    servo_node::node::RunArgs {
        instance: s.instance.clone(),
        controller_file: match &s.controller_source {
            Source::File(p) => Some(p.clone()),
            Source::Paper => None,
        },
        mode: Some(s.controller.mode),
        wait: s.file.realtime.wait,
        trace: Some(dir.join("telemetry.csv")),
        summary: Some(dir.join("servo.json")),
        trace_capacity: s.file.samples as usize,
        rt: rt_of(s, s.file.cpu.servo),
        ..servo_node::node::RunArgs::default()
    }
}

/// The plant's options for this run (its command line is their [`to_args`]).
///
/// [`to_args`]: plant_node::node::RunArgs::to_args
pub fn plant_args(s: &Scenario, dir: &Path) -> plant_node::node::RunArgs {
    plant_node::node::RunArgs {
        drive: match &s.drive_source {
            Source::File(p) => Some(p.clone()),
            Source::Paper => None,
        },
        seed: s.file.seed,
        disturbances_from_sample: s.file.disturbances_from_sample,
        clock: s.file.clock,
        samples: Some(s.file.samples),
        spin_margin_us: u64::from(s.file.realtime.spin_margin_us),
        wait: s.file.realtime.wait,
        trace: Some(dir.join("truth.csv")),
        summary: Some(dir.join("plant.json")),
        rt: rt_of(s, s.file.cpu.plant),
        ..plant_node::node::RunArgs::new(s.instance.clone())
    }
}

/// The monitor's options for this run (its command line is their [`to_args`]).
///
/// [`to_args`]: monitor::cli::RecordArgs::to_args
pub fn monitor_args(s: &Scenario, dir: &Path) -> monitor::cli::RecordArgs {
    let m = &s.file.monitor;
    monitor::cli::RecordArgs {
        ts_s: s.ts_s(),
        track_pitch_nm: m.track_pitch_nm,
        track_following: s
            .file
            .track_following
            .iter()
            .map(|t| monitor::report::SeqRange {
                from_seq: t.from_sample,
                to_seq: t.to_sample,
            })
            .collect(),
        disturbances_from_sample: (s.file.disturbances_from_sample > 0)
            .then_some(s.file.disturbances_from_sample),
        drain_interval_ms: u64::from(m.drain_interval_ms),
        nice: m.nice,
        sched: m.sched,
        cpu: s.file.cpu.monitor,
        expect_samples: Some(s.file.samples),
        scenario: Some(s.file.name.clone()),
        ..monitor::cli::RecordArgs::new(s.instance.as_str(), dir.join("monitor"))
    }
}

/// How long the servo and the monitor get to become ready.
const READY_TIMEOUT: Duration = Duration::from_secs(20);
/// How long children get to end after SIGINT before SIGKILL.
const GRACE: Duration = Duration::from_millis(800);

/// Runs the node processes; on success, says how the monitor ended if it failed (the
/// loop does not depend on it).
fn run_ipc(
    s: &Scenario,
    dir: &Path,
    opts: &LaunchOptions,
    stop: &AtomicBool,
) -> Result<Option<String>, RunError> {
    let exe = match &opts.node_exe {
        Some(e) => e.clone(),
        None => std::env::current_exe()
            .map_err(|e| RunError::Setup(format!("cannot find this executable: {e}")))?,
    };
    let mut children: Vec<Running> = Vec::with_capacity(3);
    let result = supervise(s, dir, &exe, stop, &mut children);
    stop_all(&mut children, GRACE);
    // Every child is reaped. Anything of the instance still in shared memory belongs to
    // a child that was killed: clean it, then check.
    if instance_services_exist(&s.instance) {
        cleanup_dead_nodes();
    }
    if instance_services_exist(&s.instance) {
        return Err(RunError::Leftovers(s.instance.to_string()));
    }
    result
}

/// Removes the resources of dead iceoryx2 nodes (processes that were killed).
pub fn cleanup_dead_nodes() {
    let cfg = iceoryx2::config::Config::global_config();
    let _ = iceoryx2::node::Node::<Ipc>::list(cfg, |state| {
        if let iceoryx2::node::NodeState::Dead(view) = state {
            let _ = view.try_remove_stale_resources();
        }
        iceoryx2::prelude::CallbackProgression::Continue
    });
}

fn child_failed(c: &Running, st: ExitStatus) -> RunError {
    RunError::Child {
        role: c.role.as_str(),
        status: describe(st),
        code: c.role.failure_exit_code(),
    }
}

/// Waits until `ready()` or a child ends or the stop flag or the timeout.
fn wait_ready(
    what: &str,
    children: &mut [Running],
    stop: &AtomicBool,
    mut ready: impl FnMut() -> bool,
) -> Result<(), RunError> {
    let t0 = Instant::now();
    loop {
        if ready() {
            return Ok(());
        }
        for c in children.iter_mut() {
            if let Some(st) = poll(c) {
                return Err(child_failed(c, st));
            }
        }
        if stop.load(Ordering::Relaxed) {
            return Err(RunError::Interrupted);
        }
        if t0.elapsed() > READY_TIMEOUT {
            return Err(RunError::Setup(format!(
                "{what} was not ready after {READY_TIMEOUT:?}"
            )));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Starts the children in order and waits for them. A failed plant or servo stops the
/// run; a failed monitor does not (it only reads, and the loop never depends on it):
/// the run goes on and its failure is returned.
fn supervise(
    s: &Scenario,
    dir: &Path,
    exe: &Path,
    stop: &AtomicBool,
    children: &mut Vec<Running>,
) -> Result<Option<String>, RunError> {
    let setup = |e: wire::WireError| RunError::Setup(e.to_string());
    let node = create_node("launch", &s.instance).map_err(setup)?;
    let commands = open_pubsub::<Command>(&node, &s.instance).map_err(setup)?;
    let reference = open_pubsub::<SeekRequest>(&node, &s.instance).map_err(setup)?;
    let truth = open_pubsub::<PlantTruth>(&node, &s.instance).map_err(setup)?;
    let seek_pub = reference.publisher_builder().create().map_err(|e| {
        setup(wire::services::port_error(
            &s.instance,
            wire::Topic::Reference,
            "publisher",
            e,
        ))
    })?;

    let mut servo = vec!["run".to_string()];
    servo.extend(servo_args(s, dir).to_args());
    children.push(spawn(exe, Role::Servo, &servo, dir)?);
    wait_ready("servo-node", children, stop, || {
        commands.dynamic_config().number_of_publishers() >= 1
    })?;
    // The monitor before the schedule, so that it records the seek requests too.
    if s.file.monitor.enabled {
        let mut monitor = vec!["record".to_string()];
        monitor.extend(monitor_args(s, dir).to_args());
        children.push(spawn(exe, Role::Monitor, &monitor, dir)?);
        wait_ready("monitor", children, stop, || {
            truth.dynamic_config().number_of_subscribers() >= 1
        })?;
    }
    seek_pub.update_connections().map_err(|e| {
        RunError::Setup(format!(
            "connecting to the servo's reference subscriber: {e:?}"
        ))
    })?;
    for r in seek_requests(s) {
        seek_pub
            .send_copy(r)
            .map_err(|e| RunError::Setup(format!("sending the seek schedule: {e:?}")))?;
    }

    // The servo refreshes its reference connections every millisecond while no sample
    // flows; give it several before the first sample, so that the whole schedule is in
    // its queue when the plant starts.
    std::thread::sleep(Duration::from_millis(10));

    let mut plant = vec!["run".to_string()];
    plant.extend(plant_args(s, dir).to_args());
    children.push(spawn(exe, Role::Plant, &plant, dir)?);

    // The plant ends a bounded run; the servo answers its last sample and ends; the
    // monitor ends when it has drained the plant's last sample.
    let mut plant_done_at: Option<Instant> = None;
    let mut interrupted = false;
    let mut monitor_failed: Option<String> = None;
    loop {
        if stop.load(Ordering::Relaxed) && !interrupted {
            interrupted = true;
            for c in children.iter() {
                signal(c, libc::SIGINT);
            }
        }
        let mut all_done = true;
        for c in children.iter_mut() {
            match poll(c) {
                Some(st) if !st.success() && !interrupted && c.role == Role::Monitor => {
                    if monitor_failed.is_none() {
                        let how = describe(st);
                        eprintln!(
                            "launch: the monitor failed ({how}); the loop runs on without it"
                        );
                        monitor_failed = Some(how);
                    }
                }
                Some(st) if !st.success() && !interrupted => return Err(child_failed(c, st)),
                Some(_) => {
                    if c.role == Role::Plant && plant_done_at.is_none() {
                        plant_done_at = Some(Instant::now());
                    }
                }
                None => all_done = false,
            }
        }
        if all_done {
            break;
        }
        if plant_done_at.is_some_and(|t| t.elapsed() > Duration::from_secs(10)) {
            return Err(RunError::Setup(
                "the plant ended but the servo or the monitor did not end within 10 s".into(),
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    if interrupted {
        return Err(RunError::Interrupted);
    }
    Ok(monitor_failed)
}
