//! `plant-node run`: the emulated drive as the clock master of the loop, over iceoryx2.
//!
//! At tick k (t_k = k·Ts) the plant samples the head position, publishes
//! [`PositionSample`] `{ seq: k, .. }` and notifies the `Sample` event; it then waits for
//! [`Command`] `{ seq: k, .. }` and applies it at t_k + Td (the drive integrates the old
//! command over [t_k, t_k + Td) and the new one over [t_k + Td, t_{k+1})), and publishes
//! what really happened as [`PlantTruth`].
//!
//! - [`ClockMode::Realtime`]: ticks are paced on `CLOCK_MONOTONIC` at 1/Ts from
//!   t0 = start + 1 ms, deadline_k = t0 + k·Ts (absolute: a late tick does not move the
//!   later ones; after a long preemption every tick is still processed, in order, as a run
//!   of misses). The plant sleeps until deadline − spin margin, then spins. A command not
//!   there Td after sample k was sent (normally a fraction of a µs after deadline_k; later
//!   when the plant itself woke or was preempted late, which its lateness records) is a
//!   miss: the previous command is held
//!   ([`Drive::held_command_v`]), counted and published. A command that comes later is
//!   stale: dropped and counted.
//! - [`ClockMode::Lockstep`]: the plant waits for every command (up to the peer timeout)
//!   and runs as fast as the two processes allow; the trace is bit-identical to the same
//!   controller run in process.
//!
//! A command with a non-finite voltage is refused: the previous command is held, the tick
//! is a miss, and `rejected_commands` counts it. In every case `ticks == answered + missed`.
//!
//! The hot path allocates nothing and makes no system call but the transport's and the
//! clock's: histograms and the trace are allocated and touched before the first tick.

mod error;
mod ports;
mod summary;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use hdrhistogram::Histogram;
use node_runtime::clock::{monotonic_ns, sleep_until_ns, spin_until_ns};
use node_runtime::rt::{RtArgs, PRIORITY_RANGE};
use serde::Serialize;
use wire::services::create_node;
use wire::trace::TraceBuffer;
use wire::{
    Command, Instance, PlantTruth, PositionSample, CLOCK_LOCKSTEP, CLOCK_REALTIME, FLAG_LAST,
    FLAG_LOCKSTEP,
};

use crate::{Drive, DriveConfig};

pub use error::{NodeError, EXIT_BAD_INPUT, EXIT_CONTRACT, EXIT_OK, EXIT_OTHER, EXIT_PEER};
pub use node_runtime::fmt::fmt_ns;
pub use summary::{LatencyStats, Outcome, PlantSummary};

use ports::Ports;

/// Default spin margin, µs: the plant sleeps until deadline − margin, then spins.
pub const DEFAULT_SPIN_MARGIN_US: u64 = 50;
/// Largest spin margin, µs.
pub const SPIN_MARGIN_MAX_US: u64 = 25_000;
/// Default peer timeout, s.
pub const DEFAULT_PEER_TIMEOUT_S: f64 = 10.0;
/// Largest peer timeout, s.
pub const PEER_TIMEOUT_MAX_S: f64 = 3600.0;
/// Trace rows kept by an unbounded run unless told otherwise (100 s at 40 kHz).
pub const DEFAULT_TRACE_CAPACITY: u64 = 4_000_000;
/// Largest trace buffer, rows (about 14 GiB of [`PlantTruth`]).
pub const TRACE_CAPACITY_MAX: u64 = 100_000_000;
/// Largest bounded run, samples (289 days at 40 kHz).
pub const SAMPLES_MAX: u64 = 1_000_000_000_000;
/// Largest `--duration-s`, s.
pub const DURATION_MAX_S: f64 = 1e6;
/// Realtime: the first deadline is this long after the start, ns.
pub const START_DELAY_NS: u64 = 1_000_000;
/// Lockstep: how often a plant waiting for a command checks that the servo still exists
/// and that no stop was asked, ns.
pub const CHECK_INTERVAL_NS: u64 = 2_000_000;

/// How ticks are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ClockMode {
    /// On the wall clock at 1/Ts; a late command is a deadline miss.
    #[default]
    Realtime,
    /// Every command awaited; simulated time only, no miss possible.
    Lockstep,
}

impl ClockMode {
    /// `realtime` or `lockstep`.
    pub fn as_str(self) -> &'static str {
        match self {
            ClockMode::Realtime => "realtime",
            ClockMode::Lockstep => "lockstep",
        }
    }
}

/// How the plant waits for a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum WaitMode {
    /// Busy-poll the command subscriber (a core is spent; the lowest latency).
    #[default]
    Spin,
    /// Block on the `Command` event listener (realtime: until the command deadline;
    /// lockstep: up to the peer timeout), then drain the subscriber.
    Event,
}

/// How long a run lasts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum RunLength {
    /// Until SIGINT/SIGTERM (the stop flag).
    #[default]
    Unbounded,
    /// This many samples (`--samples N`, 1..=[`SAMPLES_MAX`]).
    Samples(u64),
    /// round(S/Ts) samples (`--duration-s S`, (0, [`DURATION_MAX_S`]], at least one sample).
    DurationS(f64),
}

/// Every knob of a plant run, with its unit. [`RunOptions::new`] gives the defaults of
/// `plant-node run`; [`run`] validates them all before touching anything.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Instance whose services the run uses (`--instance`).
    pub instance: Instance,
    /// The drive (`--drive FILE`; default [`DriveConfig::default`]).
    pub drive: DriveConfig,
    /// Where `drive` was read from, for messages and the summary (None: built in).
    pub drive_file: Option<PathBuf>,
    /// Seed of every random disturbance (`--seed`).
    pub seed: u64,
    /// The drive is quiet (no runout, VCM force or sensor noise) before this sample
    /// (`--disturbances-from-sample`; 0: disturbances from the start). See
    /// [`Drive::set_disturbances_from`].
    pub disturbances_from_sample: u64,
    /// Pacing (`--clock`).
    pub clock: ClockMode,
    /// Length of the run (`--samples`, `--duration-s`).
    pub length: RunLength,
    /// Realtime: sleep until deadline − this, then spin, µs (`--spin-margin-us`,
    /// 0..=[`SPIN_MARGIN_MAX_US`]). A margin of one period or more means the plant
    /// never sleeps between ticks.
    pub spin_margin_us: u64,
    /// How the plant waits for a command (`--wait`).
    pub wait: WaitMode,
    /// How long to wait for a ready servo before the first tick and, in lockstep, for one
    /// command, s (`--peer-timeout-s`, (0, [`PEER_TIMEOUT_MAX_S`]]).
    pub peer_timeout_s: f64,
    /// Where to write every [`PlantTruth`] of the run as CSV (`--trace`).
    pub trace: Option<PathBuf>,
    /// Trace buffer, rows (`--trace-capacity`, 1..=[`TRACE_CAPACITY_MAX`]; default: the
    /// run's sample count, or [`DEFAULT_TRACE_CAPACITY`] when unbounded). What does not fit
    /// is counted in `trace_dropped`.
    pub trace_capacity: Option<u64>,
    /// Where to write the [`PlantSummary`] as pretty JSON (`--summary`).
    pub summary: Option<PathBuf>,
    /// Real-time knobs (`--cpu`, `--lock-memory`, `--priority`).
    pub rt: RtArgs,
}

impl RunOptions {
    /// The defaults of `plant-node run` on `instance`: the default drive, seed 1,
    /// realtime, unbounded, spin margin 50 µs, spin wait, peer timeout 10 s, no files, no
    /// real-time knobs.
    pub fn new(instance: Instance) -> Self {
        Self {
            instance,
            drive: DriveConfig::default(),
            drive_file: None,
            seed: 1,
            disturbances_from_sample: 0,
            clock: ClockMode::Realtime,
            length: RunLength::Unbounded,
            spin_margin_us: DEFAULT_SPIN_MARGIN_US,
            wait: WaitMode::Spin,
            peer_timeout_s: DEFAULT_PEER_TIMEOUT_S,
            trace: None,
            trace_capacity: None,
            summary: None,
            rt: RtArgs::default(),
        }
    }

    /// Checks every knob; the error names the flag and the allowed range.
    pub fn validate(&self) -> Result<(), NodeError> {
        self.plan().map(|_| ())
    }

    /// The number of samples of a bounded run (None: unbounded), once validated.
    pub fn samples(&self) -> Result<Option<u64>, NodeError> {
        Ok(self.plan()?.samples)
    }

    fn plan(&self) -> Result<Plan, NodeError> {
        let ts_s = self.drive.timing.ts_s;
        let td_s = self.drive.timing.td_s;
        let ts_ns = whole_ns("timing.ts_s", ts_s, 1)?;
        let td_ns = if td_s == 0.0 {
            0
        } else {
            whole_ns("timing.td_s", td_s, 0)?
        };
        if td_ns >= ts_ns {
            return Err(NodeError::BadInput {
                field: "timing.td_s".into(),
                reason: format!("{td_s} must be below timing.ts_s = {ts_s}"),
            });
        }
        if self.clock == ClockMode::Realtime && td_ns == 0 {
            return Err(NodeError::BadInput {
                field: "timing.td_s".into(),
                reason: "0 leaves the servo no time to answer in realtime: give td_s > 0, \
                         or use --clock lockstep"
                    .into(),
            });
        }
        let samples = match self.length {
            RunLength::Unbounded => None,
            RunLength::Samples(n) => {
                if !(1..=SAMPLES_MAX).contains(&n) {
                    return Err(NodeError::range(
                        "--samples",
                        n,
                        format!("1..={SAMPLES_MAX}"),
                    ));
                }
                Some(n)
            }
            RunLength::DurationS(s) => {
                if !(s.is_finite() && s > 0.0 && s <= DURATION_MAX_S) {
                    return Err(NodeError::range(
                        "--duration-s",
                        s,
                        format!("(0, {DURATION_MAX_S}]"),
                    ));
                }
                let n = (s / ts_s).round();
                if n < 1.0 {
                    return Err(NodeError::BadInput {
                        field: "--duration-s".into(),
                        reason: format!(
                            "{s} is less than half a sample period (Ts = {ts_s} s): \
                             give at least {ts_s}"
                        ),
                    });
                }
                Some(n as u64)
            }
        };
        if self.spin_margin_us > SPIN_MARGIN_MAX_US {
            return Err(NodeError::range(
                "--spin-margin-us",
                self.spin_margin_us,
                format!("0..={SPIN_MARGIN_MAX_US}"),
            ));
        }
        let t = self.peer_timeout_s;
        if !(t.is_finite() && t > 0.0 && t <= PEER_TIMEOUT_MAX_S) {
            return Err(NodeError::range(
                "--peer-timeout-s",
                t,
                format!("(0, {PEER_TIMEOUT_MAX_S}]"),
            ));
        }
        let peer_timeout_ns = ((t * 1e9).round() as u64).max(1);
        if let Some(c) = self.trace_capacity {
            if !(1..=TRACE_CAPACITY_MAX).contains(&c) {
                return Err(NodeError::range(
                    "--trace-capacity",
                    c,
                    format!("1..={TRACE_CAPACITY_MAX}"),
                ));
            }
        }
        let trace_capacity = match (&self.trace, self.trace_capacity, samples) {
            (None, _, _) => 0,
            (Some(_), Some(c), _) => c,
            (Some(_), None, Some(n)) if n > TRACE_CAPACITY_MAX => {
                return Err(NodeError::BadInput {
                    field: "--trace".into(),
                    reason: format!(
                        "a trace of all {n} samples would need more than the \
                         {TRACE_CAPACITY_MAX} rows allowed: give --trace-capacity N to \
                         keep the first N"
                    ),
                })
            }
            (Some(_), None, Some(n)) => n,
            (Some(_), None, None) => DEFAULT_TRACE_CAPACITY,
        };
        for (flag, path) in [("--trace", &self.trace), ("--summary", &self.summary)] {
            if let Some(path) = path {
                check_output_path(flag, path)?;
            }
        }
        if let Some(c) = self.rt.cpu {
            let n = node_runtime::host::cpus_online();
            if c >= n {
                return Err(NodeError::range(
                    "--cpu",
                    c,
                    format!("0..={} (this machine's CPUs)", n - 1),
                ));
            }
        }
        if let Some(p) = self.rt.priority {
            if !PRIORITY_RANGE.contains(&p) {
                return Err(NodeError::range(
                    "--priority",
                    p,
                    format!("{}..={}", PRIORITY_RANGE.start(), PRIORITY_RANGE.end()),
                ));
            }
        }
        Ok(Plan {
            samples,
            ts_ns,
            td_ns,
            spin_margin_ns: self.spin_margin_us * 1_000,
            peer_timeout_ns,
            trace_capacity: trace_capacity as usize,
        })
    }
}

/// A result file must be able to appear where asked: its folder exists, and it is not a
/// folder itself (checked before the run, not after it).
fn check_output_path(flag: &str, path: &Path) -> Result<(), NodeError> {
    let bad = |reason: String| NodeError::BadInput {
        field: format!("{flag} {}", path.display()),
        reason,
    };
    if path.is_dir() {
        return Err(bad("is a folder: give a file name".into()));
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(bad(format!("folder {} does not exist", dir.display())));
    }
    Ok(())
}

/// `value_s` as a whole number of nanoseconds that fits the messages' `u32`, or an error
/// naming `field`.
fn whole_ns(field: &str, value_s: f64, min_ns: u32) -> Result<u32, NodeError> {
    let ns = value_s * 1e9;
    let rounded = ns.round();
    let fits = rounded.is_finite() && rounded >= min_ns as f64 && rounded <= u32::MAX as f64;
    if !fits || (ns - rounded).abs() > 1e-3 {
        return Err(NodeError::BadInput {
            field: field.into(),
            reason: format!(
                "{value_s} s must be a whole number of nanoseconds in {min_ns}..={} ns \
                 (the messages carry it as u32 ns)",
                u32::MAX
            ),
        });
    }
    Ok(rounded as u32)
}

/// The validated knobs, in the units of the loop.
#[derive(Debug, Clone, Copy)]
struct Plan {
    samples: Option<u64>,
    ts_ns: u32,
    td_ns: u32,
    spin_margin_ns: u64,
    peer_timeout_ns: u64,
    trace_capacity: usize,
}

/// The tick counters.
#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    ticks: u64,
    answered: u64,
    missed: u64,
    late: u64,
    rejected: u64,
    unexpected: u64,
}

/// What the wait for command k found.
enum Got {
    /// Command k, and when the plant had it (monotonic ns).
    Command(Command, u64),
    /// Realtime: not there by t_k + Td.
    Miss,
    /// Lockstep: no command within the peer timeout.
    TimedOut,
    /// Lockstep: the servo's command publisher is gone and command k never came.
    Vanished,
    /// Lockstep: the stop flag was raised while waiting.
    Stopped,
}

/// Reads every command waiting in the subscriber until command `k` is found: stale ones
/// (seq < k) count as late, others (seq > k, or a repeat of the last answered seq) as
/// unexpected; all but command k are dropped.
#[inline]
fn drain(
    ports: &Ports,
    k: u64,
    last_answered: Option<u64>,
    counts: &mut Counts,
) -> Result<Option<(Command, u64)>, NodeError> {
    while let Some(c) = ports.receive_command()? {
        if c.seq == k {
            return Ok(Some((c, monotonic_ns())));
        } else if c.seq < k && Some(c.seq) != last_answered {
            counts.late += 1;
        } else {
            counts.unexpected += 1;
        }
    }
    Ok(None)
}

fn new_histogram() -> Result<Histogram<u64>, NodeError> {
    let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)
        .map_err(|e| NodeError::Setup(format!("cannot create a latency histogram: {e}")))?;
    // Touch every counter now (reset writes them all) so the loop takes no page fault.
    h.saturating_record(60_000_000_000);
    h.reset();
    Ok(h)
}

/// Runs the plant until the bounded run ends, `stop` is raised (SIGINT/SIGTERM), or the
/// servo fails; writes the trace and the summary if asked; returns the summary.
///
/// Before the first tick: validate, apply the real-time knobs (a refusal is said on
/// stderr and recorded in the summary), create the node `plant.{instance}` and the ports,
/// wait for a ready servo (`Command` has a publisher), connect, allocate and touch the
/// histograms and the trace. After the last tick the ports and the node are dropped
/// (iceoryx2 removes the services with their last user) before the files are written.
///
/// Errors: bad knobs (exit 2), no servo within the peer timeout, a lockstep servo that
/// stops answering, a servo that vanishes (3; the trace and summary of the ticks that ran
/// are still written, and the error carries the summary), a contract mismatch (4), a
/// transport or file failure (1).
pub fn run(opts: &RunOptions, stop: &AtomicBool) -> Result<PlantSummary, NodeError> {
    let plan = opts.plan()?;
    let mut drive = Drive::new(&opts.drive, opts.seed).map_err(|source| NodeError::Drive {
        path: opts.drive_file.clone(),
        source,
    })?;
    drive.set_disturbances_from(opts.disturbances_from_sample);
    let rt = node_runtime::rt::apply(&opts.rt);
    rt.warn("plant-node");

    let node = create_node("plant", &opts.instance)?;
    let ports = Ports::open(&node, &opts.instance, opts.wait == WaitMode::Event)?;

    let mut summary = PlantSummary {
        instance: opts.instance.to_string(),
        clock: opts.clock,
        wait: opts.wait,
        ts_s: drive.ts_s(),
        td_s: drive.td_s(),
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
        round_trip_ns: LatencyStats::default(),
        lateness_ns: LatencyStats::default(),
        rt,
    };

    // Wait for a ready servo.
    let give_up = monotonic_ns().saturating_add(plan.peer_timeout_ns);
    loop {
        if ports.servo_present() {
            break;
        }
        if stop.load(Ordering::Relaxed) {
            // Stopped before the first tick: an empty trace and a summary of 0 ticks.
            summary.stopped_by_signal = true;
            drop(ports);
            drop(node);
            write_trace(opts, &[])?;
            write_summary(opts, &summary)?;
            return Ok(summary);
        }
        if monotonic_ns() >= give_up {
            return Err(NodeError::NoServo {
                instance: opts.instance.to_string(),
                timeout_s: opts.peer_timeout_s,
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    ports.update_connections()?;

    let mut round_trip = new_histogram()?;
    let mut lateness = new_histogram()?;
    let mut trace = TraceBuffer::<PlantTruth>::with_capacity(plan.trace_capacity);
    let tracing = opts.trace.is_some();

    let mut counts = Counts::default();
    let started_ns = monotonic_ns();
    let (outcome, end_seq) = tick_loop(
        opts,
        &plan,
        &ports,
        &mut drive,
        stop,
        &mut counts,
        &mut round_trip,
        &mut lateness,
        &mut trace,
        tracing,
    )?;
    let wall_s = (monotonic_ns() - started_ns) as f64 * 1e-9;

    drop(ports);
    drop(node);

    summary.ticks = counts.ticks;
    summary.answered = counts.answered;
    summary.missed = counts.missed;
    summary.late_commands = counts.late;
    summary.rejected_commands = counts.rejected;
    summary.unexpected_commands = counts.unexpected;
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

    let instance = opts.instance.to_string();
    match outcome {
        Outcome::Completed | Outcome::StoppedBySignal => Ok(summary),
        Outcome::ServoStoppedAnswering => Err(NodeError::ServoStoppedAnswering {
            instance,
            seq: end_seq,
            timeout_s: opts.peer_timeout_s,
            summary: Box::new(summary),
        }),
        Outcome::ServoVanished => Err(NodeError::ServoVanished {
            instance,
            seq: end_seq,
            summary: Box::new(summary),
        }),
    }
}

fn write_trace(opts: &RunOptions, rows: &[PlantTruth]) -> Result<(), NodeError> {
    let Some(path) = &opts.trace else {
        return Ok(());
    };
    wire::trace::write_csv(path, rows).map_err(|e| NodeError::Output {
        path: path.clone(),
        reason: e.to_string(),
    })
}

fn write_summary(opts: &RunOptions, summary: &PlantSummary) -> Result<(), NodeError> {
    let Some(path) = &opts.summary else {
        return Ok(());
    };
    let err = |reason: String| NodeError::Output {
        path: path.clone(),
        reason,
    };
    let mut text = serde_json::to_string_pretty(summary).map_err(|e| err(e.to_string()))?;
    text.push('\n');
    write_atomic(path, text.as_bytes()).map_err(|e| err(e.to_string()))
}

/// Writes `bytes` to a temporary file beside `path`, then renames it into place.
fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".partial");
    let tmp = PathBuf::from(tmp);
    if let Err(e) = std::fs::write(&tmp, bytes) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path)
}

/// The ticks. Returns how the run ended and, for a failure, the sample it ended at.
#[allow(clippy::too_many_arguments)]
fn tick_loop(
    opts: &RunOptions,
    plan: &Plan,
    ports: &Ports,
    drive: &mut Drive,
    stop: &AtomicBool,
    counts: &mut Counts,
    round_trip: &mut Histogram<u64>,
    lateness: &mut Histogram<u64>,
    trace: &mut TraceBuffer<PlantTruth>,
    tracing: bool,
) -> Result<(Outcome, u64), NodeError> {
    let lockstep = opts.clock == ClockMode::Lockstep;
    let flags_base = if lockstep { FLAG_LOCKSTEP } else { 0 };
    let clock = if lockstep {
        CLOCK_LOCKSTEP
    } else {
        CLOCK_REALTIME
    };
    let ts_ns = plan.ts_ns as u64;
    let td_ns = plan.td_ns as u64;
    let event = opts.wait == WaitMode::Event;
    let t0 = monotonic_ns() + START_DELAY_NS;
    let mut last_answered: Option<u64> = None;
    let mut k: u64 = 0;
    loop {
        // 1. Wake at the deadline.
        let (deadline_ns, wake_ns) = if lockstep {
            let now = monotonic_ns();
            (now, now)
        } else {
            let deadline = t0.saturating_add(k.saturating_mul(ts_ns));
            let sleep_to = deadline.saturating_sub(plan.spin_margin_ns);
            if monotonic_ns() < sleep_to {
                sleep_until_ns(sleep_to);
            }
            (deadline, spin_until_ns(deadline))
        };
        let lateness_ns = wake_ns as i64 - deadline_ns as i64;

        // 2. Sample and publish.
        let s = drive.sample();
        let last = plan.samples == Some(k + 1);
        let flags = flags_base | if last { FLAG_LAST } else { 0 };
        let (published_ns, sent_ns) = ports.publish_sample(PositionSample {
            seq: k,
            t_s: s.t_s,
            y_meas_um: s.y_meas_um,
            published_ns: 0,
            ts_ns: plan.ts_ns,
            td_ns: plan.td_ns,
            flags,
            reserved: 0,
        })?;

        // 3. Wait for command k.
        let mut vanished = false;
        let got = if lockstep {
            let give_up = monotonic_ns().saturating_add(plan.peer_timeout_ns);
            let mut next_check = monotonic_ns() + CHECK_INTERVAL_NS;
            loop {
                if let Some((c, at)) = drain(ports, k, last_answered, counts)? {
                    break Got::Command(c, at);
                }
                let now = monotonic_ns();
                if now >= next_check {
                    next_check = now + CHECK_INTERVAL_NS;
                    if stop.load(Ordering::Relaxed) {
                        break Got::Stopped;
                    }
                    if !ports.servo_present() {
                        // Its last commands stay readable after it went: look once more.
                        match drain(ports, k, last_answered, counts)? {
                            Some((c, at)) => break Got::Command(c, at),
                            None => break Got::Vanished,
                        }
                    }
                    if now >= give_up {
                        break Got::TimedOut;
                    }
                }
                if event {
                    ports
                        .wait_command_event(Duration::from_nanos(next_check.saturating_sub(now)))?;
                } else {
                    core::hint::spin_loop();
                }
            }
        } else {
            // The servo gets Td from the moment sample k was sent (visible to it):
            // when the plant itself woke late, or was preempted between its wake-up
            // and the send (its lateness is recorded apart), the servo is not charged
            // with the plant's delay, and a stall of the emulator does not turn into
            // misses that the servo could not have avoided. Normally the send is a
            // fraction of a µs after the deadline.
            let command_deadline = deadline_ns.max(sent_ns) + td_ns;
            loop {
                let now = monotonic_ns();
                if let Some((c, at)) = drain(ports, k, last_answered, counts)? {
                    break Got::Command(c, at);
                }
                if now >= command_deadline {
                    // A miss; a servo that is gone (and not because we are stopping)
                    // ends the run after this tick.
                    vanished = !ports.servo_present() && !stop.load(Ordering::Relaxed);
                    break Got::Miss;
                }
                if event {
                    ports.wait_command_event(Duration::from_nanos(command_deadline - now))?;
                } else {
                    core::hint::spin_loop();
                }
            }
        };
        // Lockstep: a wait that ended without command k leaves tick k uncompleted.
        match got {
            Got::Stopped => return Ok((Outcome::StoppedBySignal, k)),
            Got::TimedOut => return Ok((Outcome::ServoStoppedAnswering, k)),
            Got::Vanished => return Ok((Outcome::ServoVanished, k)),
            Got::Command(..) | Got::Miss => {}
        }

        // 4. Apply, or hold.
        let (applied, miss, arrival_ns, rtt_ns) = match got {
            Got::Command(c, at) if c.u_vcm_v.is_finite() && c.u_pzt_v.is_finite() => {
                counts.answered += 1;
                last_answered = Some(k);
                let a = drive.step(c.u_vcm_v, c.u_pzt_v);
                (a, false, at, at.saturating_sub(published_ns))
            }
            Got::Command(_, at) => {
                counts.rejected += 1;
                counts.missed += 1;
                let (v, p) = drive.held_command_v();
                (drive.step(v, p), true, at, 0)
            }
            _ => {
                counts.missed += 1;
                let (v, p) = drive.held_command_v();
                (drive.step(v, p), true, 0, 0)
            }
        };
        counts.ticks += 1;

        // 5. Publish the truth, record.
        let truth = PlantTruth {
            seq: k,
            t_s: s.t_s,
            y_um: s.y_um,
            yv_um: s.yv_um,
            yp_um: s.yp_um,
            d_um: s.d_um,
            y_meas_um: s.y_meas_um,
            u_vcm_applied_v: applied.u_vcm_v,
            u_pzt_applied_v: applied.u_pzt_v,
            deadline_ns,
            wake_ns,
            lateness_ns,
            published_ns,
            command_arrival_ns: arrival_ns,
            round_trip_ns: rtt_ns,
            misses_total: counts.missed,
            late_commands_total: counts.late,
            miss: miss as u32,
            clock,
        };
        ports.publish_truth(truth)?;
        if tracing {
            trace.push(truth);
        }
        lateness.saturating_record(lateness_ns.max(0) as u64);
        if !miss {
            round_trip.saturating_record(rtt_ns);
        }
        if vanished {
            return Ok((Outcome::ServoVanished, k));
        }
        k += 1;
        if last {
            return Ok((Outcome::Completed, k));
        }
        if stop.load(Ordering::Relaxed) {
            return Ok((Outcome::StoppedBySignal, k));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts() -> RunOptions {
        RunOptions::new(Instance::new("unit").unwrap())
    }

    fn err(o: &RunOptions) -> String {
        o.validate().unwrap_err().to_string()
    }

    #[test]
    fn the_defaults_are_valid_and_unbounded() {
        let o = opts();
        o.validate().unwrap();
        assert_eq!(o.samples().unwrap(), None);
        let p = o.plan().unwrap();
        assert_eq!((p.ts_ns, p.td_ns), (25_000, 10_000));
        assert_eq!(p.spin_margin_ns, 50_000);
        assert_eq!(p.peer_timeout_ns, 10_000_000_000);
        assert_eq!(p.trace_capacity, 0, "no --trace, no buffer");
    }

    #[test]
    fn every_range_is_checked_and_named() {
        let mut o = opts();
        o.spin_margin_us = 30_000;
        assert_eq!(err(&o), "--spin-margin-us 30000 is outside 0..=25000");
        let mut o = opts();
        o.length = RunLength::Samples(0);
        assert!(
            err(&o).starts_with("--samples 0 is outside 1..="),
            "{}",
            err(&o)
        );
        for bad in [-1.0, 0.0, f64::NAN, f64::INFINITY, 2e6] {
            let mut o = opts();
            o.length = RunLength::DurationS(bad);
            assert!(err(&o).starts_with("--duration-s"), "{}", err(&o));
        }
        let mut o = opts();
        o.length = RunLength::DurationS(1e-6);
        assert!(err(&o).contains("half a sample period"), "{}", err(&o));
        for bad in [0.0, -1.0, 3601.0, f64::NAN] {
            let mut o = opts();
            o.peer_timeout_s = bad;
            assert!(err(&o).starts_with("--peer-timeout-s"), "{}", err(&o));
        }
        let mut o = opts();
        o.trace = Some("t.csv".into());
        o.trace_capacity = Some(0);
        assert!(
            err(&o).starts_with("--trace-capacity 0 is outside"),
            "{}",
            err(&o)
        );
        let mut o = opts();
        o.rt.priority = Some(0);
        assert_eq!(err(&o), "--priority 0 is outside 1..=99");
        let mut o = opts();
        o.rt.cpu = Some(100_000);
        assert!(
            err(&o).starts_with("--cpu 100000 is outside 0..="),
            "{}",
            err(&o)
        );
        for e in [
            NodeError::range("--samples", 0, ""),
            opts_with_td(0.0).validate().unwrap_err(),
        ] {
            assert_eq!(e.exit_code(), EXIT_BAD_INPUT);
        }
    }

    fn opts_with_td(td_s: f64) -> RunOptions {
        let mut o = opts();
        o.drive.timing.td_s = td_s;
        o
    }

    #[test]
    fn a_duration_becomes_whole_samples_and_a_trace_fits_the_run() {
        let mut o = opts();
        o.length = RunLength::DurationS(0.25);
        o.trace = Some("t.csv".into());
        let p = o.plan().unwrap();
        assert_eq!(p.samples, Some(10_000));
        assert_eq!(p.trace_capacity, 10_000);
        o.length = RunLength::Unbounded;
        assert_eq!(o.plan().unwrap().trace_capacity, 4_000_000);
        o.trace_capacity = Some(7);
        assert_eq!(o.plan().unwrap().trace_capacity, 7);
        o.trace_capacity = None;
        o.length = RunLength::Samples(TRACE_CAPACITY_MAX + 1);
        assert!(err(&o).contains("--trace-capacity"), "{}", err(&o));
    }

    #[test]
    fn timing_must_be_whole_nanoseconds_and_realtime_needs_a_delay() {
        let e = err(&opts_with_td(0.0));
        assert!(
            e.starts_with("timing.td_s: 0 leaves the servo no time"),
            "{e}"
        );
        let mut o = opts_with_td(0.0);
        o.clock = ClockMode::Lockstep;
        o.validate().unwrap();
        let e = err(&opts_with_td(10.5e-9));
        assert!(e.contains("whole number of nanoseconds"), "{e}");
        let mut o = opts();
        o.drive.timing.ts_s = 5.0;
        assert!(err(&o).starts_with("timing.ts_s"), "{}", err(&o));
    }

    #[test]
    fn result_files_must_have_a_folder_to_go_to() {
        let mut o = opts();
        o.trace = Some("/nonexistent-plant-node-dir/t.csv".into());
        assert_eq!(
            err(&o),
            "--trace /nonexistent-plant-node-dir/t.csv: folder /nonexistent-plant-node-dir \
             does not exist"
        );
        let mut o = opts();
        o.summary = Some(std::env::temp_dir());
        assert!(err(&o).starts_with("--summary "), "{}", err(&o));
        assert!(
            err(&o).ends_with("is a folder: give a file name"),
            "{}",
            err(&o)
        );
        let mut o = opts();
        o.summary = Some("summary-in-the-working-dir.json".into());
        o.validate().unwrap();
    }

    #[test]
    fn a_touched_histogram_starts_empty() {
        let h = new_histogram().unwrap();
        assert!(h.is_empty());
        assert_eq!(LatencyStats::of(&h).count, 0);
    }
}
