//! `summary.json`: every figure of a recorded run, with the machine, the versions and
//! the definitions.

use node_runtime::host;
use std::path::Path;

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use super::{
    io_err, LinuxCncBar, ReportError, TimingStats, Tracking, HDRHISTOGRAM_VERSION,
    ICEORYX2_VERSION, PLOTTERS_VERSION, SUMMARY_FORMAT,
};
use crate::recorder::Counts;
use crate::trace::SeekRecord;

/// The machine a run was recorded on, as the runtime describes it
/// ([`node_runtime::host`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Machine {
    /// `model name` of the first CPU in /proc/cpuinfo (`unknown CPU` where it has none).
    pub cpu_model: String,
    /// CPUs online.
    pub cores: usize,
    /// `Linux` and the kernel release (`/proc/sys/kernel/osrelease`).
    pub kernel: String,
    /// The architecture.
    pub arch: String,
}

/// The machine this process runs on.
pub fn machine() -> Machine {
    Machine {
        cpu_model: host::cpu_model(),
        cores: host::cpus_online(),
        kernel: format!("Linux {}", host::kernel_release()),
        arch: std::env::consts::ARCH.to_string(),
    }
}

/// Versions of what made a run directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Versions {
    /// This crate.
    pub monitor: String,
    /// iceoryx2.
    pub iceoryx2: String,
    /// The hdrhistogram crate.
    pub hdrhistogram: String,
    /// The plotters crate.
    pub plotters: String,
    /// The wire contract.
    pub wire_contract: u32,
    /// The layout of `summary.json`.
    pub summary_format: u32,
}

/// The versions of this build.
pub fn versions() -> Versions {
    Versions {
        monitor: env!("CARGO_PKG_VERSION").to_string(),
        iceoryx2: ICEORYX2_VERSION.to_string(),
        hdrhistogram: HDRHISTOGRAM_VERSION.to_string(),
        plotters: PLOTTERS_VERSION.to_string(),
        wire_contract: wire::CONTRACT_VERSION,
        summary_format: SUMMARY_FORMAT,
    }
}

/// What the recording process knows about the run besides the messages.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunMeta {
    /// The instance recorded.
    pub instance: Option<String>,
    /// A name for the scenario (e.g. the launcher's scenario file).
    pub scenario_name: Option<String>,
    /// When recording started, ISO 8601 UTC.
    pub started_at: Option<String>,
    /// Wall time recorded, s.
    pub duration_s: Option<f64>,
    /// Why recording ended.
    pub end_reason: Option<String>,
    /// How the monitor ran: drain interval, scheduling, what it cost.
    pub monitor: Option<MonitorCost>,
    /// What the monitor sent besides the run directory (`--mcap`, `--plotjuggler`,
    /// `--view-service`); absent when it sent nothing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outputs: Option<MonitorOutputs>,
}

/// What `monitor record` sent while it recorded: the decimated view and where it went.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonitorOutputs {
    /// The view's decimation: one sample every `view_every` ticks.
    pub view_every: u64,
    /// View samples taken (ticks 0, N, 2N, … of which a trace row exists).
    pub view_samples: u64,
    /// The MCAP file, with `--mcap`.
    #[serde(default)]
    pub mcap: Option<McapOutput>,
    /// The UDP stream, with `--plotjuggler`.
    #[serde(default)]
    pub plotjuggler: Option<PlotJugglerOutput>,
    /// The view service, with `--view-service`.
    #[serde(default)]
    pub view_service: Option<ViewServiceOutput>,
}

/// The MCAP file of a recording.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct McapOutput {
    /// Its name in the run directory (`run.mcap`).
    pub file: String,
    /// Its size, bytes.
    pub bytes: u64,
    /// MCAP messages written (frames, view samples, seek requests).
    pub messages: u64,
    /// `bytes` over the loop's time (ticks · Ts), bytes per second of loop.
    pub bytes_per_loop_s: Option<f64>,
}

/// The live stream to PlotJuggler's UDP server.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlotJugglerOutput {
    /// Where it went (`127.0.0.1:9870`).
    pub addr: String,
    /// Samples sent.
    pub samples: u64,
    /// Datagrams sent.
    pub datagrams: u64,
    /// Bytes sent (UDP payload).
    pub bytes: u64,
    /// Sends that failed (nobody listening on a loopback port, a full socket buffer).
    pub send_errors: u64,
}

/// The view service for another desk.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewServiceOutput {
    /// The iceoryx2 service (`hdd-servo/{instance}/view`).
    pub service: String,
    /// Frames published.
    pub frames: u64,
}

/// How the monitor process ran and what it cost.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonitorCost {
    /// Wake-up period, ms.
    pub drain_interval_ms: u64,
    /// Scheduling: policy and nice value as applied (e.g. `SCHED_BATCH nice 0`).
    pub scheduling: String,
    /// CPU affinity as applied.
    pub cpu: String,
    /// Wake-ups (drains).
    pub wakeups: u64,
    /// Wake-ups brought forward because a buffer was more than a quarter full.
    pub short_wakes: u64,
    /// Most messages taken in one drain.
    pub max_messages_per_drain: u64,
    /// Longest drain (receive and record), µs.
    pub max_drain_us: f64,
    /// CPU time of the monitor process (user + system), s.
    pub cpu_time_s: f64,
    /// `cpu_time_s` over the wall time, %.
    pub cpu_pct: f64,
    /// Voluntary context switches of the monitor (its sleeps).
    pub voluntary_context_switches: i64,
    /// Involuntary context switches (it was preempted).
    pub involuntary_context_switches: i64,
}

/// The scenario as the monitor saw it (the launcher's scenario is `launch::scenario::Scenario`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSeen {
    /// The name given on the command line, if any.
    pub name: Option<String>,
    /// `realtime`, `lockstep`, or `unknown` (no sample seen).
    pub clock: String,
    /// Sample period, s.
    pub ts_s: f64,
    /// The configured period, s, when the plant's differs from it.
    pub configured_ts_s: Option<f64>,
    /// The plant's computation delay Td, s.
    pub td_s: Option<f64>,
    /// Samples the run was expected to have.
    pub expected_samples: Option<u64>,
    /// Whether the plant's last sample (FLAG_LAST) was seen.
    pub saw_last_sample: bool,
    /// Whether the monitor listened before the plant started, so that the ticks before
    /// the first one it received count as its loss.
    pub monitor_listened_from_tick_0: bool,
    /// The seek requests seen, as sent.
    pub seek_requests: Vec<SeekRecord>,
}

/// The loop's accounting, from the nodes' own counters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopAccounting {
    /// Ticks.
    pub ticks: u64,
    /// Ticks answered in time: `ticks − deadline_misses`.
    pub answered: u64,
    /// Deadline misses.
    pub deadline_misses: u64,
    /// `deadline_misses / ticks`, %.
    pub miss_pct: f64,
    /// Commands dropped as stale by the plant.
    pub late_commands: u64,
    /// Samples the servo skipped.
    pub servo_skipped_samples: u64,
}

/// `summary.json`: write it with [`write_run_dir`](super::write_run_dir), read it with
/// [`read_summary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    /// Layout version.
    pub format: u32,
    /// Instance, times, end reason, the monitor's cost.
    pub run: RunMeta,
    /// The scenario.
    pub scenario: ScenarioSeen,
    /// The machine.
    pub machine: Machine,
    /// The versions.
    pub versions: Versions,
    /// Definition of every timing figure, by name.
    pub definitions: BTreeMap<String, String>,
    /// The loop's accounting.
    #[serde(rename = "loop")]
    pub loop_: LoopAccounting,
    /// Every count (the loop's and the monitor's own loss per topic).
    pub counts: Counts,
    /// Messages the monitor lost over every topic (not the loop's: see `loop`).
    pub monitor_lost_total: u64,
    /// Timing statistics, by figure name.
    pub timing: BTreeMap<String, TimingStats>,
    /// Our jitter beside LinuxCNC's bar.
    pub linuxcnc_bar: LinuxCncBar,
    /// Seeks and track following.
    pub tracking: Tracking,
    /// The files of the run directory.
    pub files: Vec<String>,
}

/// Reads the `summary.json` at `path` as the monitor wrote it.
///
/// Every field is read as the type it was written from: a field missing, renamed or
/// added, or a value of the wrong type, is an error naming it (and its line), never a
/// silent 0; a summary of another layout ([`Summary::format`]) is refused before its
/// fields are read.
///
/// # Errors
/// [`ReportError::Io`] when the file cannot be read, [`ReportError::Summary`] (with the
/// path and the reason) when it is not this monitor's summary.
pub fn read_summary(path: &Path) -> Result<Summary, ReportError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let bad = |reason: String| ReportError::Summary {
        path: path.to_path_buf(),
        reason,
    };
    /// The layout version alone, whatever else the file holds.
    #[derive(Deserialize)]
    struct Format {
        format: u32,
    }
    let Format { format } =
        serde_json::from_str(&text).map_err(|e| bad(format!("no summary format: {e}")))?;
    if format != SUMMARY_FORMAT {
        return Err(bad(format!(
            "summary format {format}; this monitor reads format {SUMMARY_FORMAT} (record the run again, or read it with the monitor that wrote it)"
        )));
    }
    serde_json::from_str(&text).map_err(|e| bad(e.to_string()))
}
