//! `monitor record`: subscribe to an instance, record every message, write the run
//! directory.
//!
//! The drain loop (when it wakes, how it drains, when it ends) is `src/cli/drain.rs`;
//! this file holds the command line, its checks, and the setup and the end of a
//! recording around that loop. Its tests are in `tests/it/recording`.
//!
//! # How it is scheduled
//!
//! By default the process runs as `SCHED_BATCH` at nice 0. A batch task does not
//! preempt a running one when it wakes: it waits for the scheduler's next decision, so
//! its wake-ups land on scheduler ticks instead of anywhere in a period. Recording
//! 40 000 ticks a second (4 messages each) takes the monitor 1–4 % of a core, far below
//! its fair share, so its nice value does not change what it takes from the loop in
//! real time; it decides only who gives way when the monitor needs more than its share.
//! At nice 19 (1.4 % of a core against one busy task) the monitor starved on a loaded
//! machine and lost 70 % of the messages, where nice 10 and nice 0 lost none with the
//! same CPU time (`examples/monitor_cost.rs` measures this); nice 0 also lets it keep up
//! with a lockstep run, where the nodes spin many times faster than 40 kHz and
//! preempting them costs simulated time only, never a deadline. A monitor that falls
//! behind loses its oldest messages (safe overflow) and counts them; the loop never
//! waits for it.
//!
//! A little over 600 lines: about 580 of the recording's setup and end and 60 of unit
//! tests of its argument checks. The drain loop already has its own file; what is left
//! shares one recorder state from the subscription to the last file written.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::SystemTime;

use loop_ipc::services::{create_node, RECORDER_BUFFER};
use loop_ipc::{RecorderPorts, ViewPublisher};
use node_runtime::clock::monotonic_ns;
use node_runtime::RtArgs;
use node_shell::NodeArgs;
use wire::Instance;

use super::drain::{Drain, DrainStats, EndWatch};
use super::mcap_log::MCAP_FILE;
use super::outputs::{OutputConfig, Outputs};
pub use super::sched::Sched;
use super::sched::{apply_scheduling, rusage};
use super::udp::DEFAULT_PLOTJUGGLER_ADDR;
use super::CliError;
use crate::recorder::{Recorder, RecorderConfig, Recording, MAX_EXPECTED_SAMPLES};
use crate::report::{
    write_run_dir, MonitorCost, MonitorOutputs, ReportOptions, RunMeta, SeqRange,
    DEFAULT_TRACK_PITCH_NM, DEFAULT_TRACK_WINDOW_FRACTION,
};
use crate::view::{DEFAULT_VIEW_EVERY, MAX_VIEW_EVERY};

/// The flags of `monitor record`: the command line itself (clap parses it,
/// [`RecordArgs::to_args`] writes it back, so a launcher builds the monitor's arguments
/// from typed options).
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct RecordArgs {
    /// The node flags every loop node shares (`--instance`: the loop to record;
    /// `--peer-timeout-s`: give up, exit 3, when no plant has published samples within
    /// it; `--quiet`: no status line on stderr).
    #[command(flatten)]
    pub node: MonitorNodeArgs,
    /// Run directory to write (created; files in it are replaced).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Nominal sample period, s: one interval histogram per round(1/ts) ticks; the
    /// plant's own period, from its samples, replaces it for the jitter.
    #[arg(
        long,
        default_value_t = 25e-6,
        allow_negative_numbers = true,
        value_name = "S"
    )]
    pub ts_s: f64,
    /// Track pitch, nm, for the track-pitch settling window (±10 % of it). An
    /// assumption: the paper gives none.
    #[arg(long, default_value_t = DEFAULT_TRACK_PITCH_NM, allow_negative_numbers = true, value_name = "NM")]
    pub track_pitch_nm: f64,
    /// A track-following stretch FROM:TO (sample numbers, TO excluded), for PES
    /// statistics, PSD and the runout split; repeatable. Default: the whole record
    /// without seeks, else each seek's record from its settling on.
    #[arg(long, value_name = "FROM:TO")]
    pub track_following: Vec<SeqRange>,
    /// Servo sectors per revolution, for the repeatable/non-repeatable split (RPE
    /// peak-to-peak, NRPE 3σ).
    #[arg(long, value_name = "N")]
    pub samples_per_rev: Option<usize>,
    /// The sample from which the drive's runout and noise act (the plant's option of
    /// the same name): a seek that starts before it on the quiet drive has its record
    /// end there, as the launcher's report does.
    #[arg(long, value_name = "N")]
    pub disturbances_from_sample: Option<u64>,
    /// Wake-up period, ms: at most half the time the 4096-message buffers cover
    /// (51 ms at 40 kHz).
    #[arg(long, default_value_t = 10, value_name = "MS")]
    pub drain_interval_ms: u64,
    /// Real time: give the CPU up (sched_yield) after every N messages of a drain
    /// (0..=4096; 0, the default: never). Only for a CPU shared with a node that yields
    /// back between its ticks (plant-node --yield-margin-us; the launcher sets
    /// SHARED_CPU_YIELD_EVERY then): beside a node that spins, a monitor that yields
    /// waits a scheduler slice for each turn and loses messages.
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub yield_every: u64,
    /// Nice value of the monitor process (−20 … 19; below 0 needs privilege).
    #[arg(
        long,
        default_value_t = 0,
        allow_negative_numbers = true,
        value_name = "N"
    )]
    pub nice: i32,
    /// Scheduling policy.
    #[arg(long, value_enum, default_value_t = Sched::Batch)]
    pub sched: Sched,
    /// Pin the monitor to this CPU.
    // The one real-time knob of the nodes' `RtArgs` that suits a reader, checked and
    // applied by the runtime. `RtArgs` is not flattened here: its `--priority`
    // (SCHED_FIFO) would put the monitor above the loop it must never slow, against
    // `--sched`/`--nice`; and it needs no `--lock-memory`: a page fault of the monitor
    // costs the monitor, never the loop.
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// Samples the run will have: the trace is reserved for them up front, and the
    /// status line shows the progress toward them.
    #[arg(long, value_name = "N")]
    pub expect_samples: Option<u64>,
    /// A name for the scenario, copied into summary.json (e.g. the launcher's scenario
    /// file).
    #[arg(long, value_name = "TEXT")]
    pub scenario: Option<String>,
    /// Also write the run as an MCAP file, DIR/run.mcap: every message of the loop at
    /// full rate (frames of 40 packed messages per topic), the seek requests, and the
    /// decimated view as JSON (for PlotJuggler, Foxglove, Python's `mcap`).
    #[arg(long)]
    pub mcap: bool,
    /// The MCAP file's chunk compression.
    #[arg(long, value_enum, default_value_t = McapCompression::None, value_name = "HOW")]
    pub mcap_compression: McapCompression,
    /// Stream the decimated view live to PlotJuggler's UDP server at ADDR (JSON arrays
    /// of samples, `t_s` the timestamp field); ADDR defaults to 127.0.0.1:9870.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = DEFAULT_PLOTJUGGLER_ADDR)]
    pub plotjuggler: Option<SocketAddr>,
    /// Publish the decimated view on the iceoryx2 service hdd-servo/INSTANCE/view, in
    /// frames of 40 samples: the service to tunnel to another desk.
    #[arg(long)]
    pub view_service: bool,
    /// The view's decimation (MCAP's /view channel, --plotjuggler, --view-service): one
    /// sample every N ticks, 1..=4000.
    #[arg(long, default_value_t = DEFAULT_VIEW_EVERY, value_name = "N")]
    pub view_every: u64,
}

/// The MCAP file's chunk compression (`--mcap-compression`, a scenario's
/// `monitor.mcap_compression`).
#[derive(
    clap::ValueEnum,
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum McapCompression {
    /// Uncompressed chunks: the least CPU (about 21 MB per second of loop).
    #[default]
    None,
    /// LZ4: about 9 MB per second of loop, for about 1.5 times the monitor's CPU of
    /// `none` (docs/results.md).
    Lz4,
}

impl McapCompression {
    /// The flag's spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            McapCompression::None => "none",
            McapCompression::Lz4 => "lz4",
        }
    }

    fn to_mcap(self) -> Option<mcap::Compression> {
        match self {
            McapCompression::None => None,
            McapCompression::Lz4 => Some(mcap::Compression::Lz4),
        }
    }
}

/// The monitor's node flags (`--instance`, `--peer-timeout-s`, `--quiet`): it waits 60 s
/// for a plant's samples by default.
pub type MonitorNodeArgs = NodeArgs<60>;

impl RecordArgs {
    /// The defaults of `monitor record --instance INSTANCE --out OUT`.
    pub fn new(instance: Instance, out: PathBuf) -> Self {
        Self {
            node: MonitorNodeArgs::new(instance),
            out,
            ts_s: 25e-6,
            track_pitch_nm: DEFAULT_TRACK_PITCH_NM,
            track_following: Vec::new(),
            samples_per_rev: None,
            disturbances_from_sample: None,
            drain_interval_ms: 10,
            yield_every: 0,
            nice: 0,
            sched: Sched::Batch,
            cpu: None,
            expect_samples: None,
            scenario: None,
            mcap: false,
            mcap_compression: McapCompression::None,
            plotjuggler: None,
            view_service: false,
            view_every: DEFAULT_VIEW_EVERY,
        }
    }

    /// The flags that parse back to these options (`monitor record` followed by them).
    pub fn to_args(&self) -> Vec<String> {
        let mut a = self.node.to_args();
        a.extend([
            "--out".into(),
            self.out.display().to_string(),
            "--ts-s".into(),
            format!("{:?}", self.ts_s),
            "--track-pitch-nm".into(),
            format!("{:?}", self.track_pitch_nm),
        ]);
        for t in &self.track_following {
            a.extend([
                "--track-following".into(),
                format!("{}:{}", t.from_seq, t.to_seq),
            ]);
        }
        if let Some(n) = self.samples_per_rev {
            a.extend(["--samples-per-rev".into(), n.to_string()]);
        }
        if let Some(n) = self.disturbances_from_sample {
            a.extend(["--disturbances-from-sample".into(), n.to_string()]);
        }
        a.extend([
            "--drain-interval-ms".into(),
            self.drain_interval_ms.to_string(),
            "--yield-every".into(),
            self.yield_every.to_string(),
            "--nice".into(),
            self.nice.to_string(),
            "--sched".into(),
            self.sched.as_str().into(),
        ]);
        if let Some(c) = self.cpu {
            a.extend(["--cpu".into(), c.to_string()]);
        }
        if let Some(n) = self.expect_samples {
            a.extend(["--expect-samples".into(), n.to_string()]);
        }
        if let Some(t) = &self.scenario {
            a.extend(["--scenario".into(), t.clone()]);
        }
        if self.mcap {
            a.extend([
                "--mcap".into(),
                "--mcap-compression".into(),
                self.mcap_compression.as_str().into(),
            ]);
        }
        if let Some(addr) = self.plotjuggler {
            a.extend(["--plotjuggler".into(), addr.to_string()]);
        }
        if self.view_service {
            a.push("--view-service".into());
        }
        a.extend(["--view-every".into(), self.view_every.to_string()]);
        a
    }

    /// What to send besides the run directory.
    fn outputs(&self) -> OutputConfig {
        OutputConfig {
            mcap: self
                .mcap
                .then(|| (self.out.join(MCAP_FILE), self.mcap_compression.to_mcap())),
            plotjuggler: self.plotjuggler,
            view_every: self.view_every,
        }
    }

    /// The real-time knobs asked for: the CPU only.
    fn rt(&self) -> RtArgs {
        RtArgs {
            cpu: self.cpu,
            ..RtArgs::default()
        }
    }
}

/// The longest drain interval for a period: half the time the recorder buffer covers.
fn max_drain_interval_ms(ts_s: f64) -> u64 {
    ((RECORDER_BUFFER as f64 / 2.0) * ts_s * 1e3)
        .floor()
        .max(1.0) as u64
}

fn validate(a: &RecordArgs) -> Result<(), CliError> {
    let bad = |msg: String| Err(CliError::Usage(msg));
    if !(a.ts_s.is_finite() && (1e-7..=1.0).contains(&a.ts_s)) {
        return bad(format!("--ts-s {} is outside 1e-7..=1 (s)", a.ts_s));
    }
    if !(a.track_pitch_nm.is_finite() && a.track_pitch_nm > 0.0 && a.track_pitch_nm <= 1e6) {
        return bad(format!(
            "--track-pitch-nm {} is outside (0, 1e6] (nm)",
            a.track_pitch_nm
        ));
    }
    let max_ms = max_drain_interval_ms(a.ts_s);
    if !(1..=max_ms).contains(&a.drain_interval_ms) {
        return bad(format!(
            "--drain-interval-ms {} is outside 1..={max_ms} (half of the {RECORDER_BUFFER}-message buffer at Ts = {} s)",
            a.drain_interval_ms, a.ts_s
        ));
    }
    if a.yield_every > YIELD_EVERY_MAX {
        return bad(format!(
            "--yield-every {} is outside 0..={YIELD_EVERY_MAX} (messages; 0: never)",
            a.yield_every
        ));
    }
    if !(-20..=19).contains(&a.nice) {
        return bad(format!("--nice {} is outside -20..=19", a.nice));
    }
    if let Some(n) = a.samples_per_rev {
        if !(2..=100_000_000).contains(&n) {
            return bad(format!("--samples-per-rev {n} is outside 2..=100000000"));
        }
    }
    if let Some(n) = a.expect_samples {
        if !(1..=MAX_EXPECTED_SAMPLES).contains(&n) {
            return bad(format!(
                "--expect-samples {n} is outside 1..={MAX_EXPECTED_SAMPLES}"
            ));
        }
    }
    if !(1..=MAX_VIEW_EVERY).contains(&a.view_every) {
        return bad(format!(
            "--view-every {} is outside 1..={MAX_VIEW_EVERY} (ticks)",
            a.view_every
        ));
    }
    a.rt()
        .validate()
        .map_err(|e| CliError::Usage(e.to_string()))?;
    a.node
        .validate()
        .map_err(|e| CliError::Usage(e.to_string()))?;
    Ok(())
}

/// `--yield-every` for a monitor on the CPU of a plant that yields between its ticks
/// (`--yield-margin-us`): the plant gets the CPU back within about 10 µs (32 messages at
/// about 340 ns) instead of after the whole drain (hundreds of µs). 8 did as well for
/// the plant's lateness at more system calls; 64 let it exceed twice the run without
/// the monitor (`docs/results.md`, "The monitor's cost"). In lockstep the drain never
/// yields (the nodes spin there: a yield would give them the CPU until a scheduler tick).
pub const SHARED_CPU_YIELD_EVERY: u64 = 32;

/// The most messages `--yield-every` may name (a drain's bound per topic is twice the
/// 4096-message buffer; more would never yield).
const YIELD_EVERY_MAX: u64 = 4096;

pub(super) fn record(a: RecordArgs) -> Result<(), CliError> {
    validate(&a)?;
    let inst = a.node.instance.clone();
    // Scheduling first, so that every thread created later (the signal handler's)
    // inherits it.
    let scheduling = apply_scheduling(a.sched, a.nice);
    let rt = node_runtime::rt::apply(&a.rt());
    let stop = node_shell::stop_flag().map_err(|e| CliError::Other(e.to_string()))?;
    if !a.node.quiet {
        eprintln!(
            "monitor: recording instance {inst} into {} ({scheduling}, cpu {}, drain every {} ms)",
            a.out.display(),
            rt.cpu,
            a.drain_interval_ms
        );
    }

    let mut rec = Recorder::new(&RecorderConfig {
        ts_s: a.ts_s,
        expected_samples: a.expect_samples,
        quiet_until_seq: a.disturbances_from_sample.filter(|&n| n > 0),
    })
    .map_err(|e| CliError::Usage(e.to_string()))?;
    let started = Started::now();

    // create_node quiets iceoryx2's own warnings (no config file, …) unless asked for
    // (IOX2_LOG_LEVEL).
    let node = create_node("monitor", &inst)?;
    let ports = RecorderPorts::open(&node, &inst)?;
    // No plant before our subscribers exist: every tick from 0 on is ours to record,
    // and one we miss is lost. (A launcher starts the plant once it sees them.)
    rec.set_listened_from_start(!ports.plant_was_there());
    let view_pub = if a.view_service {
        Some(ViewPublisher::open(&node, &inst)?)
    } else {
        None
    };
    if a.mcap {
        std::fs::create_dir_all(&a.out)
            .map_err(|e| CliError::Other(format!("{}: {e}", a.out.display())))?;
    }
    let mut out = Outputs::open(&a.outputs(), view_pub, &inst)?;

    let mut drain = Drain::new(&ports, &inst, a.drain_interval_ms, a.yield_every);
    let mut end = EndWatch::new(&inst, started.ns, a.node.peer_timeout_s);
    let mut next_status = monotonic_ns() + 1_000_000_000;
    let end_reason = loop {
        let now = drain.wait(&rec);
        let n = drain.turn(&mut rec, &mut out)?;
        let stopped = stop.load(Ordering::Relaxed);
        if let Some(reason) = end.check(&rec, ports.sample.publishers(), n, now, stopped)? {
            break reason;
        }
        if !a.node.quiet && status_due(&mut next_status, now) {
            eprintln!("monitor: {}", rec.live_status().line());
        }
    };
    let drains = drain.stats();
    let recording = rec.finish();
    // The outputs' last pieces (the view service's last frame while its port exists),
    // then the ports go before the (slow) writing.
    let outputs = out.finish(&recording, mcap_meta(&a, &started, &recording))?;
    drop((ports, node));

    let cost = Cost {
        scheduling,
        cpu: rt.cpu.to_string(),
        drains,
    };
    write_run(&a, recording, &started, cost, end_reason, outputs)
}

/// The MCAP file's `run` metadata record: what the file alone cannot say.
fn mcap_meta(a: &RecordArgs, started: &Started, recording: &Recording) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    let mut put = |k: &str, v: String| {
        m.insert(k.to_string(), v);
    };
    put("instance", a.node.instance.to_string());
    if let Some(s) = &a.scenario {
        put("scenario", s.clone());
    }
    put("started_at", crate::hlog::iso8601_utc(started.wall));
    put("ts_ns", ((recording.ts_s * 1e9).round() as u64).to_string());
    if let Some(td) = recording.td_s {
        put("td_ns", ((td * 1e9).round() as u64).to_string());
    }
    put(
        "clock",
        match recording.lockstep {
            Some(true) => "lockstep",
            Some(false) => "realtime",
            None => "unknown",
        }
        .to_string(),
    );
    put("ticks", recording.counts.ticks.to_string());
    put("view_every", a.view_every.to_string());
    put("frame_samples", super::mcap_log::FRAME_SAMPLES.to_string());
    put("wire_contract", wire::CONTRACT_VERSION.to_string());
    put(
        "log_time",
        "simulated time of the (first) tick, k*Ts in ns from tick 0".to_string(),
    );
    m
}

/// Whether the once-a-second status line is due at `now` (then `next` moves a second
/// on, or to a second from now after a longer gap).
fn status_due(next: &mut u64, now: u64) -> bool {
    if now < *next {
        return false;
    }
    *next += 1_000_000_000;
    if *next <= now {
        *next = now + 1_000_000_000;
    }
    true
}

/// When and at what CPU cost so far a recording started.
struct Started {
    wall: SystemTime,
    /// Monotonic ns.
    ns: u64,
    /// [`rusage`] then.
    rusage: (f64, i64, i64),
}

impl Started {
    fn now() -> Self {
        Self {
            wall: SystemTime::now(),
            ns: monotonic_ns(),
            rusage: rusage(),
        }
    }
}

/// How the monitor ran, for the summary's `monitor` section.
struct Cost {
    scheduling: String,
    cpu: String,
    drains: DrainStats,
}

/// The end of a recording: writes the run directory `a.out` of `recording`
/// (summary.json with the monitor's own cost, the trace, the plots), then the closing
/// line on stderr.
fn write_run(
    a: &RecordArgs,
    recording: Recording,
    started: &Started,
    cost: Cost,
    end_reason: &str,
    outputs: Option<MonitorOutputs>,
) -> Result<(), CliError> {
    let wall_s = (monotonic_ns() - started.ns) as f64 * 1e-9;
    let cpu1 = rusage();
    let cpu0 = started.rusage;
    let cpu_s = cpu1.0 - cpu0.0;
    let opts = ReportOptions {
        ts_ns: (recording.ts_s * 1e9).round() as u64,
        track_pitch_nm: a.track_pitch_nm,
        track_window_fraction: DEFAULT_TRACK_WINDOW_FRACTION,
        track_following: a.track_following.clone(),
        samples_per_rev: a.samples_per_rev,
        quiet_until_seq: a.disturbances_from_sample.filter(|&n| n > 0),
    };
    let meta = RunMeta {
        instance: Some(a.node.instance.to_string()),
        scenario_name: a.scenario.clone(),
        started_at: Some(crate::hlog::iso8601_utc(started.wall)),
        duration_s: Some(wall_s),
        end_reason: Some(end_reason.to_string()),
        monitor: Some(MonitorCost {
            drain_interval_ms: a.drain_interval_ms,
            scheduling: cost.scheduling,
            cpu: cost.cpu,
            wakeups: cost.drains.wakeups,
            short_wakes: cost.drains.short_wakes,
            max_messages_per_drain: cost.drains.max_batch,
            max_drain_us: cost.drains.max_drain_ns as f64 / 1e3,
            cpu_time_s: cpu_s,
            cpu_pct: if wall_s > 0.0 {
                100.0 * cpu_s / wall_s
            } else {
                0.0
            },
            voluntary_context_switches: cpu1.1 - cpu0.1,
            involuntary_context_switches: cpu1.2 - cpu0.2,
        }),
        outputs,
    };
    let summary = write_run_dir(&a.out, &recording, &opts, &meta)?;
    if !a.node.quiet {
        eprintln!(
            "monitor: {end_reason}; wrote {} ({} rows; ticks {}, misses {}, monitor lost {}; monitor cpu {:.2} s = {:.1} % of {:.1} s)",
            a.out.display(),
            recording.rows.len(),
            summary.loop_.ticks,
            summary.loop_.deadline_misses,
            summary.monitor_lost_total,
            cpu_s,
            if wall_s > 0.0 { 100.0 * cpu_s / wall_s } else { 0.0 },
            wall_s
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        record: RecordArgs,
    }

    #[test]
    fn the_flags_parse_back_to_the_same_options() {
        use clap::Parser;
        let plain = RecordArgs::new(Instance::new("lab").unwrap(), "runs/m".into());
        let full = RecordArgs {
            ts_s: 20e-6,
            track_pitch_nm: 125.5,
            track_following: vec![
                SeqRange {
                    from_seq: 10,
                    to_seq: 20,
                },
                SeqRange {
                    from_seq: 40,
                    to_seq: 400,
                },
            ],
            samples_per_rev: Some(400),
            disturbances_from_sample: Some(3000),
            drain_interval_ms: 5,
            nice: -3,
            sched: Sched::Idle,
            cpu: Some(1),
            expect_samples: Some(8000),
            scenario: Some("default run".into()),
            mcap: true,
            mcap_compression: McapCompression::Lz4,
            plotjuggler: Some("127.0.0.1:9871".parse().unwrap()),
            view_service: true,
            view_every: 7,
            node: MonitorNodeArgs {
                peer_timeout_s: 0.5,
                quiet: true,
                ..plain.node.clone()
            },
            ..plain.clone()
        };
        for a in [plain, full] {
            let argv = std::iter::once("monitor".to_string()).chain(a.to_args());
            assert_eq!(Cli::try_parse_from(argv).unwrap().record, a);
        }
    }

    #[test]
    fn the_longest_drain_interval_is_half_the_buffer() {
        assert_eq!(max_drain_interval_ms(25e-6), 51);
        assert_eq!(max_drain_interval_ms(1e-3), 2048);
    }
}
