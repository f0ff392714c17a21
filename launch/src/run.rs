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
use plant_node::{Applied, Sample};
use servo_node::ControlOutput;
use wire::services::{create_node, instance_services_exist, open_pubsub, Ipc};
use wire::trace::{read_csv, write_csv};
use wire::{Command, PlantTruth, SeekRequest, ServoTelemetry, CLOCK_LOCKSTEP};

use crate::inproc::ClosedLoop;
use crate::report::{self, mode_name, RunReport};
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
    pub fn failure_exit_code(self) -> u8 {
        match self {
            Role::Plant => 11,
            Role::Servo => 12,
            Role::Monitor => 13,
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
        code: u8,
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
    /// The launcher's exit code: 1 setup, 11/12/13 plant/servo/monitor failed (a
    /// monitor that fails during the run stops nothing), 130 interrupted, 14 leftovers.
    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::Setup(_) => 1,
            RunError::Child { code, .. } => *code,
            RunError::MonitorFailed(_) => 13,
            RunError::Interrupted => 130,
            RunError::Leftovers(_) => 14,
        }
    }
}

/// What the caller may change about a scenario for one run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// The run directory (default: `<output_dir>/<name>-<UTC timestamp>`).
    pub run_dir: Option<PathBuf>,
    /// The executable that serves as the node processes (default: this one).
    pub node_exe: Option<PathBuf>,
}

/// Converts one in-process sample into the plant's truth message.
fn truth_of(sample: &Sample, applied: &Applied) -> PlantTruth {
    PlantTruth {
        seq: sample.k,
        t_s: sample.t_s,
        y_um: sample.y_um,
        yv_um: sample.yv_um,
        yp_um: sample.yp_um,
        d_um: sample.d_um,
        y_meas_um: sample.y_meas_um,
        u_vcm_applied_v: applied.u_vcm_v,
        u_pzt_applied_v: applied.u_pzt_v,
        clock: CLOCK_LOCKSTEP,
        ..Default::default()
    }
}

/// Converts one in-process controller output into the servo's telemetry message.
fn telemetry_of(seq: u64, y_meas_um: f64, o: &ControlOutput) -> ServoTelemetry {
    let t = &o.telemetry;
    ServoTelemetry {
        seq,
        yr_um: t.yr_um,
        y_meas_um,
        yv_hat_um: t.yv_hat_um,
        vv_hat_um_per_s: t.vv_hat_um_per_s,
        yp_hat_um: t.yp_hat_um,
        vp_hat_um_per_s: t.vp_hat_um_per_s,
        gamma: t.gamma,
        zeta1: t.zeta1,
        u1_law_v: t.u1_law_v,
        u2_law_v: t.u2_law_v,
        u_vcm_v: o.u_vcm_v,
        u_pzt_v: o.u_pzt_v,
        mode: match t.mode {
            servo_node::Mode::Proposed => wire::MODE_PROPOSED,
            servo_node::Mode::Conventional => wire::MODE_CONVENTIONAL,
            servo_node::Mode::VcmOnly => wire::MODE_VCM_ONLY,
        },
        ..Default::default()
    }
}

/// Runs a scenario in process (lockstep): the traces the nodes would write.
pub fn run_inproc(s: &Scenario) -> Result<(Vec<PlantTruth>, Vec<ServoTelemetry>), RunError> {
    let mut cl = ClosedLoop::new(&s.drive, &s.controller, s.file.seed)
        .map_err(|e| RunError::Setup(e.to_string()))?;
    cl.set_disturbances_from(s.file.disturbances_from_sample);
    let n = s.file.samples as usize;
    let mut truth = Vec::with_capacity(n);
    let mut tele = Vec::with_capacity(n);
    let mut seeks = s.file.seek.iter().peekable();
    for k in 0..s.file.samples {
        while let Some(e) = seeks.next_if(|e| e.at_sample <= k) {
            cl.seek(e.yr_um)
                .map_err(|e| RunError::Setup(e.to_string()))?;
        }
        let (row, applied) = cl.step_applied();
        truth.push(truth_of(&row.sample, &applied));
        tele.push(telemetry_of(k, row.sample.y_meas_um, &row.output));
    }
    Ok((truth, tele))
}

/// UTC `YYYYmmddTHHMMSS` of now (for run directory names).
fn utc_stamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}

fn make_run_dir(s: &Scenario, opts: &RunOptions) -> Result<PathBuf, RunError> {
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
pub fn run(s: &Scenario, opts: &RunOptions, stop: &AtomicBool) -> Result<RunReport, RunError> {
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
    if (d.ts_s - c.ts_s).abs() > 1e-9 || (d.td_s - c.td_s).abs() > 1e-9 {
        return Err(RunError::Setup(format!(
            "the drive runs Ts = {} µs, Td = {} µs but the controller is configured for Ts = {} µs, Td = {} µs",
            d.ts_s * 1e6,
            d.td_s * 1e6,
            c.ts_s * 1e6,
            c.td_s * 1e6
        )));
    }
    Ok(())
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

fn rt_args(args: &mut Vec<String>, s: &Scenario, cpu: Option<usize>) {
    if let Some(c) = cpu {
        args.extend(["--cpu".into(), c.to_string()]);
    }
    if s.file.realtime.lock_memory {
        args.push("--lock-memory".into());
    }
    if let Some(p) = s.file.realtime.priority {
        args.extend(["--priority".into(), p.to_string()]);
    }
}

fn servo_args(s: &Scenario, dir: &Path) -> Vec<String> {
    let mut a: Vec<String> = vec![
        "run".into(),
        "--instance".into(),
        s.instance.to_string(),
        "--mode".into(),
        mode_name(s.controller.mode).into(),
        "--wait".into(),
        s.file.realtime.wait.as_str().into(),
        "--trace".into(),
        dir.join("telemetry.csv").display().to_string(),
        "--summary".into(),
        dir.join("servo.json").display().to_string(),
        "--trace-capacity".into(),
        s.file.samples.to_string(),
    ];
    if let Source::File(p) = &s.controller_source {
        a.extend(["--controller".into(), p.display().to_string()]);
    }
    rt_args(&mut a, s, s.file.cpu.servo);
    a
}

fn plant_args(s: &Scenario, dir: &Path) -> Vec<String> {
    let mut a: Vec<String> = vec![
        "run".into(),
        "--instance".into(),
        s.instance.to_string(),
        "--seed".into(),
        s.file.seed.to_string(),
        "--clock".into(),
        s.file.clock.as_str().into(),
        "--samples".into(),
        s.file.samples.to_string(),
        "--spin-margin-us".into(),
        s.file.realtime.spin_margin_us.to_string(),
        "--wait".into(),
        s.file.realtime.wait.as_str().into(),
        "--trace".into(),
        dir.join("truth.csv").display().to_string(),
        "--summary".into(),
        dir.join("plant.json").display().to_string(),
    ];
    if s.file.disturbances_from_sample > 0 {
        a.extend([
            "--disturbances-from-sample".into(),
            s.file.disturbances_from_sample.to_string(),
        ]);
    }
    if let Source::File(p) = &s.drive_source {
        a.extend(["--drive".into(), p.display().to_string()]);
    }
    rt_args(&mut a, s, s.file.cpu.plant);
    a
}

fn monitor_args(s: &Scenario, dir: &Path) -> Vec<String> {
    let m = &s.file.monitor;
    let mut a: Vec<String> = vec![
        "record".into(),
        "--instance".into(),
        s.instance.to_string(),
        "--out".into(),
        dir.join("monitor").display().to_string(),
        "--ts-s".into(),
        format!("{:?}", s.ts_s()),
        "--track-pitch-nm".into(),
        format!("{:?}", m.track_pitch_nm),
        "--drain-interval-ms".into(),
        m.drain_interval_ms.to_string(),
        "--sched".into(),
        m.sched.clone(),
        "--nice".into(),
        m.nice.to_string(),
        "--expect-samples".into(),
        s.file.samples.to_string(),
        "--scenario".into(),
        s.file.name.clone(),
    ];
    for t in &s.file.track_following {
        a.extend([
            "--track-following".into(),
            format!("{}:{}", t.from_sample, t.to_sample),
        ]);
    }
    if s.file.disturbances_from_sample > 0 {
        a.extend([
            "--disturbances-from-sample".into(),
            s.file.disturbances_from_sample.to_string(),
        ]);
    }
    if let Some(c) = s.file.cpu.monitor {
        a.extend(["--cpu".into(), c.to_string()]);
    }
    a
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
    opts: &RunOptions,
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

    children.push(spawn(exe, Role::Servo, &servo_args(s, dir), dir)?);
    wait_ready("servo-node", children, stop, || {
        commands.dynamic_config().number_of_publishers() >= 1
    })?;
    // The monitor before the schedule, so that it records the seek requests too.
    if s.file.monitor.enabled {
        children.push(spawn(exe, Role::Monitor, &monitor_args(s, dir), dir)?);
        wait_ready("monitor", children, stop, || {
            truth.dynamic_config().number_of_subscribers() >= 1
        })?;
    }
    seek_pub.update_connections().map_err(|e| {
        RunError::Setup(format!(
            "connecting to the servo's reference subscriber: {e:?}"
        ))
    })?;
    for (i, e) in s.file.seek.iter().enumerate() {
        seek_pub
            .send_copy(SeekRequest {
                request_id: i as u64,
                yr_um: e.yr_um,
                at_seq: e.at_sample,
            })
            .map_err(|e| RunError::Setup(format!("sending the seek schedule: {e:?}")))?;
    }

    // The servo refreshes its reference connections every millisecond while no sample
    // flows; give it several before the first sample, so that the whole schedule is in
    // its queue when the plant starts.
    std::thread::sleep(Duration::from_millis(10));

    children.push(spawn(exe, Role::Plant, &plant_args(s, dir), dir)?);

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
