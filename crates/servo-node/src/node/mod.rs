//! The controller as a 40 kHz iceoryx2 node: [`run`] answers every position sample of a
//! plant with a command, [`send_seek`] (or a [`SeekSender`] kept open) asks a running
//! servo for a seek.
//!
//! The timing contract (`shared/DESIGN.md`): the plant is the clock master and publishes
//! sample k on `Topic::Sample`; the servo answers with command k on `Topic::Command`,
//! notifies the `Topic::Command` event, then publishes its `ServoTelemetry`. Seeks arrive
//! as `SeekRequest`s on `Topic::Reference` and take effect at the first sample with
//! seq ≥ `at_seq`.
//!
//! Readiness: [`run`] creates all its ports and its `Command` publisher last, so "a servo
//! is ready" is "the `Command` service has a publisher"; its sample and reference
//! subscribers exist by then.
//!
//! Everything the loop needs (histograms, the trace buffer, the pending-seek queue) is
//! allocated and touched before the `Command` publisher exists; a sample costs no
//! allocation, no lock of ours, no print and no system call but those of the transport
//! and the clock.

mod seek;
mod seeks;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::service::port_factory::PortFactory as _;
use node_runtime::clock::monotonic_ns;
use node_runtime::rt::{RtArgs, RtReport, PRIORITY_RANGE};
use serde::Serialize;
use wire::services::{
    create_node, open_event, open_pubsub, port_error, LOOP_BUFFER, REFERENCE_BUFFER,
};
use wire::trace::{write_csv, TraceBuffer};
use wire::{
    Command, Instance, PositionSample, SeekRequest, ServoTelemetry, Topic, WireError, FLAG_LAST,
    MODE_CONVENTIONAL, MODE_PROPOSED, MODE_VCM_ONLY,
};

use crate::{Controller, ControllerConfig, ControllerConfigError, Mode};

pub use node_runtime::fmt::fmt_ns;
pub use node_runtime::stats::{latency_histogram as new_histogram, LatencyStats};
pub use seek::{send_seek, SeekSender, SEEK_LINGER};
pub use seeks::{SeekQueue, SeekRefused};

/// Most unanswered samples the estimator is advanced over before the next answer
/// (1 ms at 40 kHz); a longer gap is an outage the estimator cannot bridge by prediction.
pub const MAX_COAST_SAMPLES: u64 = 40;

/// Pending seeks the servo holds (allocated before the loop).
pub const SEEK_QUEUE_CAPACITY: usize = 256;
/// Default of `--peer-timeout-s`, s.
pub const DEFAULT_PEER_TIMEOUT_S: f64 = 30.0;
/// Largest `--peer-timeout-s`, s.
pub const MAX_PEER_TIMEOUT_S: f64 = 3600.0;
/// Default of `--trace-capacity`: 100 s at 40 kHz.
pub const DEFAULT_TRACE_CAPACITY: usize = 4_000_000;
/// Largest `--trace-capacity` (about 3.5 GB of telemetry).
pub const MAX_TRACE_CAPACITY: usize = 20_000_000;
/// Default of `seek --timeout-s`, s.
pub const DEFAULT_SEEK_TIMEOUT_S: f64 = 2.0;
/// With no sample for this long, the servo checks whether the plant is still there.
pub const PLANT_GONE_AFTER: Duration = Duration::from_millis(100);
/// With no sample for this long, the servo refreshes its reference subscriber's
/// connections this often, so that a seek sender that appears while no sample flows is
/// connected (and its requests kept) before it goes away.
pub const IDLE_REFRESH: Duration = Duration::from_millis(1);
/// `--wait event` blocks in slices of this length, so that the stop flag and a vanished
/// plant are noticed.
pub const EVENT_WAIT_SLICE: Duration = Duration::from_millis(50);

/// How the servo waits for the next sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum WaitMode {
    /// Busy-poll the sample subscriber (the default: the fastest wake-up, one core).
    #[default]
    Spin,
    /// Block on the `Topic::Sample` event listener, then drain the subscriber.
    Event,
}

impl WaitMode {
    /// `spin` or `event`.
    pub fn as_str(self) -> &'static str {
        match self {
            WaitMode::Spin => "spin",
            WaitMode::Event => "event",
        }
    }
}

/// What [`run`] is asked to do (the flags of `servo-node run`).
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// The setup to join (`--instance`).
    pub instance: Instance,
    /// TOML of [`ControllerConfig`] (`--controller`); `None`: the paper's controller.
    pub controller_file: Option<PathBuf>,
    /// Overrides the file's mode (`--mode`).
    pub mode: Option<Mode>,
    /// Busy-poll or block (`--wait`).
    pub wait: WaitMode,
    /// How long to wait for the first sample (`--peer-timeout-s`), in (0, 3600] s.
    pub peer_timeout: Duration,
    /// Write every `ServoTelemetry` of the run here as CSV after the run (`--trace`).
    pub trace: Option<PathBuf>,
    /// Telemetry rows the trace holds (`--trace-capacity`), 1..=[`MAX_TRACE_CAPACITY`];
    /// later rows are counted as dropped.
    pub trace_capacity: usize,
    /// Write the [`ServoSummary`] here as pretty JSON (`--summary`).
    pub summary: Option<PathBuf>,
    /// Print nothing on success (`--quiet`).
    pub quiet: bool,
    /// Real-time knobs (`--cpu`, `--lock-memory`, `--priority`).
    pub rt: RtArgs,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            instance: Instance::new("default").expect("`default` is a valid instance name"),
            controller_file: None,
            mode: None,
            wait: WaitMode::Spin,
            peer_timeout: Duration::from_secs_f64(DEFAULT_PEER_TIMEOUT_S),
            trace: None,
            trace_capacity: DEFAULT_TRACE_CAPACITY,
            summary: None,
            quiet: false,
            rt: RtArgs::default(),
        }
    }
}

impl RunOptions {
    /// Checks every option against its allowed range; the error names the flag.
    pub fn validate(&self) -> Result<(), NodeError> {
        let t = self.peer_timeout.as_secs_f64();
        if !(t > 0.0 && t <= MAX_PEER_TIMEOUT_S) {
            return Err(NodeError::BadInput(format!(
                "--peer-timeout-s {t} is outside (0, {MAX_PEER_TIMEOUT_S}]"
            )));
        }
        if !(1..=MAX_TRACE_CAPACITY).contains(&self.trace_capacity) {
            return Err(NodeError::BadInput(format!(
                "--trace-capacity {} is outside 1..={MAX_TRACE_CAPACITY}",
                self.trace_capacity
            )));
        }
        if let Some(cpu) = self.rt.cpu {
            let n = node_runtime::host::cpus_online();
            if cpu >= n {
                return Err(NodeError::BadInput(format!(
                    "--cpu {cpu} is outside 0..={} (the CPUs of this machine)",
                    n - 1
                )));
            }
        }
        if let Some(p) = self.rt.priority {
            if !PRIORITY_RANGE.contains(&p) {
                return Err(NodeError::BadInput(format!(
                    "--priority {p} is outside {}..={}",
                    PRIORITY_RANGE.start(),
                    PRIORITY_RANGE.end()
                )));
            }
        }
        Ok(())
    }
}

/// A timeout given in seconds on the command line (`flag` names it in the error), in
/// (0, 3600] s.
pub fn timeout_from_s(flag: &str, s: f64) -> Result<Duration, NodeError> {
    if !(s > 0.0 && s <= MAX_PEER_TIMEOUT_S) {
        return Err(NodeError::BadInput(format!(
            "{flag} {s} is outside (0, {MAX_PEER_TIMEOUT_S}]"
        )));
    }
    Ok(Duration::from_secs_f64(s))
}

/// Why the loop ended (exit 0 in every case).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EndedBy {
    /// The plant's sample carrying `FLAG_LAST` was answered.
    LastSample,
    /// SIGINT/SIGTERM (the stop flag).
    Signal,
    /// No sample for [`PLANT_GONE_AFTER`] and the sample service has no publisher any
    /// more: the plant ended without a last sample, or died.
    PlantGone,
}

/// What a run did: the `--summary` JSON, and one line on stdout.
#[derive(Debug, Clone, Serialize)]
pub struct ServoSummary {
    /// The instance served.
    pub instance: String,
    /// The controller mode that ran.
    pub mode: Mode,
    /// How the servo waited for samples.
    pub wait: WaitMode,
    /// Samples answered with a command.
    pub answered: u64,
    /// Samples never answered, counted from the seq gaps between answered ones: passed
    /// over for a newer one, or dropped from the subscriber's buffer while this node
    /// was descheduled.
    pub skipped: u64,
    /// Samples ignored because their seq was not newer than the last answered one.
    pub stale_ignored: u64,
    /// Seek requests applied.
    pub seeks_applied: u64,
    /// Seek requests refused (non-finite target, or the pending queue was full).
    pub seeks_rejected: u64,
    /// Seek requests still pending when the run ended (their `at_seq` never came).
    pub seeks_pending: u64,
    /// The first sample answered.
    pub first_seq: Option<u64>,
    /// The last sample answered.
    pub last_seq: Option<u64>,
    /// Why the run ended.
    pub ended_by: EndedBy,
    /// Telemetry rows not in the trace because it was full.
    pub trace_dropped: u64,
    /// From the first sample to the end of the loop, s (0 if no sample came).
    pub wall_s: f64,
    /// Sample published → servo has it, ns.
    pub wake_latency_ns: LatencyStats,
    /// Servo has the sample → seeks handled and the law computed, ns.
    pub compute_ns: LatencyStats,
    /// Which real-time knobs took effect.
    pub rt: RtReport,
}

impl ServoSummary {
    /// The line printed at the end of a run.
    pub fn line(&self) -> String {
        let w = &self.wake_latency_ns;
        let c = &self.compute_ns;
        format!(
            "servo-node[{}] {}: {} answered, {} skipped, {} seeks applied, {} rejected; \
             wake-up p50 {} p99 {} p99.9 {} max {}; compute p50 {} p99 {} max {}; rt {}",
            self.instance,
            mode_name(self.mode),
            self.answered,
            self.skipped,
            self.seeks_applied,
            self.seeks_rejected,
            fmt_ns(w.p50_ns),
            fmt_ns(w.p99_ns),
            fmt_ns(w.p999_ns),
            fmt_ns(w.max_ns),
            fmt_ns(c.p50_ns),
            fmt_ns(c.p99_ns),
            fmt_ns(c.max_ns),
            self.rt.summary()
        )
    }
}

/// The name of a mode as on the command line.
pub fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Proposed => "proposed",
        Mode::Conventional => "conventional",
        Mode::VcmOnly => "vcm-only",
    }
}

/// [`Mode`] as `ServoTelemetry::mode`.
pub fn wire_mode(mode: Mode) -> u32 {
    match mode {
        Mode::Proposed => MODE_PROPOSED,
        Mode::Conventional => MODE_CONVENTIONAL,
        Mode::VcmOnly => MODE_VCM_ONLY,
    }
}

/// Why the node stopped with an error. [`NodeError::exit_code`] gives the process exit
/// status.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// An argument is out of its range (exit 2); the text names it and the range.
    #[error("{0}")]
    BadInput(String),
    /// The controller configuration was refused (exit 2).
    #[error("{}: {source}", controller_origin(.path))]
    Controller {
        /// The `--controller` file, if one was given.
        path: Option<PathBuf>,
        /// What is wrong with it.
        #[source]
        source: ControllerConfigError,
    },
    /// The plant's first sample says another Ts or Td than the controller's (exit 2).
    #[error(
        "plant runs Ts = {} µs, Td = {} µs; the controller is configured for Ts = {} µs, Td = {} µs",
        fmt_us(*.plant_ts_ns as f64), fmt_us(*.plant_td_ns as f64),
        fmt_us(.controller_ts_s * 1e9), fmt_us(.controller_td_s * 1e9)
    )]
    TimingMismatch {
        /// `ts_ns` of the plant's first sample.
        plant_ts_ns: u32,
        /// `td_ns` of the plant's first sample.
        plant_td_ns: u32,
        /// The controller's `timing.ts_s`.
        controller_ts_s: f64,
        /// The controller's `timing.td_s`.
        controller_td_s: f64,
    },
    /// No sample came within `--peer-timeout-s` (exit 3).
    #[error("no plant-node published on instance `{instance}` in {timeout_s} s")]
    NoPlant {
        /// The instance.
        instance: String,
        /// The timeout, s.
        timeout_s: f64,
    },
    /// No servo listened within `seek --timeout-s` (exit 3).
    #[error("no servo-node listens on instance `{instance}` (waited {timeout_s} s)")]
    NoServo {
        /// The instance.
        instance: String,
        /// The timeout, s.
        timeout_s: f64,
    },
    /// Setting up the contract failed (exit 4 for a contract mismatch, 2 for a bad
    /// instance name, 1 otherwise).
    #[error(transparent)]
    Wire(#[from] WireError),
    /// The transport failed mid-run (exit 1).
    #[error("{what} on `{service}` failed: {reason}")]
    Transport {
        /// What was attempted.
        what: &'static str,
        /// The service.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// The trace or the summary could not be written (exit 1).
    #[error("cannot write the {what} {}: {reason}", .path.display())]
    Output {
        /// `trace` or `summary`.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// Anything else (exit 1).
    #[error("{0}")]
    Other(String),
}

impl NodeError {
    /// The process exit status: 2 bad input, 3 peer absent, 4 contract mismatch, 1 else.
    pub fn exit_code(&self) -> u8 {
        match self {
            NodeError::BadInput(_)
            | NodeError::Controller { .. }
            | NodeError::TimingMismatch { .. } => 2,
            NodeError::NoPlant { .. } | NodeError::NoServo { .. } => 3,
            NodeError::Wire(WireError::ContractMismatch { .. }) => 4,
            NodeError::Wire(WireError::BadInstance { .. }) => 2,
            NodeError::Wire(_)
            | NodeError::Transport { .. }
            | NodeError::Output { .. }
            | NodeError::Other(_) => 1,
        }
    }
}

fn controller_origin(path: &Option<PathBuf>) -> String {
    match path {
        Some(p) => format!("--controller {}", p.display()),
        None => "controller".to_string(),
    }
}

/// ns as µs, up to 4 decimals, trailing zeros trimmed (`25`, `12.5`).
fn fmt_us(ns: f64) -> String {
    let s = format!("{:.4}", ns / 1e3);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// Checks the plant's timing (first sample) against the controller's, within 1 ns.
pub fn check_timing(sample: &PositionSample, cfg: &ControllerConfig) -> Result<(), NodeError> {
    let off = |ns: u32, s: f64| (ns as f64 * 1e-9 - s).abs() > 1e-9;
    if off(sample.ts_ns, cfg.timing.ts_s) || off(sample.td_ns, cfg.timing.td_s) {
        return Err(NodeError::TimingMismatch {
            plant_ts_ns: sample.ts_ns,
            plant_td_ns: sample.td_ns,
            controller_ts_s: cfg.timing.ts_s,
            controller_td_s: cfg.timing.td_s,
        });
    }
    Ok(())
}

/// Loads the controller configuration of `opts` (file or default, mode override).
pub fn load_config(opts: &RunOptions) -> Result<ControllerConfig, NodeError> {
    let err = |source| NodeError::Controller {
        path: opts.controller_file.clone(),
        source,
    };
    let mut cfg = match &opts.controller_file {
        Some(p) => ControllerConfig::load(p).map_err(err)?,
        None => ControllerConfig::default(),
    };
    if let Some(m) = opts.mode {
        cfg.mode = m;
    }
    cfg.validate().map_err(err)?;
    Ok(cfg)
}

fn transport(
    what: &'static str,
    instance: &Instance,
    topic: Topic,
    e: impl core::fmt::Debug,
) -> NodeError {
    NodeError::Transport {
        what,
        service: instance.service_name(topic),
        reason: format!("{e:?}"),
    }
}

/// Runs the servo until the plant's last sample, the stop flag, or the plant's
/// disappearance; then writes the trace and the summary and (unless `quiet`) prints
/// [`ServoSummary::line`].
pub fn run(opts: &RunOptions, stop: &AtomicBool) -> Result<ServoSummary, NodeError> {
    opts.validate()?;
    let cfg = load_config(opts)?;
    let mut controller = Controller::new(&cfg).map_err(|source| NodeError::Controller {
        path: opts.controller_file.clone(),
        source,
    })?;
    let mode = cfg.mode;
    let mode_code = wire_mode(mode);

    let inst = &opts.instance;
    let node = create_node("servo", inst)?;
    let reference_svc = open_pubsub::<SeekRequest>(&node, inst)?;
    let sample_svc = open_pubsub::<PositionSample>(&node, inst)?;
    let telemetry_svc = open_pubsub::<ServoTelemetry>(&node, inst)?;
    let command_svc = open_pubsub::<Command>(&node, inst)?;
    let command_event = open_event(&node, inst, Topic::Command)?;
    let sample_event = match opts.wait {
        WaitMode::Event => Some(open_event(&node, inst, Topic::Sample)?),
        WaitMode::Spin => None,
    };

    let reference_sub = reference_svc
        .subscriber_builder()
        .buffer_size(REFERENCE_BUFFER)
        .create()
        .map_err(|e| port_error(inst, Topic::Reference, "subscriber", e))?;
    let sample_sub = sample_svc
        .subscriber_builder()
        .buffer_size(LOOP_BUFFER)
        .create()
        .map_err(|e| port_error(inst, Topic::Sample, "subscriber", e))?;
    let telemetry_pub = telemetry_svc
        .publisher_builder()
        .create()
        .map_err(|e| port_error(inst, Topic::Telemetry, "publisher", e))?;
    let command_notifier = command_event
        .notifier_builder()
        .create()
        .map_err(|e| port_error(inst, Topic::Command, "event notifier", e))?;
    let sample_listener = match &sample_event {
        Some(ev) => Some(
            ev.listener_builder()
                .create()
                .map_err(|e| port_error(inst, Topic::Sample, "event listener", e))?,
        ),
        None => None,
    };

    // Everything the loop touches, allocated and touched now.
    let mut seeks = SeekQueue::with_capacity(SEEK_QUEUE_CAPACITY);
    let mut trace = opts
        .trace
        .as_ref()
        .map(|_| TraceBuffer::<ServoTelemetry>::with_capacity(opts.trace_capacity));
    let mut wake_hist = new_histogram();
    let mut compute_hist = new_histogram();

    // The real-time knobs once everything is mapped and allocated: mlockall then locks
    // it all now (or is refused, harmlessly), instead of failing a later allocation.
    let rt = node_runtime::rt::apply(&opts.rt);
    rt.warn("servo-node");

    // LAST: its existence tells the plant and the launcher that the servo is ready.
    let command_pub = command_svc
        .publisher_builder()
        .create()
        .map_err(|e| port_error(inst, Topic::Command, "publisher", e))?;
    let _ = reference_sub.update_connections();
    let _ = sample_sub.update_connections();
    let _ = telemetry_pub.update_connections();
    let _ = command_pub.update_connections();

    let start_ns = monotonic_ns();
    let peer_timeout_ns = opts.peer_timeout.as_nanos().min(u64::MAX as u128) as u64;
    let gone_after_ns = PLANT_GONE_AFTER.as_nanos() as u64;
    let idle_refresh_ns = IDLE_REFRESH.as_nanos() as u64;

    let mut answered: u64 = 0;
    let mut skipped: u64 = 0;
    let mut stale_ignored: u64 = 0;
    let mut seeks_applied: u64 = 0;
    let mut seeks_rejected: u64 = 0;
    let mut first_seq: Option<u64> = None;
    let mut last_seq: Option<u64> = None;
    let mut first_received_ns: u64 = 0;
    let mut last_received_ns: u64 = 0;
    let mut last_gone_check_ns: u64 = 0;
    let mut last_refresh_ns: u64 = 0;
    let mut polls: u32 = 0;

    let ended_by = 'run: loop {
        // 1. Wait for a sample; answer the newest one waiting.
        let (sample, received_ns) = loop {
            let mut newest: Option<PositionSample> = None;
            loop {
                match sample_sub.receive() {
                    Ok(Some(s)) => {
                        let s = *s;
                        if last_seq.map_or(true, |l| s.seq > l) {
                            newest = Some(s);
                        } else {
                            stale_ignored += 1;
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        break 'run Err(transport("receiving a sample", inst, Topic::Sample, e))
                    }
                }
            }
            if let Some(s) = newest {
                // Every seq between the last answered sample and this one goes
                // unanswered: passed over here for a newer one, or dropped from the
                // subscriber's buffer (safe overflow) while this node was descheduled.
                // Counting the gap, not the ones received, counts both.
                skipped += match last_seq {
                    Some(l) => s.seq - l - 1,
                    None => s.seq,
                };
                break (s, monotonic_ns());
            }
            if stop.load(Ordering::Relaxed) {
                break 'run Ok(EndedBy::Signal);
            }
            let check = match &sample_listener {
                Some(l) => {
                    if let Err(e) = l.timed_wait(|_| {}, EVENT_WAIT_SLICE) {
                        break 'run Err(transport(
                            "waiting for a sample event",
                            inst,
                            Topic::Sample,
                            e,
                        ));
                    }
                    true
                }
                None => {
                    core::hint::spin_loop();
                    polls = polls.wrapping_add(1);
                    polls % 64 == 0
                }
            };
            if check {
                let now = monotonic_ns();
                let idle_since_ns = if first_seq.is_none() {
                    start_ns
                } else {
                    last_received_ns
                };
                if now.saturating_sub(idle_since_ns) > idle_refresh_ns
                    && now.saturating_sub(last_refresh_ns) > idle_refresh_ns
                {
                    last_refresh_ns = now;
                    let _ = reference_sub.update_connections();
                }
                if first_seq.is_none() {
                    if now.saturating_sub(start_ns) > peer_timeout_ns {
                        break 'run Err(NodeError::NoPlant {
                            instance: inst.to_string(),
                            timeout_s: opts.peer_timeout.as_secs_f64(),
                        });
                    }
                } else if now.saturating_sub(last_received_ns) > gone_after_ns
                    && now.saturating_sub(last_gone_check_ns) > gone_after_ns
                {
                    last_gone_check_ns = now;
                    // A plant that died holds its publisher until its node is cleaned.
                    let _ = node.try_cleanup_dead_nodes();
                    if sample_svc.dynamic_config().number_of_publishers() == 0 {
                        break 'run Ok(EndedBy::PlantGone);
                    }
                }
            }
        };
        let seq = sample.seq;

        // 2. The first sample: the plant's timing must be the controller's.
        if first_seq.is_none() {
            if let Err(e) = check_timing(&sample, &cfg) {
                break 'run Err(e);
            }
            first_seq = Some(seq);
            first_received_ns = received_ns;
        }
        last_received_ns = received_ns;

        // 3. Seek requests: queue what arrived, apply what is due.
        loop {
            match reference_sub.receive() {
                Ok(Some(r)) => {
                    if seeks.push(r.at_seq, r.yr_um).is_err() {
                        seeks_rejected += 1;
                    }
                }
                Ok(None) => break,
                Err(e) => break 'run Err(transport("receiving a seek", inst, Topic::Reference, e)),
            }
        }
        while let Some(yr_um) = seeks.pop_due(seq) {
            match controller.seek(yr_um) {
                Ok(()) => seeks_applied += 1,
                Err(_) => seeks_rejected += 1,
            }
        }

        // 4. The law.
        // Samples between the last answered one and this one got no command: the
        // plant held the previous one through them. Advance the estimator over them so
        // that the law acts on where the actuators are now, not where they were.
        if let Some(l) = last_seq {
            for _ in 0..(seq - l - 1).min(MAX_COAST_SAMPLES) {
                controller.coast();
            }
        }
        let out = controller.step(sample.y_meas_um);
        let compute_ns = monotonic_ns().saturating_sub(received_ns);

        // 5. Command, event, telemetry.
        let loan = match command_pub.loan_uninit() {
            Ok(l) => l,
            Err(e) => break 'run Err(transport("loaning a command", inst, Topic::Command, e)),
        };
        let sent_ns = monotonic_ns();
        let command = Command {
            seq,
            u_vcm_v: out.u_vcm_v,
            u_pzt_v: out.u_pzt_v,
            received_ns,
            sent_ns,
            skipped_total: skipped,
        };
        if let Err(e) = loan.write_payload(command).send() {
            break 'run Err(transport("sending a command", inst, Topic::Command, e));
        }
        if let Err(e) = command_notifier.notify() {
            break 'run Err(transport("notifying a command", inst, Topic::Command, e));
        }
        answered += 1;
        last_seq = Some(seq);

        let t = &out.telemetry;
        let telemetry = ServoTelemetry {
            seq,
            yr_um: t.yr_um,
            y_meas_um: sample.y_meas_um,
            yv_hat_um: t.yv_hat_um,
            vv_hat_um_per_s: t.vv_hat_um_per_s,
            yp_hat_um: t.yp_hat_um,
            vp_hat_um_per_s: t.vp_hat_um_per_s,
            gamma: t.gamma,
            zeta1: t.zeta1,
            u1_law_v: t.u1_law_v,
            u2_law_v: t.u2_law_v,
            u_vcm_v: out.u_vcm_v,
            u_pzt_v: out.u_pzt_v,
            sample_published_ns: sample.published_ns,
            received_ns,
            sent_ns,
            compute_ns,
            skipped_total: skipped,
            seeks_applied,
            seeks_rejected,
            mode: mode_code,
            reserved: 0,
        };
        match telemetry_pub.loan_uninit() {
            Ok(l) => {
                if let Err(e) = l.write_payload(telemetry).send() {
                    break 'run Err(transport("sending telemetry", inst, Topic::Telemetry, e));
                }
            }
            Err(e) => break 'run Err(transport("loaning telemetry", inst, Topic::Telemetry, e)),
        }
        if let Some(tr) = trace.as_mut() {
            tr.push(telemetry);
        }
        wake_hist.saturating_record(received_ns.saturating_sub(sample.published_ns));
        compute_hist.saturating_record(compute_ns);

        // 6. The end?
        if sample.flags & FLAG_LAST != 0 {
            break 'run Ok(EndedBy::LastSample);
        }
        if stop.load(Ordering::Relaxed) {
            break 'run Ok(EndedBy::Signal);
        }
    };
    let end_ns = monotonic_ns();

    // Not ready any more first, then everything else.
    drop(command_pub);
    drop(sample_listener);
    drop(command_notifier);
    drop(telemetry_pub);
    drop(sample_sub);
    drop(reference_sub);
    drop((sample_event, command_event, command_svc, telemetry_svc));
    drop((sample_svc, reference_svc, node));

    let ended_by = ended_by?;
    if ended_by == EndedBy::PlantGone && !opts.quiet {
        eprintln!("servo-node: plant-node on instance `{inst}` is gone; stopping");
    }

    let summary = ServoSummary {
        instance: inst.to_string(),
        mode,
        wait: opts.wait,
        answered,
        skipped,
        stale_ignored,
        seeks_applied,
        seeks_rejected,
        seeks_pending: seeks.len() as u64,
        first_seq,
        last_seq,
        ended_by,
        trace_dropped: trace.as_ref().map_or(0, |t| t.dropped()),
        wall_s: if first_seq.is_some() {
            end_ns.saturating_sub(first_received_ns) as f64 * 1e-9
        } else {
            0.0
        },
        wake_latency_ns: LatencyStats::of(&wake_hist),
        compute_ns: LatencyStats::of(&compute_hist),
        rt,
    };

    let trace_result = match (&opts.trace, &trace) {
        (Some(path), Some(t)) => write_csv(path, t.rows()).map_err(|e| NodeError::Output {
            what: "trace",
            path: path.clone(),
            reason: e.to_string(),
        }),
        _ => Ok(()),
    };
    let summary_result = match &opts.summary {
        Some(path) => write_summary(path, &summary),
        None => Ok(()),
    };
    trace_result?;
    summary_result?;
    if !opts.quiet {
        println!("{}", summary.line());
    }
    Ok(summary)
}

fn write_summary(path: &Path, summary: &ServoSummary) -> Result<(), NodeError> {
    let err = |reason: String| NodeError::Output {
        what: "summary",
        path: path.to_path_buf(),
        reason,
    };
    let mut text = serde_json::to_string_pretty(summary).map_err(|e| err(e.to_string()))?;
    text.push('\n');
    std::fs::write(path, text).map_err(|e| err(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(ts_ns: u32, td_ns: u32) -> PositionSample {
        PositionSample {
            ts_ns,
            td_ns,
            ..Default::default()
        }
    }

    #[test]
    fn the_plant_timing_must_match_the_controller_within_a_nanosecond() {
        let cfg = ControllerConfig::default();
        assert!(check_timing(&sample(25_000, 10_000), &cfg).is_ok());
        let e = check_timing(&sample(20_000, 10_000), &cfg).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert_eq!(
            e.to_string(),
            "plant runs Ts = 20 µs, Td = 10 µs; the controller is configured for \
             Ts = 25 µs, Td = 10 µs"
        );
        let mut cfg12 = ControllerConfig::default();
        cfg12.timing.td_s = 12.5e-6;
        let e = check_timing(&sample(25_000, 10_000), &cfg12).unwrap_err();
        assert!(e.to_string().ends_with("Ts = 25 µs, Td = 12.5 µs"), "{e}");
        // 1 ns off is still the same timing; 2 ns is not.
        assert!(check_timing(&sample(25_001, 10_000), &cfg).is_ok());
        assert!(check_timing(&sample(25_002, 10_000), &cfg).is_err());
    }

    #[test]
    fn options_out_of_range_name_the_flag_and_the_range() {
        let ok = RunOptions::default();
        assert!(ok.validate().is_ok());
        let cases = [
            (
                RunOptions {
                    trace_capacity: 0,
                    ..RunOptions::default()
                },
                "--trace-capacity 0 is outside 1..=20000000",
            ),
            (
                RunOptions {
                    rt: RtArgs {
                        priority: Some(0),
                        ..Default::default()
                    },
                    ..RunOptions::default()
                },
                "--priority 0 is outside 1..=99",
            ),
            (
                RunOptions {
                    rt: RtArgs {
                        cpu: Some(100_000),
                        ..Default::default()
                    },
                    ..RunOptions::default()
                },
                "--cpu 100000 is outside 0..=",
            ),
            (
                RunOptions {
                    peer_timeout: Duration::ZERO,
                    ..RunOptions::default()
                },
                "--peer-timeout-s 0 is outside (0, 3600]",
            ),
        ];
        for (opts, text) in cases {
            let e = opts.validate().unwrap_err();
            assert_eq!(e.exit_code(), 2);
            assert!(e.to_string().starts_with(text), "{e}");
        }
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 3600.5] {
            let e = timeout_from_s("--peer-timeout-s", bad).unwrap_err();
            assert!(e.to_string().contains("is outside (0, 3600]"), "{e}");
        }
        assert_eq!(
            timeout_from_s("--timeout-s", 0.5).unwrap(),
            Duration::from_millis(500)
        );
    }

    #[test]
    fn a_mode_override_replaces_the_file_mode_and_a_bad_file_names_the_flag() {
        let opts = RunOptions {
            mode: Some(Mode::VcmOnly),
            ..RunOptions::default()
        };
        assert_eq!(load_config(&opts).unwrap().mode, Mode::VcmOnly);
        let opts = RunOptions {
            controller_file: Some(PathBuf::from("/nonexistent/ctl.toml")),
            ..RunOptions::default()
        };
        let e = load_config(&opts).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(
            e.to_string()
                .starts_with("--controller /nonexistent/ctl.toml: "),
            "{e}"
        );
    }

    #[test]
    fn exit_codes_follow_the_contract() {
        let no_plant = NodeError::NoPlant {
            instance: "x".into(),
            timeout_s: 0.5,
        };
        assert_eq!(no_plant.exit_code(), 3);
        assert_eq!(
            no_plant.to_string(),
            "no plant-node published on instance `x` in 0.5 s"
        );
        let mismatch = NodeError::Wire(WireError::ContractMismatch {
            service: "s".into(),
            ours: 1,
            theirs: "v2".into(),
            our_type: "a".into(),
            their_type: "b".into(),
        });
        assert_eq!(mismatch.exit_code(), 4);
        assert_eq!(NodeError::Other("x".into()).exit_code(), 1);
        assert_eq!(
            NodeError::Wire(Instance::new("a b").unwrap_err()).exit_code(),
            2
        );
    }

    #[test]
    fn modes_map_to_the_wire_codes() {
        assert_eq!(wire_mode(Mode::Proposed), MODE_PROPOSED);
        assert_eq!(wire_mode(Mode::Conventional), MODE_CONVENTIONAL);
        assert_eq!(wire_mode(Mode::VcmOnly), MODE_VCM_ONLY);
        assert_eq!(mode_name(Mode::VcmOnly), "vcm-only");
    }
}
