//! The node processes of an ipc run: started in order, watched, stopped, reaped, and
//! their shared memory checked.

use std::path::Path;
use std::process::ExitStatus;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::prelude::PortFactory;
use loop_ipc::services::{create_node, instance_services_exist, open_pubsub, PubSub};
use loop_ipc::{service_speaks, Confirm, SeekPorts};
use wire::trace::write_csv;
use wire::PlantTruth;

use super::args::{monitor_args, plant_args, servo_args};
use super::host::{step_aside, HostWatch};
use super::tap::TelemetryTap;
use super::{seek_requests, LaunchOptions, Role, RunError, LAUNCH_ROLE, LOOP_ROLES};
use crate::procs::{Child, Ended, Options, Stderr};
use crate::scenario::Scenario;

/// How often the launcher looks at its children (and samples the host) during a run.
const POLL: Duration = Duration::from_millis(5);

struct Running {
    role: Role,
    child: Child,
}

/// Starts `exe {role} args…`: stdout into `{role}.out`, stderr the launcher's own, and
/// SIGTERM from the kernel should the launcher die.
fn spawn(exe: &Path, role: Role, args: &[String], dir: &Path) -> Result<Running, RunError> {
    let mut all = vec![role.as_str().to_string()];
    all.extend_from_slice(args);
    spawn_program(exe, role, &all, dir)
}

/// Starts `program args…` as `role`, as [`spawn`] does (an external servo).
fn spawn_program(
    program: &Path,
    role: Role,
    args: &[String],
    dir: &Path,
) -> Result<Running, RunError> {
    let opts = Options {
        stderr: Stderr::Inherit,
        parent_death_signal: Some(libc::SIGTERM),
    };
    let child = Child::spawn_with(program, args, dir, role.as_str(), opts)
        .map_err(|e| RunError::Setup(e.to_string()))?;
    Ok(Running { role, child })
}

/// Stops every child still running: SIGINT, then SIGKILL after `grace`; reaps all.
fn stop_all(children: &mut [Running], grace: Duration) {
    for c in children.iter() {
        c.child.signal(libc::SIGINT);
    }
    let t0 = Instant::now();
    while children.iter_mut().any(|c| c.child.poll().is_none()) && t0.elapsed() < grace {
        std::thread::sleep(Duration::from_millis(2));
    }
    for c in children.iter_mut() {
        c.child.kill();
    }
}

/// How long servo-node and the monitor get to become ready (an external servo: its
/// `[servo] ready_timeout_s`).
const READY_TIMEOUT: Duration = Duration::from_secs(20);
/// How long children get to end after SIGINT before SIGKILL.
const GRACE: Duration = Duration::from_millis(800);

/// The children that failed while the loop ran on without them.
#[derive(Debug, Default)]
pub(super) struct RanOnWithout {
    /// How the monitor ended, if it failed (the loop never depends on it).
    pub monitor: Option<String>,
    /// How the servo ended, if it failed under `[safety] servo_exit = "keep-running"`
    /// (the plant ticked on in its safe state).
    pub servo: Option<String>,
    /// How the bridge ended, if it faulted the link (its error counter passed its
    /// limit; the board was asked for its safe state): the others were stopped, and the
    /// traces cover the run up to the fault.
    pub link: Option<String>,
}

/// Whether the bridge's summary in `dir` says that it faulted the link.
fn link_faulted(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join("bridge.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v["outcome"] == "link-faulted")
}

/// Runs the node processes; on success, says which children failed while the loop ran
/// on without them.
pub(super) fn run_ipc(
    s: &Scenario,
    dir: &Path,
    opts: &LaunchOptions,
    stop: &AtomicBool,
) -> Result<RanOnWithout, RunError> {
    let exe = match &opts.node_exe {
        Some(e) => e.clone(),
        None => std::env::current_exe()
            .map_err(|e| RunError::Setup(format!("cannot find this executable: {e}")))?,
    };
    let mut children: Vec<Running> = Vec::with_capacity(3);
    let result = supervise(s, dir, &exe, stop, &mut children);
    stop_all(&mut children, GRACE);
    check_leftovers(&s.instance)?;
    result
}

/// After every child is reaped: anything of the instance still in shared memory belongs
/// to a child that was killed (or an observer that was): its dead nodes are cleaned, then
/// what is left is looked at. Services that a live node of another process holds (a
/// reader that joined the run: a Python subscriber, `iox2`, a monitor by hand) are
/// theirs: said on stderr with each holder's node, pid and executable, and never a
/// failure; iceoryx2 removes them when their last holder ends (one that is killed leaves
/// them for the instance's next start to clean). Services that no live process holds are
/// a leak: [`RunError::Leftovers`].
fn check_leftovers(instance: &wire::Instance) -> Result<(), RunError> {
    if !instance_services_exist(instance) {
        return Ok(());
    }
    if let Ok(cleaned) = loop_ipc::guard::clean_dead_nodes(instance) {
        if let Some(msg) = cleaned.message(instance) {
            eprintln!("launch: {msg}");
        }
    }
    if !instance_services_exist(instance) {
        return Ok(());
    }
    let holders = loop_ipc::guard::service_holders(instance).unwrap_or_default();
    if holders.alive.is_empty() || !holders.unheld.is_empty() {
        if !holders.unheld.is_empty() {
            eprintln!(
                "launch: instance `{instance}`: no live process holds {}",
                holders.unheld.join(", ")
            );
        }
        return Err(RunError::Leftovers(instance.to_string()));
    }
    let n = holders.alive.len();
    eprintln!(
        "launch: instance `{instance}`: the run left its services to {n} live observer{} of another process: {}; they are theirs, removed when the last holder ends (a holder that is killed leaves them for the instance's next start to clean)",
        if n == 1 { "" } else { "s" },
        holders
            .alive
            .iter()
            .map(|h| h.to_string())
            .collect::<Vec<_>>()
            .join("; ")
    );
    Ok(())
}

fn child_failed(c: &Running, st: ExitStatus) -> RunError {
    RunError::Child {
        role: c.role.as_str(),
        status: Ended::of(st).to_string(),
        code: c.role.failure_exit_code(),
    }
}

/// Waits until `ready()` is `Ok(true)` or fails, or a child ends, or the stop flag, or
/// `timeout` after `t0` (then `not_ready` says why).
fn wait_until(
    children: &mut [Running],
    stop: &AtomicBool,
    t0: Instant,
    timeout: Duration,
    mut ready: impl FnMut() -> Result<bool, RunError>,
    not_ready: impl FnOnce() -> RunError,
) -> Result<(), RunError> {
    loop {
        if ready()? {
            return Ok(());
        }
        for c in children.iter_mut() {
            if let Some(st) = c.child.poll() {
                return Err(child_failed(c, st));
            }
        }
        if stop.load(Ordering::Relaxed) {
            return Err(RunError::Interrupted);
        }
        if t0.elapsed() > timeout {
            return Err(not_ready());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Waits until `ready()` or a child ends or the stop flag or [`READY_TIMEOUT`].
fn wait_ready(
    what: &str,
    children: &mut [Running],
    stop: &AtomicBool,
    mut ready: impl FnMut() -> bool,
) -> Result<(), RunError> {
    wait_until(
        children,
        stop,
        Instant::now(),
        READY_TIMEOUT,
        || Ok(ready()),
        || RunError::Setup(format!("{what} was not ready after {READY_TIMEOUT:?}")),
    )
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
) -> Result<RanOnWithout, RunError> {
    let setup = |e: wire::WireError| RunError::Setup(e.to_string());
    let node = create_node(LAUNCH_ROLE, &s.instance).map_err(setup)?;
    // Another launcher that claimed the instance at the same moment: both see each
    // other here, and both stop before starting anything.
    let others = loop_ipc::guard::other_loops(&s.instance, &LOOP_ROLES).map_err(setup)?;
    if !others.is_empty() {
        return Err(RunError::InstanceBusy(wire::WireError::InstanceBusy {
            instance: s.instance.to_string(),
            holders: others,
        }));
    }
    start_servo(s, dir, exe, children)?;
    // The seek schedule's sender (which also says when the servo is ready); it never
    // drains telemetry, so it does not subscribe to it.
    let seeks = await_servo(s, &node, stop, children)?;
    // No port: only whether a recorder subscribes to the truth.
    let truth = open_pubsub::<PlantTruth>(&node, &s.instance).map_err(setup)?;
    // An external servo writes no trace of its own: the launcher records its telemetry.
    let tap = match s.servo {
        Some(_) => Some(TelemetryTap::start(s)?),
        None => None,
    };
    start_monitor(s, dir, exe, stop, children, &truth)?;
    send_schedule(s, &seeks)?;
    start_plant_side(s, dir, exe, children)?;
    let mut watch = host_watch(s, children);
    let without = watch_children(s, dir, stop, children, watch.as_mut())?;
    if let Some(w) = &watch {
        w.write(dir).map_err(RunError::Setup)?;
    }
    if let Some(tap) = tap {
        write_tapped_telemetry(tap, dir)?;
    }
    Ok(without)
}

/// Starts the servo: servo-node (this executable), or the scenario's external program.
fn start_servo(
    s: &Scenario,
    dir: &Path,
    exe: &Path,
    children: &mut Vec<Running>,
) -> Result<(), RunError> {
    match &s.servo {
        None => {
            let mut servo = vec!["run".to_string()];
            servo.extend(servo_args(s, dir).to_args());
            children.push(spawn(exe, Role::Servo, &servo, dir)?);
        }
        Some(ext) => {
            let args = ext.args_for(dir);
            eprintln!(
                "launch: the servo is external: {} {}",
                ext.program.display(),
                args.join(" ")
            );
            children.push(spawn_program(
                &ext.program,
                Role::ExternalServo,
                &args,
                dir,
            )?);
        }
    }
    Ok(())
}

/// Waits for the servo to be ready, in the order the contract gives
/// (`crates/wire/CONTRACT.md`, "Readiness"): the `command` service exists, and was created
/// with this contract's type name (checked without opening it: a servo of another
/// version is refused here, both versions named, before anything of the loop opens its
/// services); the launcher's seek sender opens the services (iceoryx2 checks their
/// quality of service); the `command` service has its publisher. The seek sender is
/// returned.
fn await_servo(
    s: &Scenario,
    node: &iceoryx2::node::Node<loop_ipc::Ipc>,
    stop: &AtomicBool,
    children: &mut [Running],
) -> Result<SeekPorts, RunError> {
    let t0 = Instant::now();
    let timeout = s.servo.as_ref().map_or(READY_TIMEOUT, |e| e.ready_timeout);
    let what = servo_what(s);
    let command = s.instance.service_name(wire::Topic::Command);
    let not_ready = |found: &str| {
        RunError::Setup(format!(
            "{what} was not ready after {timeout:?}: {found} (a servo creates its command \
             publisher last, once its other ports exist: crates/wire/CONTRACT.md, \"Readiness\")"
        ))
    };
    wait_until(
        children,
        stop,
        t0,
        timeout,
        || service_speaks::<wire::Command>(&s.instance).map_err(RunError::Contract),
        || not_ready(&format!("no service `{command}` exists")),
    )?;
    let seeks = SeekPorts::open(node, &s.instance, Confirm::No).map_err(|e| match e {
        e @ wire::WireError::ContractMismatch { .. } => RunError::Contract(e),
        e => RunError::Setup(format!(
            "{what} created services that do not open with the contract's quality of \
             service (crates/wire/CONTRACT.md, \"Quality of service\"): {e}"
        )),
    })?;
    wait_until(
        children,
        stop,
        t0,
        timeout,
        || Ok(seeks.servo_ready()),
        || not_ready(&format!("`{command}` exists but has no publisher")),
    )?;
    Ok(seeks)
}

/// The servo as the launcher's messages name it.
fn servo_what(s: &Scenario) -> String {
    match &s.servo {
        None => "servo-node".into(),
        Some(e) => format!("the external servo (`{}`)", e.program.display()),
    }
}

/// Writes what the telemetry tap recorded as the run's `telemetry.csv`.
fn write_tapped_telemetry(tap: TelemetryTap, dir: &Path) -> Result<(), RunError> {
    let rec = tap
        .finish()
        .map_err(|e| RunError::Setup(format!("the external servo's telemetry: {e}")))?;
    if rec.full_drains > 0 {
        eprintln!(
            "launch: the telemetry tap found its buffer full {} time(s): the oldest \
             telemetry of those moments may be missing from telemetry.csv (the loop \
             never waits for it)",
            rec.full_drains
        );
    }
    write_csv(&dir.join("telemetry.csv"), &rec.rows)
        .map_err(|e| RunError::Setup(format!("writing the servo's telemetry: {e}")))
}

/// Starts the monitor, if enabled, and waits until it subscribes (before the schedule,
/// so that it records the seek requests too).
fn start_monitor(
    s: &Scenario,
    dir: &Path,
    exe: &Path,
    stop: &AtomicBool,
    children: &mut Vec<Running>,
    truth: &PubSub<PlantTruth>,
) -> Result<(), RunError> {
    if s.file.monitor.enabled {
        let mut monitor = vec!["record".to_string()];
        monitor.extend(monitor_args(s, dir).to_args());
        children.push(spawn(exe, Role::Monitor, &monitor, dir)?);
        wait_ready("monitor", children, stop, || {
            truth.dynamic_config().number_of_subscribers() >= 1
        })?;
    }
    Ok(())
}

/// Sends the whole seek schedule to the servo before the plant starts.
fn send_schedule(s: &Scenario, seeks: &SeekPorts) -> Result<(), RunError> {
    seeks.update_connections().map_err(|e| {
        RunError::Setup(format!(
            "connecting to the servo's reference subscriber: {e}"
        ))
    })?;
    for r in seek_requests(s) {
        seeks
            .send(r)
            .map_err(|e| RunError::Setup(format!("sending the seek schedule: {e}")))?;
    }
    // The servo refreshes its reference connections every millisecond while no sample
    // flows; give it several before the first sample, so that the whole schedule is in
    // its queue when the plant starts.
    std::thread::sleep(Duration::from_millis(10));
    Ok(())
}

/// Starts the plant side: the plant-node, or with a `[bridge]` the board emulator
/// (unless a board address is given; waited for until it listens) and the bridge.
fn start_plant_side(
    s: &Scenario,
    dir: &Path,
    exe: &Path,
    children: &mut Vec<Running>,
) -> Result<(), RunError> {
    match super::bridge::of(s) {
        None => {
            let mut plant = vec!["run".to_string()];
            plant.extend(plant_args(s, dir).to_args());
            children.push(spawn(exe, Role::Plant, &plant, dir)?);
        }
        Some((b, at)) => {
            let board = match at {
                crate::bridge::Board::At(addr) => addr,
                crate::bridge::Board::Emulator => {
                    let args = super::bridge::board_args(s, b, dir)?;
                    children.push(spawn(exe, Role::Board, &args, dir)?);
                    let out = dir.join(format!("{}.out", Role::Board.as_str()));
                    super::bridge::wait_listening(&out, READY_TIMEOUT, || {
                        for c in children.iter_mut() {
                            if let Some(st) = c.child.poll() {
                                return Err(child_failed(c, st));
                            }
                        }
                        Ok(())
                    })?
                }
            };
            let args = super::bridge::bridge_args(s, b, board, dir);
            children.push(spawn(exe, Role::Bridge, &args, dir)?);
        }
    }
    Ok(())
}

/// In real time, the host watch of the plant side and the servo (and a line saying how
/// to step aside); none in simulated time.
fn host_watch(s: &Scenario, children: &[Running]) -> Option<HostWatch> {
    let realtime = s.file.clock == node_runtime::ClockMode::Realtime;
    let watch = realtime.then(|| {
        let pid = |role: Role| {
            children
                .iter()
                .find(|c| c.role == role)
                .map(|c| c.child.pid())
        };
        let expected = (s.file.samples as f64 * s.ts_s() / POLL.as_secs_f64()) as usize + 1000;
        let plant_side = pid(Role::Plant).or_else(|| pid(Role::Board));
        let servo = pid(Role::Servo).or_else(|| pid(Role::ExternalServo));
        HostWatch::new(plant_side, servo, expected)
    });
    if realtime {
        eprintln!("launch: watching the run {}", step_aside(s));
    }
    watch
}

/// What the watch knows of the children that ended.
struct Ends<'a> {
    s: &'a Scenario,
    dir: &'a Path,
    /// `[safety] servo_exit = "keep-running"`: a failed servo does not stop the run.
    keep_running: bool,
    /// The stop flag was seen (every child was sent SIGINT).
    interrupted: bool,
    /// When the plant (or the bridge) ended.
    plant_done_at: Option<Instant>,
    without: RanOnWithout,
}

impl Ends<'_> {
    /// Takes note of child `c`, which ended with `st`: `Ok(true)` when the others must
    /// be stopped (the bridge faulted the link), an error when its failure ends the run
    /// (with its exit code).
    fn note(&mut self, c: &Running, st: ExitStatus) -> Result<bool, RunError> {
        let failed = !st.success() && !self.interrupted;
        if failed && c.role == Role::Bridge && self.without.link.is_none() && link_faulted(self.dir)
        {
            let how = Ended::of(st).to_string();
            eprintln!(
                "launch: the bridge faulted the link ({how}); the board was asked for \
                 its safe state; the others are stopped, and the report covers the run \
                 up to the fault"
            );
            self.without.link = Some(how);
            return Ok(true);
        }
        if self.without.link.is_some() {
            // After a link fault the others were asked to stop: however they end.
        } else if failed && c.role == Role::Monitor {
            if self.without.monitor.is_none() {
                let how = Ended::of(st).to_string();
                eprintln!("launch: the monitor failed ({how}); the loop runs on without it");
                self.without.monitor = Some(how);
            }
        } else if failed && matches!(c.role, Role::Servo | Role::ExternalServo) && self.keep_running
        {
            if self.without.servo.is_none() {
                let how = Ended::of(st).to_string();
                eprintln!(
                    "launch: the servo failed ({how}); the plant runs on in its safe \
                     state (servo_exit = \"keep-running\"): a servo-node started on \
                     instance `{}` takes it over",
                    self.s.instance
                );
                self.without.servo = Some(how);
            }
        } else if failed {
            return Err(child_failed(c, st));
        } else if matches!(c.role, Role::Plant | Role::Bridge) && self.plant_done_at.is_none() {
            self.plant_done_at = Some(Instant::now());
        }
        Ok(false)
    }
}

/// Watches the children until all have ended. The plant ends a bounded run; the servo
/// answers its last sample and ends; the monitor ends when it has drained the plant's
/// last sample. The first failure that stops the run returns its error; the stop flag
/// sends every child SIGINT and ends in [`RunError::Interrupted`].
fn watch_children(
    s: &Scenario,
    dir: &Path,
    stop: &AtomicBool,
    children: &mut [Running],
    mut watch: Option<&mut HostWatch>,
) -> Result<RanOnWithout, RunError> {
    let mut ends = Ends {
        s,
        dir,
        keep_running: s.file.safety.servo_exit == plant_node::node::ServoLoss::KeepRunning,
        interrupted: false,
        plant_done_at: None,
        without: RanOnWithout::default(),
    };
    loop {
        if let Some(w) = watch.as_deref_mut() {
            w.sample();
        }
        if stop.load(Ordering::Relaxed) && !ends.interrupted {
            ends.interrupted = true;
            for c in children.iter() {
                c.child.signal(libc::SIGINT);
            }
        }
        let mut all_done = true;
        let mut stop_the_rest = false;
        for c in children.iter_mut() {
            match c.child.poll() {
                Some(st) => stop_the_rest |= ends.note(c, st)?,
                None => all_done = false,
            }
        }
        if stop_the_rest {
            // The board ends at the bridge's Disarm; the servo and the monitor are told.
            for c in children.iter().filter(|c| c.role != Role::Board) {
                c.child.signal(libc::SIGINT);
            }
        }
        if all_done {
            break;
        }
        if ends
            .plant_done_at
            .is_some_and(|t| t.elapsed() > Duration::from_secs(10))
        {
            return Err(RunError::Setup(
                "the plant ended but the servo or the monitor did not end within 10 s".into(),
            ));
        }
        std::thread::sleep(POLL);
    }
    if ends.interrupted {
        return Err(RunError::Interrupted);
    }
    Ok(ends.without)
}
