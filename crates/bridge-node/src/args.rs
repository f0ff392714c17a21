//! What `bridge-node` is asked to do: [`BridgeArgs`] is the command line itself (clap),
//! and [`BridgeArgs::plan`] checks every knob before anything is opened.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use bridge_link::{EndpointConfig, LeakyConfig};
use node_runtime::summary::check_output_path;
use node_runtime::timing::check_delay_periods;
use node_runtime::{ArgError, ClockMode, RtArgs, Timing, WaitMode};
use node_shell::{NodeArgs, TraceArgs};

/// bridge-node's node flags (`--instance`, `--peer-timeout-s`, `--quiet`): it waits 10 s
/// for the servo and the board by default.
pub type BridgeNodeArgs = NodeArgs<10>;
/// Default peer timeout (servo before the first sample, board answers), s.
pub const DEFAULT_PEER_TIMEOUT_S: f64 = BridgeNodeArgs::DEFAULT_PEER_TIMEOUT_S;
/// Default pings of the link test before arming.
pub const DEFAULT_LINK_TEST_PINGS: u32 = 2000;
/// Default budget for the servo's compute in the link-test verdict, µs (its p99.9 on
/// this project's 2-core VM is 1–2 µs: `launch bench`).
pub const DEFAULT_SERVO_COMPUTE_US: f64 = 5.0;

/// `bridge-node`: takes plant-node's place on an instance and forwards every sample and
/// command to a board over UDP.
#[derive(clap::Parser, Debug, Clone, PartialEq)]
#[command(name = "bridge-node", version, about)]
pub struct BridgeArgs {
    /// The node flags every loop node shares (`--instance`: the servo's;
    /// `--peer-timeout-s`: the servo, the board's answers and in lockstep each sample;
    /// `--quiet`).
    #[command(flatten)]
    pub node: BridgeNodeArgs,
    /// The board's UDP address.
    #[arg(long, value_name = "ADDR")]
    pub board: SocketAddr,
    /// The local address to bind (loopback by default; a wildcard needs
    /// --allow-any-interface).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:0")]
    pub bind: SocketAddr,
    /// Allow binding every interface (0.0.0.0 or ::).
    #[arg(long)]
    pub allow_any_interface: bool,
    /// Sample period Ts asked of the board, s (a whole number of ns, as a drive file's
    /// `timing.ts_s`).
    #[arg(
        long = "ts-s",
        value_name = "S",
        default_value_t = 25e-6,
        allow_negative_numbers = true
    )]
    pub ts_s: f64,
    /// Computation delay Td asked of the board, s (a whole number of ns below Ts).
    #[arg(
        long = "td-s",
        value_name = "S",
        default_value_t = 10e-6,
        allow_negative_numbers = true
    )]
    pub td_s: f64,
    /// Link delay D, whole periods: command k acts at t_k + Td + D·Ts (0..=8). The
    /// servo's `timing.delay_periods` must be the same.
    #[arg(long = "delay-periods", value_name = "D", default_value_t = 0)]
    pub delay_periods: u32,
    /// `realtime` (the board's own clock; deadlines hold) or `lockstep` (a board on its
    /// virtual clock waits for every command; samples carry FLAG_LOCKSTEP).
    #[arg(long, value_enum, default_value_t = ClockMode::Realtime)]
    pub clock: ClockMode,
    /// How to wait: spin busy-polls the socket and the command subscriber (a core spent,
    /// the lowest latency, and the link test spins too); event sleeps in poll(2) for the
    /// board's datagrams and on the command event for the servo's answer (for a host
    /// without a core to spare: the servo waits on its events on the same core, and the
    /// link test measures the link with the wake-up it will have).
    #[arg(long, value_enum, default_value_t = WaitMode::Spin)]
    pub wait: WaitMode,
    /// Run this many samples (the last carries FLAG_LAST), then disarm the board.
    #[arg(long, value_name = "N")]
    pub samples: Option<u64>,
    /// Pings of the link test before arming (1..=100000).
    #[arg(long = "link-test-pings", value_name = "N", default_value_t = DEFAULT_LINK_TEST_PINGS)]
    pub link_test_pings: u32,
    /// The servo's compute time the link-test verdict reserves, µs (0..=1000).
    #[arg(long = "servo-compute-us", value_name = "US", default_value_t = DEFAULT_SERVO_COMPUTE_US)]
    pub servo_compute_us: f64,
    /// Arm even when the link test says the link cannot meet D (realtime); the verdict is
    /// still printed and recorded.
    #[arg(long)]
    pub arm_anyway: bool,
    /// Leaky error counter: limit (hm2_eth: 10; +2 per error, −1 per clean tick).
    #[arg(long = "error-limit", value_name = "N", default_value_t = 10)]
    pub error_limit: u32,
    /// Write the run's summary (JSON) here.
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// `--trace FILE`: every PlantTruth the bridge published (the link as the host saw
    /// it: each tick's measured position, the sample's arrival, the servo's answer,
    /// whether the board held, its safe state and counts; the physics NaN), as CSV
    /// after the run, the report's source for a board that writes no truth;
    /// `--trace-capacity N`.
    #[command(flatten)]
    pub trace: TraceArgs,
    /// Real-time knobs.
    #[command(flatten)]
    pub rt: RtArgs,
}

/// The checked plan of a run.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Ts, Td.
    pub timing: Timing,
    /// D.
    pub delay_periods: u32,
    /// Where to bind.
    pub endpoint: EndpointConfig,
    /// The leaky counter.
    pub leaky: LeakyConfig,
    /// The peer timeout.
    pub peer_timeout: Duration,
    /// The servo's compute budget, ns.
    pub servo_compute_ns: u64,
    /// Rows of the link trace, allocated before arming (0: no `--trace`).
    pub trace_capacity: usize,
}

impl BridgeArgs {
    /// Checks every knob; errors name the flag and the allowed range.
    pub fn plan(&self) -> Result<Plan, ArgError> {
        let timing = Timing::from_seconds(self.ts_s, self.td_s)
            .map_err(|e| ArgError::invalid("--ts-s/--td-s", e.to_string()))?;
        let delay_periods = check_delay_periods("--delay-periods", self.delay_periods)?;
        let endpoint = EndpointConfig {
            bind: self.bind,
            allow_any_interface: self.allow_any_interface,
        };
        endpoint
            .validate()
            .map_err(|e| ArgError::invalid("--bind", e.to_string()))?;
        if !(1..=100_000).contains(&self.link_test_pings) {
            return Err(ArgError::range(
                "--link-test-pings",
                self.link_test_pings,
                "1..=100000",
            ));
        }
        if !(self.servo_compute_us.is_finite() && (0.0..=1000.0).contains(&self.servo_compute_us)) {
            return Err(ArgError::range(
                "--servo-compute-us",
                self.servo_compute_us,
                "0..=1000",
            ));
        }
        let leaky = LeakyConfig {
            limit: self.error_limit,
            ..LeakyConfig::default()
        };
        leaky
            .validate()
            .map_err(|e| ArgError::invalid("--error-limit", e.to_string()))?;
        let peer_timeout = self.node.peer_timeout()?;
        if self.samples == Some(0) {
            return Err(ArgError::range("--samples", 0, "1 or more"));
        }
        if let Some(p) = &self.summary {
            check_output_path("--summary", p)?;
        }
        self.rt.validate()?;
        let trace_capacity = self.trace.rows(self.samples)?;
        Ok(Plan {
            timing,
            delay_periods,
            endpoint,
            leaky,
            peer_timeout,
            servo_compute_ns: (self.servo_compute_us * 1e3).round() as u64,
            trace_capacity,
        })
    }
}
