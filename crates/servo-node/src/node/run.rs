//! [`run`]: the servo's 40 kHz loop, glue between its [`ServoPorts`] and its [`ServoTask`].
//!
//! [`run`] is three steps: [`set_up`] (everything the loop touches, then readiness),
//! [`Servo::serve`] (the loop: [`Servo::next_sample`] waits, [`Servo::answer`] is one
//! period) and [`Servo::finish`] (the summary, the trace and the summary file). Whether
//! the plant is alive is [`PlantLiveness`]'s to say; the loop asks it.

use std::sync::atomic::{AtomicBool, Ordering};

use hdrhistogram::Histogram;
use host_doctor::{node_verdict, DoctorVerdict};
use loop_ipc::services::create_node;
use loop_ipc::{ServoPorts, SERVO_ROLE};
use node_runtime::clock::monotonic_ns;
use node_runtime::stats::latency_histogram;
use node_runtime::summary::write_json_atomic;
use node_runtime::{LatencyStats, RtReport};
use wire::trace::{write_csv, TraceBuffer};
use wire::{PositionSample, ServoTelemetry};

use super::summary::SafetyCounts;
use super::{
    EndedBy, NodeError, RunArgs, ServoSummary, EVENT_WAIT_SLICE, IDLE_REFRESH, PLANT_GONE_AFTER,
    SEEK_QUEUE_CAPACITY,
};
use crate::law::{BuiltinLaw, ControlLaw};
use crate::liveness::{Idle, LivenessLimits, PlantLiveness};
use crate::task::ServoTask;
use crate::{ControllerConfig, ControllerConfigError};

/// Runs the servo (the built-in law of the controller file's `mode`: the paper's
/// controller or the decoupled law) until the plant's last sample, the stop flag, or the plant's loss
/// (with `--plant-loss stop`); then writes the trace and the summary, and returns it
/// (the command line prints its [`ServoSummary::line`] unless `--quiet`).
///
/// The plant is lost when no sample came for `--plant-timeout-ms` (a plant killed with
/// SIGKILL and not yet reaped, hung or stopped still holds its publisher), or, sooner,
/// when no sample came for [`PLANT_GONE_AFTER`] and the sample service has no publisher
/// any more (a plant that ended without a last sample). With `--plant-loss wait` the
/// servo says so once on stderr and keeps waiting; the next plant's first sample (another
/// run id, or a seq going back) resynchronises the task to it.
///
/// Before the `Command` publisher exists (readiness), everything the loop touches is
/// allocated and touched (the task's seek queue, histograms, the trace buffer) and the
/// real-time knobs are applied. One period then is: drain the sample subscriber for the
/// newest sample, drain the reference subscriber into the task, [`ServoTask::on_sample`],
/// send the command and notify, send the telemetry, record. It takes no lock of ours,
/// prints nothing and makes no system call but the transport's and the clock's
/// (`clock_gettime` goes through the vDSO). Allocation: see the module documentation.
pub fn run(opts: &RunArgs, stop: &AtomicBool) -> Result<ServoSummary, NodeError> {
    run_with(opts, stop, BuiltinLaw::new)
}

/// [`run`] with a control law of your own: the same node (ports, pacing, real-time
/// knobs, liveness, trace, summary) around the law `make_law` builds from the controller
/// file (`--controller`, parsed and validated as for the paper's law: its `timing`,
/// `edge` and `write_gate` are the task's, its `[user_law]` table is the law's own).
/// An error of `make_law` is the controller file's (exit 2).
pub fn run_with<L, F>(
    opts: &RunArgs,
    stop: &AtomicBool,
    make_law: F,
) -> Result<ServoSummary, NodeError>
where
    L: ControlLaw,
    F: FnOnce(&ControllerConfig) -> Result<L, ControllerConfigError>,
{
    let (ports, mut servo) = set_up(opts, stop, make_law)?;
    let ended_by = servo.serve(&ports);
    let end_ns = monotonic_ns();
    drop(ports);
    let ended_by = ended_by?;
    servo.finish(ended_by, end_ns)
}

/// A running servo's state, but its ports (dropped as soon as the loop ends, before the
/// files are written).
struct Servo<'a, L: ControlLaw> {
    opts: &'a RunArgs,
    stop: &'a AtomicBool,
    task: ServoTask<L>,
    trace: Option<TraceBuffer<ServoTelemetry>>,
    wake_hist: Histogram<u64>,
    compute_hist: Histogram<u64>,
    rt: RtReport,
    doctor: DoctorVerdict,
    liveness: PlantLiveness,
    stale_ignored: u64,
    last_refresh_ns: u64,
    polls: u32,
}

/// How waiting for a sample ended.
enum Next {
    /// A sample to answer, and when it was received, ns.
    Sample(PositionSample, u64),
    /// The run ends without one.
    End(EndedBy),
}

/// Everything the loop touches, allocated and touched; the real-time knobs; the doctor's
/// verdict; then readiness (the `Command` publisher), last.
fn set_up<'a, L, F>(
    opts: &'a RunArgs,
    stop: &'a AtomicBool,
    make_law: F,
) -> Result<(ServoPorts, Servo<'a, L>), NodeError>
where
    L: ControlLaw,
    F: FnOnce(&ControllerConfig) -> Result<L, ControllerConfigError>,
{
    opts.validate()?;
    let cfg = opts.load_config()?;
    let law = make_law(&cfg).map_err(|source| NodeError::Controller {
        controller: opts.controller.clone(),
        source,
    })?;
    let mut task = ServoTask::with_law(law, &cfg, SEEK_QUEUE_CAPACITY);
    task.set_release_retract(opts.release_retract);
    let inst = &opts.node.instance;
    // One live servo per instance; a dead one's resources are removed, never a block.
    if let Some(msg) = loop_ipc::guard::claim_role(SERVO_ROLE, inst)?.message(inst) {
        eprintln!("servo-node: {msg}");
    }
    let node = create_node(SERVO_ROLE, inst)?;
    let mut ports = ServoPorts::open(node, inst, opts.wait == node_runtime::WaitMode::Event)?;

    // Everything the loop touches, allocated and touched now.
    let trace_rows = opts.trace.rows(None)?;
    let trace = opts
        .trace
        .trace
        .as_ref()
        .map(|_| TraceBuffer::<ServoTelemetry>::with_capacity(trace_rows));
    let wake_hist = latency_histogram();
    let compute_hist = latency_histogram();

    // The real-time knobs once everything is mapped and allocated: mlockall then locks
    // it all now (or is refused, harmlessly), instead of failing a later allocation.
    let rt = node_runtime::rt::apply(&opts.rt);
    rt.warn("servo-node");
    let doctor = match opts.doctor_verdict_of_file()? {
        Some(v) => v,
        None => {
            // No launcher's doctor: the static checks, and a loud line if they block.
            let v = node_verdict("--doctor", None)?;
            v.warn("servo-node");
            v
        }
    };

    // LAST: its existence tells the plant and the launcher that the servo is ready.
    ports.become_ready()?;

    let limits = LivenessLimits {
        first_sample_within_ns: opts.peer_timeout().as_nanos().min(u64::MAX as u128) as u64,
        gone_check_after_ns: PLANT_GONE_AFTER.as_nanos() as u64,
        plant_timeout_ms: opts.plant_timeout_ms,
        on_loss: opts.plant_loss,
    };
    let servo = Servo {
        opts,
        stop,
        task,
        trace,
        wake_hist,
        compute_hist,
        rt,
        doctor,
        liveness: PlantLiveness::new(limits, monotonic_ns()),
        stale_ignored: 0,
        last_refresh_ns: 0,
        polls: 0,
    };
    Ok((ports, servo))
}

impl<L: ControlLaw> Servo<'_, L> {
    /// The loop: until the last sample, the stop flag, the plant's loss (`stop`) or an
    /// error.
    fn serve(&mut self, ports: &ServoPorts) -> Result<EndedBy, NodeError> {
        loop {
            let (sample, received_ns) = match self.next_sample(ports)? {
                Next::Sample(s, received_ns) => (s, received_ns),
                Next::End(e) => return Ok(e),
            };
            if let Some(e) = self.answer(ports, &sample, received_ns)? {
                return Ok(e);
            }
        }
    }

    /// Waits for a sample and returns the newest one waiting; or the end, when the stop
    /// flag is set or the plant is gone while none comes.
    fn next_sample(&mut self, ports: &ServoPorts) -> Result<Next, NodeError> {
        loop {
            let task = &mut self.task;
            let drained = ports.newest_sample(|s| task.is_new_sample(s))?;
            self.stale_ignored += drained.stale;
            if let Some(s) = drained.newest {
                if let Some(p) = &drained.first_passed_over {
                    self.task.passed_over(p);
                }
                return Ok(Next::Sample(s, monotonic_ns()));
            }
            if self.stop.load(Ordering::Relaxed) {
                return Ok(Next::End(EndedBy::Signal));
            }
            let check = if ports.listens() {
                ports.wait_sample_event(EVENT_WAIT_SLICE)?;
                true
            } else {
                self.opts.wait.pause();
                self.polls = self.polls.wrapping_add(1);
                self.polls.is_multiple_of(64)
            };
            if check {
                if let Some(e) = self.on_idle(ports, monotonic_ns())? {
                    return Ok(Next::End(e));
                }
            }
        }
    }

    /// No sample at `now_ns`: refresh the reference subscriber's connections now and
    /// then, and ask [`PlantLiveness`] whether the plant is still there.
    fn on_idle(&mut self, ports: &ServoPorts, now_ns: u64) -> Result<Option<EndedBy>, NodeError> {
        let idle_refresh_ns = IDLE_REFRESH.as_nanos() as u64;
        if now_ns.saturating_sub(self.liveness.idle_since_ns()) > idle_refresh_ns
            && now_ns.saturating_sub(self.last_refresh_ns) > idle_refresh_ns
        {
            self.last_refresh_ns = now_ns;
            ports.refresh_reference();
        }
        let opts = self.opts;
        match self.liveness.on_idle(now_ns, || ports.plant_present()) {
            Idle::Wait => Ok(None),
            Idle::NoPlant => Err(NodeError::NoPlant {
                instance: opts.node.instance.to_string(),
                timeout_s: opts.node.peer_timeout_s,
            }),
            Idle::Gone(_) => Ok(Some(EndedBy::PlantGone)),
            Idle::Lost(r) => {
                if !opts.node.quiet {
                    eprintln!(
                        "servo-node: plant-node on instance `{}` is lost ({r}); \
                         waiting for a plant (--plant-loss wait)",
                        opts.node.instance
                    );
                }
                Ok(None)
            }
        }
    }

    /// One period: the seek requests that arrived, the task, the command, the telemetry,
    /// the records; then whether the run ends.
    fn answer(
        &mut self,
        ports: &ServoPorts,
        sample: &PositionSample,
        received_ns: u64,
    ) -> Result<Option<EndedBy>, NodeError> {
        let arrival = self.liveness.on_sample(received_ns, sample.flags);
        if arrival.resumed && !self.opts.node.quiet {
            // Once per loss, not per sample.
            eprintln!(
                "servo-node: a plant publishes on instance `{}` again (seq {}, run id {:#x}); resynchronising",
                self.opts.node.instance, sample.seq, sample.plant_run_id
            );
        }

        // Seek requests that arrived: into the task's queue.
        while let Some(r) = ports.receive_seek()? {
            self.task.request_seek(&r);
        }

        // The task: timing check on the first sample, seeks due, coast, the law.
        let step = self.task.on_sample(sample, received_ns, monotonic_ns)?;

        // Command first, then telemetry, then the records (nothing for a refused
        // sample the task leaves unanswered: the drive's watchdog takes over).
        if step.sends() {
            ports.send_command(step.command)?;
            ports.send_telemetry(step.telemetry)?;
            if let Some(tr) = self.trace.as_mut() {
                tr.push(step.telemetry);
            }
            self.wake_hist
                .saturating_record(received_ns.saturating_sub(sample.published_ns));
            self.compute_hist
                .saturating_record(step.telemetry.compute_ns);
        }

        // The end?
        if arrival.last {
            return Ok(Some(EndedBy::LastSample));
        }
        if self.stop.load(Ordering::Relaxed) {
            return Ok(Some(EndedBy::Signal));
        }
        Ok(None)
    }

    /// After the loop (its ports gone): says why a lost plant ended the run, writes the
    /// trace and the summary, and returns the summary.
    fn finish(self, ended_by: EndedBy, end_ns: u64) -> Result<ServoSummary, NodeError> {
        let opts = self.opts;
        let inst = &opts.node.instance;
        if ended_by == EndedBy::PlantGone && !opts.node.quiet {
            let why = self
                .liveness
                .last_loss()
                .map_or(String::new(), |r| format!(" ({r})"));
            eprintln!("servo-node: plant-node on instance `{inst}` is gone; stopping{why}");
        }

        let c = self.task.counts();
        let summary = ServoSummary {
            instance: inst.to_string(),
            mode: wire::mode_name(self.task.wire_mode())
                .unwrap_or("other")
                .to_owned(),
            wait: opts.wait,
            answered: c.answered,
            skipped: c.skipped,
            stale_ignored: self.stale_ignored,
            seeks_applied: c.seeks_applied,
            seeks_rejected: c.seeks_rejected,
            seeks_pending: self.task.seeks_pending() as u64,
            first_seq: c.first_seq,
            last_seq: c.last_seq,
            ended_by,
            trace_dropped: self.trace.as_ref().map_or(0, |t| t.dropped()),
            wall_s: self
                .liveness
                .first_received_ns()
                .map_or(0.0, |f| end_ns.saturating_sub(f) as f64 * 1e-9),
            wake_latency_ns: LatencyStats::of(&self.wake_hist),
            compute_ns: LatencyStats::of(&self.compute_hist),
            rt: self.rt,
            safety: SafetyCounts::of(&c, self.liveness.losses()),
            doctor: self.doctor,
        };

        let trace_result = match (&opts.trace.trace, &self.trace) {
            (Some(path), Some(t)) => write_csv(path, t.rows()).map_err(|e| NodeError::Output {
                what: "trace",
                path: path.clone(),
                reason: e.to_string(),
            }),
            _ => Ok(()),
        };
        let summary_result = match &opts.summary {
            Some(path) => write_json_atomic(path, &summary).map_err(|e| NodeError::Output {
                what: "summary",
                path: path.clone(),
                reason: e.to_string(),
            }),
            None => Ok(()),
        };
        trace_result?;
        summary_result?;
        Ok(summary)
    }
}
