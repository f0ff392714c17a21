//! [`run`]: the servo's 40 kHz loop, glue between its [`ServoPorts`] and its [`ServoTask`].

use std::sync::atomic::{AtomicBool, Ordering};

use host_doctor::node_verdict;
use loop_ipc::services::create_node;
use loop_ipc::{ServoPorts, SERVO_ROLE};
use node_runtime::clock::monotonic_ns;
use node_runtime::stats::latency_histogram;
use node_runtime::summary::write_json_atomic;
use node_runtime::LatencyStats;
use wire::trace::{write_csv, TraceBuffer};
use wire::{PositionSample, ServoTelemetry, FLAG_LAST};

use super::summary::SafetyCounts;
use super::{
    EndedBy, NodeError, PlantLoss, RunArgs, ServoSummary, EVENT_WAIT_SLICE, IDLE_REFRESH,
    PLANT_GONE_AFTER, SEEK_QUEUE_CAPACITY,
};
use crate::task::ServoTask;

/// Runs the servo until the plant's last sample, the stop flag, or the plant's loss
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
    opts.validate()?;
    let cfg = opts.load_config()?;
    let mut task =
        ServoTask::new(&cfg, SEEK_QUEUE_CAPACITY).map_err(|source| NodeError::Controller {
            path: opts.controller_file.clone(),
            source,
        })?;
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
    let mut trace = opts
        .trace
        .trace
        .as_ref()
        .map(|_| TraceBuffer::<ServoTelemetry>::with_capacity(trace_rows));
    let mut wake_hist = latency_histogram();
    let mut compute_hist = latency_histogram();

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

    let start_ns = monotonic_ns();
    let peer_timeout_ns = opts.peer_timeout().as_nanos().min(u64::MAX as u128) as u64;
    let gone_after_ns = PLANT_GONE_AFTER.as_nanos() as u64;
    let plant_timeout_ns = opts.plant_timeout_ms.saturating_mul(1_000_000);
    // Set while a lost plant is waited for (`--plant-loss wait`).
    let mut lost = false;
    let mut plant_losses: u64 = 0;
    let mut loss: Option<LossReason> = None;
    let idle_refresh_ns = IDLE_REFRESH.as_nanos() as u64;

    let mut stale_ignored: u64 = 0;
    let mut first_received_ns: Option<u64> = None;
    let mut last_received_ns: u64 = 0;
    let mut last_gone_check_ns: u64 = 0;
    let mut last_refresh_ns: u64 = 0;
    let mut polls: u32 = 0;

    let ended_by = 'run: loop {
        // 1. Wait for a sample; answer the newest one waiting.
        let (sample, received_ns): (PositionSample, u64) = loop {
            let drained = match ports.newest_sample(|s| task.is_new_sample(s)) {
                Ok(r) => r,
                Err(e) => break 'run Err(e.into()),
            };
            stale_ignored += drained.stale;
            if let Some(s) = drained.newest {
                if let Some(p) = &drained.first_passed_over {
                    task.passed_over(p);
                }
                break (s, monotonic_ns());
            }
            if stop.load(Ordering::Relaxed) {
                break 'run Ok(EndedBy::Signal);
            }
            let check = if ports.listens() {
                if let Err(e) = ports.wait_sample_event(EVENT_WAIT_SLICE) {
                    break 'run Err(e.into());
                }
                true
            } else {
                opts.wait.pause();
                polls = polls.wrapping_add(1);
                polls % 64 == 0
            };
            if check {
                let now = monotonic_ns();
                let idle_since_ns = first_received_ns.map_or(start_ns, |_| last_received_ns);
                if now.saturating_sub(idle_since_ns) > idle_refresh_ns
                    && now.saturating_sub(last_refresh_ns) > idle_refresh_ns
                {
                    last_refresh_ns = now;
                    ports.refresh_reference();
                }
                if first_received_ns.is_none() {
                    if now.saturating_sub(start_ns) > peer_timeout_ns {
                        break 'run Err(NodeError::NoPlant {
                            instance: inst.to_string(),
                            timeout_s: opts.node.peer_timeout_s,
                        });
                    }
                } else if !lost {
                    let silent_ns = now.saturating_sub(last_received_ns);
                    let mut reason = None;
                    if silent_ns > gone_after_ns
                        && now.saturating_sub(last_gone_check_ns) > gone_after_ns
                    {
                        last_gone_check_ns = now;
                        if !ports.plant_present() {
                            reason = Some(LossReason::PublisherGone);
                        }
                    }
                    if reason.is_none() && silent_ns > plant_timeout_ns {
                        reason = Some(LossReason::Silent {
                            timeout_ms: opts.plant_timeout_ms,
                        });
                    }
                    if let Some(r) = reason {
                        plant_losses += 1;
                        match opts.plant_loss {
                            PlantLoss::Stop => {
                                loss = Some(r);
                                break 'run Ok(EndedBy::PlantGone);
                            }
                            PlantLoss::Wait => {
                                lost = true;
                                if !opts.node.quiet {
                                    eprintln!(
                                        "servo-node: plant-node on instance `{inst}` is lost ({r}); \
                                         waiting for a plant (--plant-loss wait)"
                                    );
                                }
                            }
                        }
                    }
                }
            }
        };
        last_received_ns = received_ns;
        if lost {
            // Once per loss, not per sample.
            lost = false;
            if !opts.node.quiet {
                eprintln!(
                    "servo-node: a plant publishes on instance `{inst}` again (seq {}, run id {:#x}); resynchronising",
                    sample.seq, sample.plant_run_id
                );
            }
        }

        // 2. Seek requests that arrived: into the task's queue.
        loop {
            match ports.receive_seek() {
                Ok(Some(r)) => task.request_seek(&r),
                Ok(None) => break,
                Err(e) => break 'run Err(e.into()),
            }
        }

        // 3. The task: timing check on the first sample, seeks due, coast, the law.
        let step = match task.on_sample(&sample, received_ns, monotonic_ns) {
            Ok(s) => s,
            Err(e) => break 'run Err(e.into()),
        };
        first_received_ns.get_or_insert(received_ns);

        // 4. Command first, then telemetry, then the records (nothing for a refused
        // sample the task leaves unanswered: the drive's watchdog takes over).
        if step.sends() {
            if let Err(e) = ports.send_command(step.command) {
                break 'run Err(e.into());
            }
            if let Err(e) = ports.send_telemetry(step.telemetry) {
                break 'run Err(e.into());
            }
            if let Some(tr) = trace.as_mut() {
                tr.push(step.telemetry);
            }
            wake_hist.saturating_record(received_ns.saturating_sub(sample.published_ns));
            compute_hist.saturating_record(step.telemetry.compute_ns);
        }

        // 5. The end?
        if sample.flags & FLAG_LAST != 0 {
            break 'run Ok(EndedBy::LastSample);
        }
        if stop.load(Ordering::Relaxed) {
            break 'run Ok(EndedBy::Signal);
        }
    };
    let end_ns = monotonic_ns();
    drop(ports);

    let ended_by = ended_by?;
    if ended_by == EndedBy::PlantGone && !opts.node.quiet {
        let why = loss.map_or(String::new(), |r| format!(" ({r})"));
        eprintln!("servo-node: plant-node on instance `{inst}` is gone; stopping{why}");
    }

    let c = task.counts();
    let summary = ServoSummary {
        instance: inst.to_string(),
        mode: task.mode(),
        wait: opts.wait,
        answered: c.answered,
        skipped: c.skipped,
        stale_ignored,
        seeks_applied: c.seeks_applied,
        seeks_rejected: c.seeks_rejected,
        seeks_pending: task.seeks_pending() as u64,
        first_seq: c.first_seq,
        last_seq: c.last_seq,
        ended_by,
        trace_dropped: trace.as_ref().map_or(0, |t| t.dropped()),
        wall_s: first_received_ns.map_or(0.0, |f| end_ns.saturating_sub(f) as f64 * 1e-9),
        wake_latency_ns: LatencyStats::of(&wake_hist),
        compute_ns: LatencyStats::of(&compute_hist),
        rt,
        safety: SafetyCounts::of(&c, plant_losses),
        doctor,
    };

    let trace_result = match (&opts.trace.trace, &trace) {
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

/// Why the plant was declared lost.
#[derive(Debug, Clone, Copy)]
enum LossReason {
    /// No sample for [`PLANT_GONE_AFTER`], and no plant publishes samples any more.
    PublisherGone,
    /// No sample for `--plant-timeout-ms`, its publisher still there.
    Silent { timeout_ms: u64 },
}

impl core::fmt::Display for LossReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LossReason::PublisherGone => f.write_str("no plant publishes samples any more"),
            LossReason::Silent { timeout_ms } => write!(
                f,
                "no sample for {timeout_ms} ms (--plant-timeout-ms) though its publisher is still \
                 there: hung, stopped, or killed and not yet reaped"
            ),
        }
    }
}
