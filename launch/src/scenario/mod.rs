//! Scenario files: what one run of the servo against the drive is made of.
//!
//! A scenario (TOML, every key checked, unknown keys refused) names the drive and the
//! controller, the clock (`realtime` or `lockstep`), the transport (`ipc`: separate
//! processes over iceoryx2; `inproc`: the in-process runner), a seek schedule in sample
//! time, track-following stretches, the run length, the seed, CPU placement and
//! real-time knobs, and where the run directory goes. `launch/scenarios/default.toml` is
//! the documented example; [`Scenario::default_scenario`] is that file.
//!
//! Paths inside a scenario are relative to the scenario file; `"paper"` names the
//! built-in drive or controller of the paper.
//!
//! The schema is here; its one pass of checks, section by section, with the dotted key
//! names in one place, is in `scenario/check.rs` (the `[safety]` table's own checks are in
//! [`crate::safety`]).

use std::path::{Path, PathBuf};

mod check;

use node_runtime::config_file::{self, TomlError};
use plant_node::DriveConfig;
use serde::{Deserialize, Serialize};
use servo_node::{ControllerConfig, Mode};
use wire::SeekRequest;

/// The default scenario, as shipped (`launch/scenarios/default.toml`).
pub const DEFAULT_SCENARIO_TOML: &str = include_str!("../../scenarios/default.toml");

pub use node_runtime::{ClockMode, WaitMode};

/// Where the controller and the drive run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Transport {
    /// Separate processes exchanging every sample over iceoryx2 shared memory.
    Ipc,
    /// One process, the in-process runner (lockstep only).
    Inproc,
}

/// One seek of the schedule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeekEntry {
    /// The sample at which the new reference takes effect.
    pub at_sample: u64,
    /// The new absolute reference, µm (the seek length is the change from the previous).
    pub yr_um: f64,
}

/// A stretch of track following whose PES is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stretch {
    /// First sample of the stretch.
    pub from_sample: u64,
    /// One past the last sample.
    pub to_sample: u64,
}

/// Real-time settings of the nodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RealtimeConfig {
    /// The plant sleeps until this long before each deadline, then spins, µs.
    #[serde(default = "default_spin_margin_us")]
    pub spin_margin_us: u32,
    /// The plant gives its CPU up between ticks until this long before each deadline,
    /// µs (none: it never yields); for the monitor on the plant's CPU.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yield_margin_us: Option<u32>,
    /// How the servo waits for samples (and the plant for commands).
    #[serde(default = "default_wait")]
    pub wait: WaitMode,
    /// mlockall in both nodes.
    #[serde(default)]
    pub lock_memory: bool,
    /// SCHED_FIFO priority of both nodes (1–99); none: the normal scheduler.
    #[serde(default)]
    pub priority: Option<i32>,
}

fn default_spin_margin_us() -> u32 {
    50
}
fn default_wait() -> WaitMode {
    WaitMode::Spin
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            spin_margin_us: default_spin_margin_us(),
            yield_margin_us: None,
            wait: default_wait(),
            lock_memory: false,
            priority: None,
        }
    }
}

/// CPU placement of the processes (none: wherever the scheduler puts them).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CpuConfig {
    /// CPU of the plant-node.
    pub plant: Option<usize>,
    /// CPU of the servo-node.
    pub servo: Option<usize>,
    /// CPU of the monitor.
    pub monitor: Option<usize>,
    /// CPU of the board emulator of a `[bridge]` run (the bridge takes `plant`'s).
    #[serde(default)]
    pub board: Option<usize>,
}

/// The monitor process of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonitorConfig {
    /// Start `monitor record` beside the nodes (ipc only).
    #[serde(default)]
    pub enabled: bool,
    /// Track pitch for the write-settle window, nm. Optional: the drive has one pitch,
    /// the controller's `write_gate.track_pitch_um` (default 0.25 µm, assumed: the paper
    /// gives none); a value here must be the same.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub track_pitch_nm: Option<f64>,
    /// How often the monitor wakes to drain its buffers, ms.
    #[serde(default = "default_drain_interval_ms")]
    pub drain_interval_ms: u32,
    /// The monitor's scheduling class: `"batch"` (SCHED_BATCH, the default: its
    /// wake-ups never preempt a running node), `"other"` or `"idle"`.
    #[serde(default)]
    pub sched: monitor::cli::Sched,
    /// The monitor's nice value, −20 … 19 (below 0 needs privilege).
    #[serde(default)]
    pub nice: i32,
    /// Also write the run as an MCAP file, `monitor/run.mcap` (`monitor record --mcap`).
    #[serde(default)]
    pub mcap: bool,
    /// The MCAP file's chunk compression: `"none"` (the default) or `"lz4"`.
    #[serde(default)]
    pub mcap_compression: monitor::cli::McapCompression,
    /// Stream the decimated view live to PlotJuggler's UDP server at this address
    /// (`"127.0.0.1:9870"`, its default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plotjuggler: Option<String>,
    /// Publish the decimated view on `hdd-servo/INSTANCE/view` for another desk.
    #[serde(default)]
    pub view_service: bool,
    /// The view's decimation: one sample every N ticks (1 … 4000).
    #[serde(default = "default_view_every")]
    pub view_every: u64,
}

fn default_view_every() -> u64 {
    monitor::view::DEFAULT_VIEW_EVERY
}

fn default_drain_interval_ms() -> u32 {
    10
}

impl Default for MonitorConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            track_pitch_nm: None,
            drain_interval_ms: default_drain_interval_ms(),
            sched: monitor::cli::Sched::default(),
            nice: 0,
            mcap: false,
            mcap_compression: monitor::cli::McapCompression::default(),
            plotjuggler: None,
            view_service: false,
            view_every: default_view_every(),
        }
    }
}

/// A scenario as written in its file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name of the scenario; also the default instance name.
    pub name: String,
    /// iceoryx2 instance name (default: `name`).
    #[serde(default)]
    pub instance: Option<String>,
    /// `realtime` or `lockstep`.
    pub clock: ClockMode,
    /// `ipc` or `inproc`.
    #[serde(default = "default_transport")]
    pub transport: Transport,
    /// Seed of the drive's disturbances.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Run length in samples.
    pub samples: u64,
    /// `"paper"` or a drive file (TOML, relative to the scenario).
    #[serde(default = "paper")]
    pub drive: String,
    /// `"paper"` or a controller file (TOML, relative to the scenario).
    #[serde(default = "paper")]
    pub controller: String,
    /// Overrides the controller file's mode.
    #[serde(default)]
    pub mode: Option<Mode>,
    /// The drive is quiet (no runout, force or sensor noise) before this sample, so
    /// that the ±5 % settling of small seeks means what it means in the paper's Table I.
    #[serde(default)]
    pub disturbances_from_sample: u64,
    /// Parent of the run directory (relative to the current directory).
    #[serde(default = "default_output_dir")]
    pub output_dir: PathBuf,
    /// The seek schedule, in increasing `at_sample`.
    #[serde(default)]
    pub seek: Vec<SeekEntry>,
    /// Track-following stretches to evaluate.
    #[serde(default)]
    pub track_following: Vec<Stretch>,
    /// Real-time knobs.
    #[serde(default)]
    pub realtime: RealtimeConfig,
    /// CPU placement.
    #[serde(default)]
    pub cpu: CpuConfig,
    /// The monitor.
    #[serde(default)]
    pub monitor: MonitorConfig,
    /// The drive's safe output and what happens when the servo exits.
    #[serde(default)]
    pub safety: crate::safety::SafetyConfig,
    /// The plant swapped for a board behind a UDP link (bridge-node and a board or the
    /// board emulator), with its link delay D; absent: the emulated drive (plant-node).
    #[serde(default)]
    pub bridge: Option<crate::bridge::BridgeConfig>,
    /// The servo is an external program (`[servo] command = [...]`, any language that
    /// speaks `crates/wire/CONTRACT.md`); absent: servo-node with `controller`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub servo: Option<crate::servo::ServoConfig>,
}

fn default_transport() -> Transport {
    Transport::Ipc
}
fn default_seed() -> u64 {
    1
}
fn paper() -> String {
    Source::PAPER.into()
}
fn default_output_dir() -> PathBuf {
    PathBuf::from("runs")
}

/// The most seeks a schedule may hold (the servo's queue).
pub const MAX_SEEKS: usize = 256;
/// The longest run, in samples (one hour at 40 kHz).
pub const MAX_SAMPLES: u64 = 144_000_000;
/// The largest reference magnitude accepted, µm (a 2.5-inch platter's stroke is about
/// 25 mm; a seek schedule beyond that is a typo).
pub const MAX_REFERENCE_UM: f64 = 30_000.0;

/// A loaded, checked scenario with its drive and controller resolved.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file as written.
    pub file: ScenarioFile,
    /// The instance name.
    pub instance: wire::Instance,
    /// The drive.
    pub drive: DriveConfig,
    /// Where the drive came from (`paper` or a path), for the nodes' command lines.
    pub drive_source: Source,
    /// The controller, mode applied.
    pub controller: ControllerConfig,
    /// Where the controller came from.
    pub controller_source: Source,
    /// The external servo of a `[servo]` table, checked (its program found); `None`:
    /// servo-node runs `controller`. The controller file still gives the loop's timing
    /// (checked against the drive's) and the write gate's track pitch.
    pub servo: Option<crate::servo::ExternalServo>,
}

/// Where a configuration comes from: `paper` or a file (the one type of node-runtime).
pub use node_runtime::config_file::Source;

/// Why a scenario was refused.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Not valid TOML, or not the schema.
    /// The error keeps the file, the line and the column.
    #[error("{0}")]
    Parse(#[source] TomlError),
    /// A value outside its range.
    #[error("{path}: `{field}` = {value}: {allowed}")]
    Field {
        /// The file.
        path: PathBuf,
        /// The dotted key.
        field: String,
        /// The value found.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// The drive or controller file referred to is refused.
    #[error("{path}: `{field}` ({file}): {message}")]
    Referenced {
        /// The scenario file.
        path: PathBuf,
        /// `drive` or `controller`.
        field: &'static str,
        /// The file it names (or the built-in name).
        file: PathBuf,
        /// What is wrong with it.
        message: String,
    },
}

impl Scenario {
    /// The default scenario (the shipped `launch/scenarios/default.toml`).
    pub fn default_scenario() -> Result<Scenario, ScenarioError> {
        Scenario::from_toml_str(
            DEFAULT_SCENARIO_TOML,
            Path::new("launch/scenarios/default.toml"),
            Path::new("."),
        )
    }

    /// Loads and checks a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        Scenario::from_toml_str(&text, path, base)
    }

    /// Parses and checks a scenario; `path` is only for messages, `base` resolves the
    /// drive and controller paths.
    pub fn from_toml_str(text: &str, path: &Path, base: &Path) -> Result<Scenario, ScenarioError> {
        let file: ScenarioFile =
            config_file::parse_str(text, Some(path)).map_err(ScenarioError::Parse)?;
        Scenario::from_file(file, path, base)
    }

    /// Checks a parsed scenario, section by section (`scenario/check.rs`); the first refusal
    /// is the one reported.
    pub fn from_file(
        file: ScenarioFile,
        path: &Path,
        base: &Path,
    ) -> Result<Scenario, ScenarioError> {
        let f = check::Fields { path };
        let instance = check::instance(&file, f)?;
        check::run_length_and_clock(&file, f)?;
        check::seeks(&file, f)?;
        check::track_following(&file, f)?;
        check::realtime(&file.realtime, f)?;
        check::monitor(&file.monitor, file.transport, f)?;
        file.safety
            .check(file.clock)
            .map_err(|(k, v, a)| f.err(&k, v, a))?;
        let (mut drive, drive_source) = check::drive(&file, path, base)?;
        let (mut controller, controller_source) = check::controller(&file, path, base)?;
        if let Some(mode) = file.mode {
            controller.mode = mode;
        }
        if let Some(b) = &file.bridge {
            b.check().map_err(|(k, v, a)| f.err(&k, v, a))?;
            // The controller is told the link's delay: its prediction spans Td + D·Ts.
            controller.timing.delay_periods = b.delay_periods;
        }
        check::track_pitch(&file.monitor, &controller, f)?;
        check::drive_with_safety(&file, &mut drive, &drive_source, path)?;
        let servo = check::external_servo(&file, &instance, base, f)?;
        Ok(Scenario {
            file,
            instance,
            drive,
            drive_source,
            controller,
            controller_source,
            servo,
        })
    }

    /// The track pitch, nm: the controller's write gate's (the monitor's write-settle
    /// window uses the same).
    pub fn track_pitch_nm(&self) -> f64 {
        self.controller.write_gate.track_pitch_um * 1e3
    }

    /// The sample period, s.
    pub fn ts_s(&self) -> f64 {
        self.drive.timing.ts_s
    }
}

impl ScenarioFile {
    /// The file as `launch run FILE --transport inproc --clock lockstep` runs it: in
    /// process, in simulated time, without a monitor process (the monitor records an
    /// ipc run). Check the result with [`Scenario::from_file`]. The Python package's
    /// in-process runs take every scenario this way.
    pub fn in_process(mut self) -> ScenarioFile {
        self.transport = Transport::Inproc;
        self.clock = ClockMode::Lockstep;
        self.monitor.enabled = false;
        self
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Scenario, ScenarioError> {
        Scenario::from_toml_str(text, Path::new("t.toml"), Path::new("."))
    }

    const MINIMAL: &str = "name = \"t\"\nclock = \"lockstep\"\nsamples = 1000\n";

    #[test]
    fn every_shipped_scenario_runs_in_process_with_its_own_schedule() {
        for name in ["default", "lockstep", "tuned-host", "bridge"] {
            let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
            let path = dir.join(format!("{name}.toml"));
            let s = Scenario::load(&path).unwrap();
            let inproc = Scenario::from_file(s.file.clone().in_process(), &path, &dir)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(inproc.file.transport, Transport::Inproc);
            assert_eq!(inproc.file.clock, ClockMode::Lockstep);
            assert!(!inproc.file.monitor.enabled);
            assert_eq!(seek_requests(&inproc), seek_requests(&s), "{name}");
            assert_eq!(inproc.controller, s.controller, "{name}");
        }
    }

    #[test]
    fn the_default_scenario_loads() {
        let s = Scenario::default_scenario().unwrap();
        assert_eq!(s.file.clock, ClockMode::Realtime);
        assert_eq!(s.file.transport, Transport::Ipc);
        let lengths: Vec<f64> = s
            .file
            .seek
            .iter()
            .scan(0.0, |prev, e| {
                let l = e.yr_um - *prev;
                *prev = e.yr_um;
                Some(l)
            })
            .collect();
        assert_eq!(lengths, vec![0.5, 2.0, 5.0, 10.0]);
        assert!(!s.file.track_following.is_empty());
    }

    #[test]
    fn every_shipped_scenario_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                Scenario::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                n += 1;
            }
        }
        assert!(n >= 2, "default.toml and lockstep.toml at least");
        let ls = Scenario::load(&dir.join("lockstep.toml")).unwrap();
        assert_eq!(ls.file.clock, ClockMode::Lockstep);
        // The tuned host's placement: plant, servo and monitor each on a core of its own,
        // the nodes under SCHED_FIFO; otherwise the default run.
        let t = Scenario::load(&dir.join("tuned-host.toml")).unwrap();
        let c = &t.file.cpu;
        assert_eq!((c.plant, c.servo, c.monitor), (Some(2), Some(3), Some(1)));
        assert!(t.file.realtime.priority.is_some());
        let d = Scenario::default_scenario().unwrap();
        assert_eq!(
            (t.file.samples, t.file.seek.len()),
            (d.file.samples, d.file.seek.len())
        );
    }

    #[test]
    fn a_minimal_scenario_takes_the_paper_defaults() {
        let s = parse(MINIMAL).unwrap();
        assert_eq!(s.instance.as_str(), "t");
        assert_eq!(s.drive_source, Source::paper());
        assert_eq!(s.controller.mode, Mode::Proposed);
        assert_eq!(s.file.seed, 1);
    }

    #[test]
    fn every_bad_value_is_refused_naming_its_key() {
        let cases = [
            ("samples = 1000", "samples = 0", "samples"),
            ("samples = 1000", "samples = 1000\n[[seek]]\nat_sample = 1000\nyr_um = 1.0", "seek[0].at_sample"),
            (
                "samples = 1000",
                "samples = 1000\n[[seek]]\nat_sample = 10\nyr_um = 1.0\n[[seek]]\nat_sample = 10\nyr_um = 2.0",
                "seek[1].at_sample",
            ),
            ("samples = 1000", "samples = 1000\n[[seek]]\nat_sample = 1\nyr_um = nan", "seek[0].yr_um"),
            ("samples = 1000", "samples = 1000\n[[track_following]]\nfrom_sample = 5\nto_sample = 5", "track_following[0]"),
            ("samples = 1000", "samples = 1000\n[realtime]\nspin_margin_us = 30000", "realtime.spin_margin_us"),
            ("samples = 1000", "samples = 1000\n[realtime]\nyield_margin_us = 30000", "realtime.yield_margin_us"),
            ("samples = 1000", "samples = 1000\n[realtime]\npriority = 100", "realtime.priority"),
            ("samples = 1000", "samples = 1000\ninstance = \"a/b\"", "instance"),
            ("clock = \"lockstep\"", "clock = \"realtime\"\ntransport = \"inproc\"", "transport"),
            ("samples = 1000", "samples = 1000\n[monitor]\nenabled = true\nview_every = 0", "monitor.view_every"),
            ("samples = 1000", "samples = 1000\n[monitor]\nenabled = true\nplotjuggler = \"localhost\"", "monitor.plotjuggler"),
            ("samples = 1000", "samples = 1000\n[monitor]\nmcap = true", "monitor.enabled"),
            ("samples = 1000", "samples = 1000\n[monitor]\nenabled = true\nmcap_compression = \"zstd\"", "mcap_compression"),
        ];
        for (from, to, key) in cases {
            let text = MINIMAL.replace(from, to);
            let e = parse(&text).expect_err(key).to_string();
            assert!(e.contains(key), "{key}: {e}");
        }
    }

    #[test]
    fn unknown_keys_and_missing_files_are_refused() {
        let e = parse(&format!("{MINIMAL}speed = 3\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("speed"), "{e}");
        let e = parse(&format!("{MINIMAL}drive = \"no/such.toml\"\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("drive") && e.contains("no/such.toml"), "{e}");
    }
}
