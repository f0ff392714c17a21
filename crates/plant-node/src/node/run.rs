//! [`run`]: the plant's ticks, glue between its [`PlantPorts`], the shared [`TickPacer`] and
//! its [`PlantTask`].

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use hdrhistogram::Histogram;
use host_doctor::{node_verdict, DoctorVerdict};
use loop_ipc::services::create_node;
use loop_ipc::{PlantPorts, PLANT_ROLE};
use node_runtime::clock::monotonic_ns;
use node_runtime::stats::latency_histogram;
use node_runtime::summary::write_json_atomic;
use node_runtime::{ClockMode, LatencyStats, RtReport, TickPacer, WaitMode};
use wire::trace::TraceBuffer;
use wire::{PlantTruth, SafeStateCode, SAFE_NONE};

use super::args::Plan;
use super::ServoLoss;
use super::{NodeError, Outcome, PlantSummary, RunArgs};
use crate::task::{PlantTask, TickStamps};
use crate::Drive;

/// Realtime: the first deadline is this long after the start, ns (it lives in
/// `node_runtime::pacer`, beside the timer floor that starts as the plant does).
pub use node_runtime::pacer::START_DELAY_NS;
/// Lockstep: how often a plant waiting for a command checks that the servo still exists
/// and that no stop was asked, ns.
pub const CHECK_INTERVAL_NS: u64 = 2_000_000;

/// Realtime, while the drive is in a safe state: how often the command subscriber
/// reconnects, so that a servo started again (a new command publisher) is heard, ticks
/// (40: 1 ms at 40 kHz). iceoryx2 connects a subscriber to a new publisher only when told
/// to; this is the plant's only call to `update_connections` after the start, and it
/// runs only when no servo is answering.
pub const RECONNECT_EVERY_TICKS: u64 = 40;

/// What the wait for command k found.
enum Got {
    /// Command k came: the task holds it, with when the plant had it.
    Command,
    /// Realtime: not there by t_k + Td.
    Miss,
    /// Lockstep: no command within the peer timeout.
    TimedOut,
    /// Lockstep: the servo's command publisher is gone and command k never came.
    Vanished,
    /// Lockstep: the stop flag was raised while waiting.
    Stopped,
}

/// Reads every command waiting until the one for the tick in progress is found (`true`:
/// the task keeps it, stamped with its arrival); the task counts and drops the others.
#[inline]
fn drain(ports: &PlantPorts, task: &mut PlantTask) -> Result<bool, NodeError> {
    while let Some(c) = ports.receive_command()? {
        if task.offer(&c, monotonic_ns()) {
            return Ok(true);
        }
    }
    Ok(false)
}

/// Runs the plant until the bounded run ends, `stop` is raised (SIGINT/SIGTERM), or the
/// servo fails; writes the trace and the summary if asked; returns the summary.
///
/// Before the first tick: validate (and load the drive), apply the real-time knobs (a
/// refusal is said on stderr and recorded in the summary), create the node
/// `plant.{instance}` and the ports, wait for a ready servo (`Command` has a publisher),
/// connect, allocate and touch the histograms and the trace. After the last tick the
/// ports and the node are dropped (iceoryx2 removes the services with their last user)
/// before the files are written.
///
/// Errors: bad knobs (exit 2), no servo within the peer timeout, a lockstep servo that
/// stops answering, a servo that vanishes (3; the trace and summary of the ticks that ran
/// are still written, and the error carries the summary), a contract mismatch (4), a
/// transport or file failure (1).
pub fn run(opts: &RunArgs, stop: &AtomicBool) -> Result<PlantSummary, NodeError> {
    let plan = opts.plan()?;
    let mut task = plant_task(opts, &plan)?;
    let rt = node_runtime::rt::apply(&opts.rt);
    rt.warn("plant-node");
    let doctor = doctor(&plan)?;

    // One live plant per instance; a dead one's resources are removed, never a block.
    if let Some(msg) =
        loop_ipc::guard::claim_role(PLANT_ROLE, &opts.node.instance)?.message(&opts.node.instance)
    {
        eprintln!("plant-node: {msg}");
    }
    let node = create_node(PLANT_ROLE, &opts.node.instance)?;
    let ports = PlantPorts::open(&node, &opts.node.instance, opts.wait == WaitMode::Event)?;

    let mut summary = initial_summary(opts, &plan, &task, rt, doctor);
    if !wait_for_servo(opts, &plan, &ports, stop)? {
        // Stopped before the first tick: an empty trace and a summary of 0 ticks.
        summary.stopped_by_signal = true;
        drop(ports);
        drop(node);
        write_trace(opts, &[])?;
        write_summary(opts, &summary)?;
        return Ok(summary);
    }
    ports.update_connections()?;

    let mut round_trip = latency_histogram();
    let mut lateness = latency_histogram();
    let mut trace = TraceBuffer::<PlantTruth>::with_capacity(plan.trace_capacity);

    let started_ns = monotonic_ns();
    let mut rec = Records {
        round_trip: &mut round_trip,
        lateness: &mut lateness,
        trace: opts.trace.trace.is_some().then_some(&mut trace),
    };
    let mut loss = ServoLossCounts::default();
    let (outcome, end_seq) =
        TickLoop::new(opts, &plan, &ports, stop).run(&mut task, &mut rec, &mut loss)?;
    let wall_s = (monotonic_ns() - started_ns) as f64 * 1e-9;

    drop(ports);
    drop(node);

    take_counts(&mut summary, &task, &loss);
    summary.outcome = outcome;
    summary.stopped_by_signal = outcome == Outcome::StoppedBySignal;
    summary.trace_rows = trace.rows().len() as u64;
    summary.trace_dropped = trace.dropped();
    summary.wall_s = wall_s;
    summary.round_trip_ns = LatencyStats::of(&round_trip);
    summary.lateness_ns = LatencyStats::of(&lateness);
    debug_assert_eq!(summary.ticks, summary.answered + summary.missed);

    write_trace(opts, trace.rows())?;
    write_summary(opts, &summary)?;
    ending(opts, outcome, end_seq, summary)
}

/// The drive of `--drive` (seeded, its disturbances from `--disturbances-from-sample`)
/// in the task that ticks it.
fn plant_task(opts: &RunArgs, plan: &Plan) -> Result<PlantTask, NodeError> {
    let mut drive = Drive::new(&plan.drive, opts.seed).map_err(|source| NodeError::Drive {
        path: opts.drive.clone(),
        source,
    })?;
    drive.set_disturbances_from(opts.disturbances_from_sample);
    Ok(PlantTask::new(drive, opts.clock == ClockMode::Lockstep))
}
/// The `--doctor` file's verdict, or without one the static checks' (a loud line if they
/// block).
fn doctor(plan: &Plan) -> Result<DoctorVerdict, NodeError> {
    Ok(match &plan.doctor {
        Some(v) => v.clone(),
        None => {
            // No launcher's doctor: the static checks, and a loud line if they block.
            let v = node_verdict("--doctor", None)?;
            v.warn("plant-node");
            v
        }
    })
}

/// The summary before the first tick: the run's settings, 0 ticks, and "stopped by
/// signal" until the tick loop says how it ended.
fn initial_summary(
    opts: &RunArgs,
    plan: &Plan,
    task: &PlantTask,
    rt: RtReport,
    doctor: DoctorVerdict,
) -> PlantSummary {
    PlantSummary {
        instance: opts.node.instance.to_string(),
        clock: opts.clock,
        wait: opts.wait,
        ts_s: plan.timing.ts_s(),
        td_s: plan.timing.td_s(),
        seed: opts.seed,
        samples_requested: plan.samples,
        ticks: 0,
        answered: 0,
        missed: 0,
        late_commands: 0,
        rejected_commands: 0,
        unexpected_commands: 0,
        stopped_by_signal: false,
        outcome: Outcome::StoppedBySignal,
        trace_rows: 0,
        trace_dropped: 0,
        wall_s: 0.0,
        spin_margin_us: opts.spin_margin_us,
        yield_margin_us: opts.yield_margin_us,
        round_trip_ns: LatencyStats::default(),
        lateness_ns: LatencyStats::default(),
        safe_output: task.drive().protection().safe_output,
        trip_after_misses: task.drive().protection().trip_after_misses,
        servo_loss: opts.servo_loss,
        latched_commands: 0,
        watchdog_trips: 0,
        crash_stops: 0,
        final_safe_state: SafeStateCode(SAFE_NONE),
        events: Vec::new(),
        events_dropped: 0,
        servo_losses: 0,
        servo_takeovers: 0,
        rt,
        doctor,
    }
}

/// Waits for a ready servo (`Command` has a publisher), looking every millisecond:
/// `true` when it is there, `false` when `stop` was raised first; no servo within the
/// peer timeout is an error.
fn wait_for_servo(
    opts: &RunArgs,
    plan: &Plan,
    ports: &PlantPorts,
    stop: &AtomicBool,
) -> Result<bool, NodeError> {
    let give_up = monotonic_ns().saturating_add(plan.peer_timeout_ns);
    loop {
        if ports.servo_present() {
            return Ok(true);
        }
        if stop.load(Ordering::Relaxed) {
            return Ok(false);
        }
        if monotonic_ns() >= give_up {
            return Err(NodeError::NoServo {
                instance: opts.node.instance.to_string(),
                timeout_s: opts.node.peer_timeout_s,
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Copies the task's counts, its safe state and events, and the servo departures into
/// `summary`.
fn take_counts(summary: &mut PlantSummary, task: &PlantTask, loss: &ServoLossCounts) {
    let c = task.counts();
    summary.ticks = c.ticks;
    summary.answered = c.answered;
    summary.missed = c.missed;
    summary.late_commands = c.late;
    summary.rejected_commands = c.rejected;
    summary.unexpected_commands = c.unexpected;
    summary.latched_commands = c.latched;
    summary.watchdog_trips = c.watchdog_trips;
    summary.crash_stops = c.crash_stops;
    summary.final_safe_state = SafeStateCode(task.safe_state());
    summary.events = task.events().to_vec();
    summary.events_dropped = c.events_dropped;
    summary.servo_losses = loss.servo_losses;
    summary.servo_takeovers = loss.servo_takeovers;
}

/// The run's result for how it ended (`end_seq`: the sample a failure ended at): the
/// summary, or the servo's failure carrying it.
fn ending(
    opts: &RunArgs,
    outcome: Outcome,
    end_seq: u64,
    summary: PlantSummary,
) -> Result<PlantSummary, NodeError> {
    let instance = opts.node.instance.to_string();
    match outcome {
        Outcome::Completed | Outcome::StoppedBySignal => Ok(summary),
        Outcome::ServoStoppedAnswering => Err(NodeError::ServoStoppedAnswering {
            instance,
            seq: end_seq,
            timeout_s: opts.node.peer_timeout_s,
            summary: Box::new(summary),
        }),
        Outcome::ServoVanished => Err(NodeError::ServoVanished {
            instance,
            seq: end_seq,
            summary: Box::new(summary),
        }),
    }
}

fn write_trace(opts: &RunArgs, rows: &[PlantTruth]) -> Result<(), NodeError> {
    let Some(path) = &opts.trace.trace else {
        return Ok(());
    };
    wire::trace::write_csv(path, rows).map_err(|e| NodeError::Output {
        path: path.clone(),
        reason: e.to_string(),
    })
}

fn write_summary(opts: &RunArgs, summary: &PlantSummary) -> Result<(), NodeError> {
    let Some(path) = &opts.summary else {
        return Ok(());
    };
    write_json_atomic(path, summary).map_err(|e| NodeError::Output {
        path: path.clone(),
        reason: e.to_string(),
    })
}

/// Servo departures and take-overs (realtime).
#[derive(Debug, Default)]
struct ServoLossCounts {
    servo_losses: u64,
    servo_takeovers: u64,
    /// A miss found the servo gone (and not because we are stopping), and no tick has
    /// been answered since.
    servo_gone: bool,
}

impl ServoLossCounts {
    /// A miss found the servo gone: one departure, counted once until a tick is answered.
    #[inline]
    fn lost(&mut self) {
        if !self.servo_gone {
            self.servo_gone = true;
            self.servo_losses += 1;
        }
    }

    /// A tick was answered: a servo that was gone has been taken over.
    #[inline]
    fn answered(&mut self) {
        if self.servo_gone {
            self.servo_gone = false;
            self.servo_takeovers += 1;
        }
    }
}

/// Where each tick is recorded (allocated and touched before the first tick).
struct Records<'a> {
    round_trip: &'a mut Histogram<u64>,
    lateness: &'a mut Histogram<u64>,
    trace: Option<&'a mut TraceBuffer<PlantTruth>>,
}

/// What every tick reads: the options, the plan, the ports and the stop flag, with the
/// choices they make.
struct TickLoop<'a> {
    opts: &'a RunArgs,
    plan: &'a Plan,
    ports: &'a PlantPorts,
    stop: &'a AtomicBool,
    lockstep: bool,
    /// `--servo-loss keep-running`.
    keep_running: bool,
    /// `--wait event`.
    event: bool,
    td_ns: u64,
}

impl<'a> TickLoop<'a> {
    fn new(opts: &'a RunArgs, plan: &'a Plan, ports: &'a PlantPorts, stop: &'a AtomicBool) -> Self {
        Self {
            opts,
            plan,
            ports,
            stop,
            lockstep: opts.clock == ClockMode::Lockstep,
            keep_running: opts.servo_loss == ServoLoss::KeepRunning,
            event: opts.wait == WaitMode::Event,
            td_ns: u64::from(plan.timing.td_ns),
        }
    }

    /// The ticks. Returns how the run ended and, for a failure, the sample it ended at.
    ///
    /// One tick: wait for it (realtime: the shared [`TickPacer`], which never sleeps on a
    /// target already past; lockstep: at once), [`PlantTask::begin_tick`], publish the
    /// sample, wait for command k (realtime: until Td after the sample's send; lockstep:
    /// up to the peer timeout), [`PlantTask::end_tick`], publish the truth, record. No
    /// lock of ours, no print, no system call but the transport's, the clock's and the
    /// pacer's one `clock_nanosleep`; no allocation of ours (iceoryx2 allocates inside
    /// each loan: see the module documentation). The steps it calls are `#[inline]`.
    fn run(
        &self,
        task: &mut PlantTask,
        rec: &mut Records<'_>,
        loss: &mut ServoLossCounts,
    ) -> Result<(Outcome, u64), NodeError> {
        let (plan, ports) = (self.plan, self.ports);
        let mut pacer = TickPacer::starting_in(
            u64::from(plan.timing.ts_ns),
            plan.spin_margin_ns,
            START_DELAY_NS,
        )
        .yielding(plan.yield_margin_ns);
        loop {
            let k = task.tick();
            // 1. Wake at the deadline.
            let (deadline_ns, wake_ns) = if self.lockstep {
                let now = monotonic_ns();
                (now, now)
            } else {
                let t = pacer.wait(k);
                (t.deadline_ns, t.wake_ns)
            };

            // 2. Sample and publish.
            let last = plan.samples == Some(k + 1);
            let mut sample = task.begin_tick(last);
            if plan.inject_nonfinite_at == Some(k) {
                sample.y_meas_um = f64::NAN;
            }
            let (published_ns, sent_ns) = ports.publish_sample(sample)?;

            // 3. Wait for command k.
            let got = if self.lockstep {
                self.wait_lockstep(task)?
            } else {
                // The servo gets Td from the moment sample k was sent (visible to it):
                // when the plant itself woke late, or was preempted between its wake-up
                // and the send (its lateness is recorded apart), the servo is not charged
                // with the plant's delay, and a stall of the emulator does not turn into
                // misses that the servo could not have avoided. Normally the send is a
                // fraction of a µs after the deadline.
                self.wait_realtime(task, deadline_ns.max(sent_ns) + self.td_ns, last, loss)?
            };
            // Lockstep: a wait that ended without command k leaves tick k uncompleted.
            match got {
                Got::Stopped => return Ok((Outcome::StoppedBySignal, k)),
                Got::TimedOut => return Ok((Outcome::ServoStoppedAnswering, k)),
                Got::Vanished => return Ok((Outcome::ServoVanished, k)),
                // Command k is in the task (offered, with its arrival), or it missed.
                Got::Command | Got::Miss => {}
            }

            // 4. Apply or hold; publish the truth; record.
            let truth = task.end_tick(TickStamps {
                deadline_ns,
                wake_ns,
                published_ns,
            });
            ports.publish_truth(truth)?;
            self.record(k, truth, rec, loss)?;
            // A servo that is gone (and not because we are stopping) ends the run once
            // the drive has taken its safe state (at most M ticks after its last
            // command), so that the trace shows what the drive did; unless the plant
            // keeps running.
            if loss.servo_gone && !self.keep_running && truth.safe_state != SAFE_NONE {
                return Ok((Outcome::ServoVanished, k));
            }
            if last {
                return Ok((Outcome::Completed, k + 1));
            }
            if self.stop.load(Ordering::Relaxed) {
                return Ok((Outcome::StoppedBySignal, k + 1));
            }
        }
    }

    /// Lockstep: waits for command k up to the peer timeout, checking every
    /// [`CHECK_INTERVAL_NS`] for a stop and for the servo.
    #[inline]
    fn wait_lockstep(&self, task: &mut PlantTask) -> Result<Got, NodeError> {
        let ports = self.ports;
        let give_up = monotonic_ns().saturating_add(self.plan.peer_timeout_ns);
        let mut next_check = monotonic_ns() + CHECK_INTERVAL_NS;
        loop {
            if drain(ports, task)? {
                return Ok(Got::Command);
            }
            let now = monotonic_ns();
            if now >= next_check {
                next_check = now + CHECK_INTERVAL_NS;
                if self.stop.load(Ordering::Relaxed) {
                    return Ok(Got::Stopped);
                }
                if !ports.servo_present() {
                    // Its last commands stay readable after it went: look once more.
                    return Ok(match drain(ports, task)? {
                        true => Got::Command,
                        false => Got::Vanished,
                    });
                }
                if now >= give_up {
                    return Ok(Got::TimedOut);
                }
            }
            if self.event {
                ports.wait_command_event(Duration::from_nanos(next_check.saturating_sub(now)))?;
            } else {
                self.opts.wait.pause();
            }
        }
    }

    /// Realtime: waits for command k until `command_deadline` (monotonic ns); a miss
    /// that finds the servo gone counts a departure in `loss`, except at the `last`
    /// sample: a servo that has read `FLAG_LAST` ends, as the contract tells it to, and
    /// on a loaded host its ports can be gone before this deadline whether it answered
    /// in time or not (the miss is counted; the run is complete, not "servo vanished").
    #[inline]
    fn wait_realtime(
        &self,
        task: &mut PlantTask,
        command_deadline: u64,
        last: bool,
        loss: &mut ServoLossCounts,
    ) -> Result<Got, NodeError> {
        let ports = self.ports;
        loop {
            let now = monotonic_ns();
            if drain(ports, task)? {
                return Ok(Got::Command);
            }
            if now >= command_deadline {
                // A miss; a servo that is gone (and not because we are stopping)
                // ends the run after this tick, unless the plant keeps running.
                if !last && !ports.servo_present() && !self.stop.load(Ordering::Relaxed) {
                    loss.lost();
                }
                return Ok(Got::Miss);
            }
            if self.event {
                ports.wait_command_event(Duration::from_nanos(command_deadline - now))?;
            } else {
                self.opts.wait.pause();
            }
        }
    }

    /// After tick k's truth went out: a take-over of a servo that was gone, a
    /// reconnection while no servo answers, and the tick's trace row and histograms.
    #[inline]
    fn record(
        &self,
        k: u64,
        truth: PlantTruth,
        rec: &mut Records<'_>,
        loss: &mut ServoLossCounts,
    ) -> Result<(), NodeError> {
        if truth.miss == 0 {
            loss.answered();
        }
        if self.keep_running
            && truth.safe_state != SAFE_NONE
            && k.is_multiple_of(RECONNECT_EVERY_TICKS)
        {
            // No servo answers: hear a new one (a servo killed with SIGKILL leaves its
            // publisher registered until it is cleaned, so this does not wait for
            // `servo_present` to go false).
            self.ports.update_connections()?;
        }
        if let Some(t) = rec.trace.as_mut() {
            t.push(truth);
        }
        rec.lateness
            .saturating_record(truth.lateness_ns.max(0) as u64);
        if truth.miss == 0 {
            rec.round_trip.saturating_record(truth.round_trip_ns);
        }
        Ok(())
    }
}
