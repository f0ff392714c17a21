//! The node flags the nodes share, one type, one range and one spelling each.
//!
//! - [`NodeArgs`]: `--instance`, `--peer-timeout-s`, `--quiet`, flattened by every loop
//!   node (plant-node run, servo-node run, bridge-node, monitor record). Its one
//!   parameter is the node's default peer timeout in seconds (a servo started before its
//!   plant waits longer than a plant for its servo); the type and the range are one.
//! - [`TraceArgs`]: `--trace`, `--trace-capacity`, flattened by the nodes that keep a
//!   trace of their run (plant-node, servo-node).
//! - [`RtArgs`](node_runtime::RtArgs): `--cpu`, `--lock-memory`, `--priority`.
//!
//! Each has `to_args`, the flags that parse back to it, so that a launcher builds a
//! child's command line from typed options.

use std::path::PathBuf;
use std::time::Duration;

use node_runtime::summary::check_output_path;
use node_runtime::ArgError;
use wire::Instance;

/// The longest `--peer-timeout-s`, s (an hour); the shortest is anything above 0.
pub const PEER_TIMEOUT_MAX_S: f64 = 3600.0;

/// Trace rows of a run with `--trace` but neither `--trace-capacity` nor a bounded
/// sample count (100 s at 40 kHz).
pub const DEFAULT_TRACE_CAPACITY: u64 = 4_000_000;

/// The largest `--trace-capacity`, rows (the buffer is allocated before the first tick:
/// about 14 GiB of `PlantTruth`).
pub const TRACE_CAPACITY_MAX: u64 = 100_000_000;

/// A timeout given in seconds on the command line, in (0, [`PEER_TIMEOUT_MAX_S`]]
/// (`flag` names it in the error): `--peer-timeout-s`, servo-node seek's `--timeout-s`.
pub fn timeout_from_s(flag: &str, s: f64) -> Result<Duration, ArgError> {
    if !(s.is_finite() && s > 0.0 && s <= PEER_TIMEOUT_MAX_S) {
        return Err(ArgError::range(
            flag,
            s,
            format!("(0, {PEER_TIMEOUT_MAX_S}]"),
        ));
    }
    Ok(Duration::from_secs_f64(s))
}

/// The flags of every loop node: which loop, how long to wait for its peer, and
/// whether to say how the run went. `PEER_TIMEOUT_S` is the node's default timeout.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct NodeArgs<const PEER_TIMEOUT_S: u32> {
    /// Instance name: the loop's services are `hdd-servo/{NAME}/…` (1 to 64 characters
    /// of A-Z a-z 0-9 . _ -); every node of a loop uses the same.
    #[arg(long, value_name = "NAME", default_value = "default")]
    pub instance: Instance,
    /// How long to wait for the peer, s, in (0, 3600]: plant-node for a ready servo
    /// (and in lockstep for each command), servo-node for the first sample,
    /// bridge-node for the servo and the board's answers, the monitor for a plant's
    /// samples. Exit 3 when exceeded.
    #[arg(
        long = "peer-timeout-s",
        value_name = "S",
        default_value_t = f64::from(PEER_TIMEOUT_S),
        allow_negative_numbers = true
    )]
    pub peer_timeout_s: f64,
    /// Print no summary or status line (errors are still said on stderr).
    #[arg(long)]
    pub quiet: bool,
}

impl<const PEER_TIMEOUT_S: u32> NodeArgs<PEER_TIMEOUT_S> {
    /// The default `--peer-timeout-s` of this node, s.
    pub const DEFAULT_PEER_TIMEOUT_S: f64 = PEER_TIMEOUT_S as f64;

    /// What the command line gives with no flags but `--instance`.
    pub fn new(instance: Instance) -> Self {
        Self {
            instance,
            peer_timeout_s: Self::DEFAULT_PEER_TIMEOUT_S,
            quiet: false,
        }
    }

    /// Checks `--peer-timeout-s` ((0, 3600]).
    pub fn validate(&self) -> Result<(), ArgError> {
        self.peer_timeout().map(|_| ())
    }

    /// The peer timeout, checked.
    pub fn peer_timeout(&self) -> Result<Duration, ArgError> {
        timeout_from_s("--peer-timeout-s", self.peer_timeout_s)
    }

    /// The flags that parse back to these options.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = vec![
            "--instance".to_string(),
            self.instance.to_string(),
            "--peer-timeout-s".into(),
            format!("{:?}", self.peer_timeout_s),
        ];
        if self.quiet {
            a.push("--quiet".into());
        }
        a
    }
}

impl<const PEER_TIMEOUT_S: u32> Default for NodeArgs<PEER_TIMEOUT_S> {
    /// On the instance `default`.
    fn default() -> Self {
        Self::new(Instance::new("default").expect("`default` is a valid instance name"))
    }
}

/// The trace of a node's run: where to write it, and how many rows to keep.
#[derive(clap::Args, Debug, Clone, Default, PartialEq, Eq)]
pub struct TraceArgs {
    /// Write the run's trace (plant-node: every PlantTruth; servo-node: every
    /// ServoTelemetry) as CSV after the run, replaced atomically.
    #[arg(long, value_name = "FILE")]
    pub trace: Option<PathBuf>,
    /// Rows the trace buffer holds, allocated before the first tick (1..=100000000;
    /// default: a bounded run's sample count, else 4000000 = 100 s at 40 kHz); later
    /// rows are counted as trace_dropped in the summary.
    #[arg(long = "trace-capacity", value_name = "N")]
    pub trace_capacity: Option<u64>,
}

impl TraceArgs {
    /// The rows to allocate (0 without `--trace`), checked: `--trace-capacity` in
    /// 1..=[`TRACE_CAPACITY_MAX`], the `--trace` folder exists; `bounded_samples` is
    /// the run's sample count when the node knows it.
    pub fn rows(&self, bounded_samples: Option<u64>) -> Result<usize, ArgError> {
        if let Some(c) = self.trace_capacity {
            if !(1..=TRACE_CAPACITY_MAX).contains(&c) {
                return Err(ArgError::range(
                    "--trace-capacity",
                    c,
                    format!("1..={TRACE_CAPACITY_MAX}"),
                ));
            }
        }
        let Some(path) = &self.trace else {
            return Ok(0);
        };
        check_output_path("--trace", path)?;
        let rows = match (self.trace_capacity, bounded_samples) {
            (Some(c), _) => c,
            (None, Some(n)) if n > TRACE_CAPACITY_MAX => {
                return Err(ArgError::invalid(
                    "--trace",
                    format!(
                        "a trace of all {n} samples would need more than the \
                         {TRACE_CAPACITY_MAX} rows allowed: give --trace-capacity N to \
                         keep the first N"
                    ),
                ))
            }
            (None, Some(n)) => n,
            (None, None) => DEFAULT_TRACE_CAPACITY,
        };
        Ok(rows as usize)
    }

    /// The flags that parse back to these options.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(p) = &self.trace {
            a.extend(["--trace".into(), p.display().to_string()]);
        }
        if let Some(n) = self.trace_capacity {
            a.extend(["--trace-capacity".into(), n.to_string()]);
        }
        a
    }
}
