//! What `plant-node run` is asked to do: [`RunArgs`] is the command line itself (clap
//! parses it, [`RunArgs::to_args`] writes it back, so a launcher builds a plant's
//! arguments from typed options), and [`RunArgs::plan`] checks every knob and resolves
//! it into the units of the loop before anything is touched.

use std::path::PathBuf;

use host_doctor::{node_verdict, DoctorVerdict};
use node_runtime::safety::{check_trip_after_misses, SafeOutput};
use node_runtime::summary::check_output_path;
use node_runtime::{ArgError, ClockMode, RtArgs, Timing, WaitMode};
pub use node_shell::args::{DEFAULT_TRACE_CAPACITY, PEER_TIMEOUT_MAX_S, TRACE_CAPACITY_MAX};
use node_shell::{NodeArgs, TraceArgs};
use wire::Instance;

use super::{NodeError, ServoLoss};
use crate::DriveConfig;

/// Default spin margin, µs: the plant sleeps until deadline − margin, then spins (it
/// lives in `node_runtime::pacer`, beside the timer floor that waits as the plant does).
pub use node_runtime::pacer::DEFAULT_SPIN_MARGIN_US;
/// Largest spin margin, µs.
pub const SPIN_MARGIN_MAX_US: u64 = 25_000;
/// plant-node's node flags (`--instance`, `--peer-timeout-s`, `--quiet`): it waits 10 s
/// for its servo by default.
pub type PlantNodeArgs = NodeArgs<10>;
/// Default peer timeout, s.
pub const DEFAULT_PEER_TIMEOUT_S: f64 = PlantNodeArgs::DEFAULT_PEER_TIMEOUT_S;
/// Largest bounded run, samples (289 days at 40 kHz).
pub const SAMPLES_MAX: u64 = 1_000_000_000_000;
/// Largest `--duration-s`, s.
pub const DURATION_MAX_S: f64 = 1e6;

/// The flags of `plant-node run`. `RunArgs::new(instance)` is what the command line
/// gives with no flags but `--instance`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct RunArgs {
    /// The node flags every loop node shares (`--instance`, `--peer-timeout-s`: a ready
    /// servo before the first tick, and in lockstep each command; `--quiet`).
    #[command(flatten)]
    pub node: PlantNodeArgs,
    /// Drive description (TOML, schema of crates/plant-node/drives/paper.toml); default:
    /// the paper's drive with its default disturbances.
    #[arg(long, value_name = "FILE")]
    pub drive: Option<PathBuf>,
    /// Seed of every random disturbance (NRRO, sensor noise, VCM force).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// Keep the drive quiet (no runout, VCM force or sensor noise) before sample N, so
    /// that seeks can run as on the paper's quiet drive and track following on the full
    /// one; from N on the disturbances are those of a drive that had them from the start.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub disturbances_from_sample: u64,
    /// realtime: ticks paced at 1/Ts on the wall clock, late commands are deadline
    /// misses; lockstep: every command awaited, simulated time only.
    #[arg(long, value_enum, default_value_t = ClockMode::Realtime)]
    pub clock: ClockMode,
    /// Run exactly N samples (1..=1000000000000); the last carries FLAG_LAST. Without
    /// --samples or --duration-s the plant runs until SIGINT/SIGTERM.
    #[arg(long, value_name = "N", conflicts_with = "duration_s")]
    pub samples: Option<u64>,
    /// Run round(S/Ts) samples (S in (0, 1000000], seconds of simulated time).
    #[arg(long = "duration-s", value_name = "S", allow_negative_numbers = true)]
    pub duration_s: Option<f64>,
    /// Realtime: sleep until each deadline minus U µs, then spin to it (0..=25000; a
    /// margin of one period or more never sleeps, the lowest lateness).
    #[arg(long = "spin-margin-us", value_name = "U", default_value_t = DEFAULT_SPIN_MARGIN_US)]
    pub spin_margin_us: u64,
    /// Realtime: between ticks, give the CPU up (sched_yield) until U µs before each
    /// deadline, then spin (0..=25000; none: never yield). For a CPU shared with the
    /// monitor, which yields back every few messages: it then runs in the gaps between
    /// ticks instead of for a scheduler slice; alone on its CPU a yield returns at once.
    #[arg(long = "yield-margin-us", value_name = "U")]
    pub yield_margin_us: Option<u64>,
    /// How to wait for a command: spin busy-polls the subscriber (spends a core, lowest
    /// latency); yield polls it giving the CPU up between polls (a core shared with
    /// another node); event blocks on the command event (realtime: until t_k + Td), then
    /// drains.
    #[arg(long, value_enum, default_value_t = WaitMode::Spin)]
    pub wait: WaitMode,
    /// `--trace FILE` (every PlantTruth of the run) and `--trace-capacity N`.
    #[command(flatten)]
    pub trace: TraceArgs,
    /// Write the run's summary as pretty JSON (ticks, answered, missed, late, rejected,
    /// unexpected, round trip and lateness percentiles in ns, real-time knobs).
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// The amplifier watchdog's safe output, instead of the drive file's
    /// `protection.safe_output`: coast (0 V until commands return), hold (keep the last
    /// command: no protection), retract (to the parking stop, latched until a reset).
    #[arg(long = "safe-output", value_enum, value_name = "OUTPUT")]
    pub safe_output: Option<SafeOutput>,
    /// Missed commands in a row at which the amplifier watchdog trips (1..=40000),
    /// instead of the drive file's `protection.trip_after_misses`.
    #[arg(long = "trip-after-misses", value_name = "M")]
    pub trip_after_misses: Option<u32>,
    /// When the servo goes away: stop (end the run, exit 3) or keep-running (realtime
    /// only: tick on in the safe state and hand the drive to the next servo).
    #[arg(long = "servo-loss", value_enum, default_value_t = ServoLoss::Stop)]
    pub servo_loss: ServoLoss,
    /// Fault injection: publish sample N with a non-finite (NaN) measured position (the
    /// truth keeps the real one). For fault tests of the servo's edge.
    #[arg(long = "inject-nonfinite-sample", value_name = "N")]
    pub inject_nonfinite_sample: Option<u64>,
    /// Real-time knobs. A refused knob is said on stderr ("not real-time: …") and
    /// recorded in the summary; the run goes on.
    #[command(flatten)]
    pub rt: RtArgs,
    /// A doctor report (`doctor.json`: the launcher's quick doctor of this host) whose
    /// verdict the summary embeds; without it the node runs the static checks itself
    /// and says loudly before its first tick when the host cannot hold 40 kHz.
    #[arg(long, value_name = "FILE")]
    pub doctor: Option<PathBuf>,
}

/// The validated knobs, in the units of the loop, with the drive loaded.
#[derive(Debug, Clone)]
pub(crate) struct Plan {
    pub(crate) drive: DriveConfig,
    pub(crate) samples: Option<u64>,
    pub(crate) timing: Timing,
    pub(crate) spin_margin_ns: u64,
    pub(crate) yield_margin_ns: Option<u64>,
    pub(crate) peer_timeout_ns: u64,
    pub(crate) trace_capacity: usize,
    pub(crate) inject_nonfinite_at: Option<u64>,
    /// The verdict of the `--doctor` file (`None`: no file, the static checks decide).
    pub(crate) doctor: Option<DoctorVerdict>,
}

impl RunArgs {
    /// The defaults of `plant-node run` on `instance`: the default drive, seed 1,
    /// realtime, unbounded, spin margin 50 µs, spin wait, peer timeout 10 s, no files, no
    /// real-time knobs.
    pub fn new(instance: Instance) -> Self {
        Self {
            node: PlantNodeArgs::new(instance),
            drive: None,
            seed: 1,
            disturbances_from_sample: 0,
            clock: ClockMode::Realtime,
            samples: None,
            duration_s: None,
            spin_margin_us: DEFAULT_SPIN_MARGIN_US,
            yield_margin_us: None,
            wait: WaitMode::Spin,
            trace: TraceArgs::default(),
            summary: None,
            safe_output: None,
            trip_after_misses: None,
            servo_loss: ServoLoss::Stop,
            inject_nonfinite_sample: None,
            rt: RtArgs::default(),
            doctor: None,
        }
    }

    /// Checks every knob (and loads the drive file); the error names the flag or field
    /// and the allowed range.
    pub fn validate(&self) -> Result<(), NodeError> {
        self.plan().map(|_| ())
    }

    /// The number of samples of a bounded run (None: unbounded), once validated.
    pub fn sample_count(&self) -> Result<Option<u64>, NodeError> {
        Ok(self.plan()?.samples)
    }

    /// The flags that parse back to these options (`plant-node run` followed by them).
    pub fn to_args(&self) -> Vec<String> {
        let mut a = self.node.to_args();
        if let Some(p) = &self.drive {
            a.extend(["--drive".into(), p.display().to_string()]);
        }
        a.extend(["--seed".into(), self.seed.to_string()]);
        a.extend([
            "--disturbances-from-sample".into(),
            self.disturbances_from_sample.to_string(),
        ]);
        a.extend(["--clock".into(), self.clock.as_str().into()]);
        if let Some(n) = self.samples {
            a.extend(["--samples".into(), n.to_string()]);
        }
        if let Some(s) = self.duration_s {
            a.extend(["--duration-s".into(), format!("{s:?}")]);
        }
        a.extend(["--spin-margin-us".into(), self.spin_margin_us.to_string()]);
        if let Some(u) = self.yield_margin_us {
            a.extend(["--yield-margin-us".into(), u.to_string()]);
        }
        a.extend(["--wait".into(), self.wait.as_str().into()]);
        a.extend(self.trace.to_args());
        if let Some(p) = &self.summary {
            a.extend(["--summary".into(), p.display().to_string()]);
        }
        if let Some(o) = self.safe_output {
            a.extend(["--safe-output".into(), o.as_str().into()]);
        }
        if let Some(m) = self.trip_after_misses {
            a.extend(["--trip-after-misses".into(), m.to_string()]);
        }
        a.extend(["--servo-loss".into(), self.servo_loss.as_str().into()]);
        if let Some(n) = self.inject_nonfinite_sample {
            a.extend(["--inject-nonfinite-sample".into(), n.to_string()]);
        }
        a.extend(self.rt.to_args());
        if let Some(p) = &self.doctor {
            a.extend(["--doctor".into(), p.display().to_string()]);
        }
        a
    }

    /// The drive the run uses: the `--drive` file, or the default drive.
    pub fn load_drive(&self) -> Result<DriveConfig, NodeError> {
        match &self.drive {
            Some(path) => DriveConfig::load(path).map_err(|source| NodeError::Drive {
                path: Some(path.clone()),
                source,
            }),
            None => Ok(DriveConfig::default()),
        }
    }

    pub(crate) fn plan(&self) -> Result<Plan, NodeError> {
        let drive = self.load_drive()?;
        self.plan_with(drive)
    }

    /// [`RunArgs::plan`] with the drive already loaded (or built in memory).
    pub(crate) fn plan_with(&self, mut drive: DriveConfig) -> Result<Plan, NodeError> {
        if let Some(o) = self.safe_output {
            drive.protection.safe_output = o;
        }
        if let Some(m) = self.trip_after_misses {
            check_trip_after_misses("--trip-after-misses", m)?;
            drive.protection.trip_after_misses = m;
        }
        if self.servo_loss == ServoLoss::KeepRunning && self.clock == ClockMode::Lockstep {
            return Err(ArgError::invalid(
                "--servo-loss",
                "keep-running needs --clock realtime: a lockstep plant waits for every \
                 command, so without a servo it has no tick to run",
            )
            .into());
        }
        let ts_s = drive.timing.ts_s;
        let timing = Timing::from_seconds(ts_s, drive.timing.td_s)?;
        if self.clock == ClockMode::Realtime && timing.td_ns == 0 {
            return Err(ArgError::invalid(
                "timing.td_s",
                "0 leaves the servo no time to answer in realtime: give td_s > 0, \
                 or use --clock lockstep",
            )
            .into());
        }
        let samples = match (self.samples, self.duration_s) {
            (None, None) => None,
            (Some(n), _) => {
                if !(1..=SAMPLES_MAX).contains(&n) {
                    return Err(
                        ArgError::range("--samples", n, format!("1..={SAMPLES_MAX}")).into(),
                    );
                }
                Some(n)
            }
            (None, Some(s)) => {
                if !(s.is_finite() && s > 0.0 && s <= DURATION_MAX_S) {
                    return Err(ArgError::range(
                        "--duration-s",
                        s,
                        format!("(0, {DURATION_MAX_S}]"),
                    )
                    .into());
                }
                let n = (s / ts_s).round();
                if n < 1.0 {
                    return Err(ArgError::invalid(
                        "--duration-s",
                        format!(
                            "{s} is less than half a sample period (Ts = {ts_s} s): \
                             give at least {ts_s}"
                        ),
                    )
                    .into());
                }
                Some(n as u64)
            }
        };
        if self.spin_margin_us > SPIN_MARGIN_MAX_US {
            return Err(ArgError::range(
                "--spin-margin-us",
                self.spin_margin_us,
                format!("0..={SPIN_MARGIN_MAX_US}"),
            )
            .into());
        }
        if let Some(u) = self.yield_margin_us.filter(|u| *u > SPIN_MARGIN_MAX_US) {
            return Err(ArgError::range(
                "--yield-margin-us",
                u,
                format!("0..={SPIN_MARGIN_MAX_US}"),
            )
            .into());
        }
        let t = self.node.peer_timeout_s;
        self.node.validate()?;
        let peer_timeout_ns = ((t * 1e9).round() as u64).max(1);
        let trace_capacity = self.trace.rows(samples)?;
        if let Some(path) = &self.summary {
            check_output_path("--summary", path)?;
        }
        self.rt.validate()?;
        if let (Some(k), Some(n)) = (self.inject_nonfinite_sample, samples) {
            if k >= n {
                return Err(ArgError::range(
                    "--inject-nonfinite-sample",
                    k,
                    format!("0..={} (a sample of the run)", n - 1),
                )
                .into());
            }
        }
        let doctor = match &self.doctor {
            Some(p) => Some(node_verdict("--doctor", Some(p))?),
            None => None,
        };
        Ok(Plan {
            doctor,
            drive,
            samples,
            timing,
            spin_margin_ns: self.spin_margin_us * 1_000,
            yield_margin_ns: self.yield_margin_us.map(|u| u * 1_000),
            peer_timeout_ns,
            trace_capacity,
            inject_nonfinite_at: self.inject_nonfinite_sample,
        })
    }
}

#[cfg(test)]
mod tests;
