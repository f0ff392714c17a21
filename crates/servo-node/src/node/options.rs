//! What `servo-node run` is asked to do: one typed struct that is the command line
//! (clap parses it, [`RunArgs::to_args`] writes it back), so a launcher builds a
//! servo's arguments from typed options and cannot misspell a flag.

use std::path::PathBuf;
use std::time::Duration;

use host_doctor::{node_verdict, DoctorVerdict};
use node_runtime::config_file::Source;
use node_runtime::summary::check_output_path;
use node_runtime::{ArgError, RtArgs, WaitMode};
use node_shell::{NodeArgs, TraceArgs};

use super::{NodeError, DEFAULT_PLANT_TIMEOUT_MS, MAX_PEER_TIMEOUT_S, MAX_PLANT_TIMEOUT_MS};
use crate::liveness::PlantLoss;
use crate::{ControllerConfig, Mode};

/// servo-node's node flags (`--instance`, `--peer-timeout-s`, `--quiet`): it waits 30 s
/// for a plant's first sample by default (the launcher starts the servo first).
pub type ServoNodeArgs = NodeArgs<30>;

/// The flags of `servo-node run`. `Default` is what the command line gives with no flags.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct RunArgs {
    /// The node flags every loop node shares (`--instance`, `--peer-timeout-s`: the
    /// first sample; `--quiet`).
    #[command(flatten)]
    pub node: ServoNodeArgs,
    /// The controller: a built-in name (paper, tuned, adaptive, robust-notch, decoupled:
    /// the files of crates/servo-node/controllers/) or a TOML file of ControllerConfig;
    /// default: the paper's controller.
    #[arg(long = "controller", value_name = "NAME|FILE")]
    pub controller: Option<Source>,
    /// Overrides the controller file's mode.
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Overrides the controller file's link delay D (`timing.delay_periods`, 0..=8): the
    /// plant behind a link applies command k at t_k + Td + D·Ts, and the servo refuses
    /// samples that carry another D.
    #[arg(long = "delay-periods", value_name = "D")]
    pub delay_periods: Option<u32>,
    /// Busy-poll the sample subscriber (spin), poll it giving the CPU up between polls
    /// (yield: for a core shared with the bridge), or block on the sample event (event).
    #[arg(long, value_enum, default_value_t = WaitMode::Spin)]
    pub wait: WaitMode,
    /// With no new sample for this long, ms, in 1..=3600000, the plant is lost (a plant
    /// that ended without a last sample is noticed after 100 ms already).
    #[arg(long, value_name = "MS", default_value_t = DEFAULT_PLANT_TIMEOUT_MS)]
    pub plant_timeout_ms: u64,
    /// What to do when the plant is lost: stop, or wait for a new plant.
    #[arg(long, value_enum, value_name = "POLICY", default_value_t = PlantLoss::Stop)]
    pub plant_loss: PlantLoss,
    /// Put CMD_RESET in the commands while the samples say the drive retracts or is
    /// parked, releasing its latch (default: off, an operator decides).
    #[arg(long)]
    pub release_retract: bool,
    /// `--trace FILE` (every ServoTelemetry of the run) and `--trace-capacity N`.
    #[command(flatten)]
    pub trace: TraceArgs,
    /// Write the run's summary here as JSON (atomically).
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// Real-time knobs.
    #[command(flatten)]
    pub rt: RtArgs,
    /// A doctor report (`doctor.json`: the launcher's quick doctor of this host) whose
    /// verdict the summary embeds; without it the node runs the static checks itself
    /// and says loudly before its first sample when the host cannot hold 40 kHz.
    #[arg(long, value_name = "FILE")]
    pub doctor: Option<PathBuf>,
}

impl Default for RunArgs {
    fn default() -> Self {
        Self {
            node: ServoNodeArgs::default(),
            controller: None,
            mode: None,
            delay_periods: None,
            wait: WaitMode::Spin,
            plant_timeout_ms: DEFAULT_PLANT_TIMEOUT_MS,
            plant_loss: PlantLoss::Stop,
            release_retract: false,
            trace: TraceArgs::default(),
            summary: None,
            rt: RtArgs::default(),
            doctor: None,
        }
    }
}

impl RunArgs {
    /// Checks every option against its allowed range; the error names the flag.
    pub fn validate(&self) -> Result<(), NodeError> {
        self.node.validate()?;
        if !(1..=MAX_PLANT_TIMEOUT_MS).contains(&self.plant_timeout_ms) {
            return Err(ArgError::range(
                "--plant-timeout-ms",
                self.plant_timeout_ms,
                format!("1..={MAX_PLANT_TIMEOUT_MS}"),
            )
            .into());
        }
        self.trace.rows(None)?;
        if let Some(path) = &self.summary {
            check_output_path("--summary", path)?;
        }
        self.rt.validate()?;
        self.doctor_verdict_of_file()?;
        Ok(())
    }

    /// The verdict of the `--doctor` file, read and checked (`None` without the flag).
    pub fn doctor_verdict_of_file(&self) -> Result<Option<DoctorVerdict>, NodeError> {
        match &self.doctor {
            Some(p) => Ok(Some(node_verdict("--doctor", Some(p))?)),
            None => Ok(None),
        }
    }

    /// How long to wait for the first sample (validated by [`RunArgs::validate`]).
    pub fn peer_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.node.peer_timeout_s.clamp(0.0, MAX_PEER_TIMEOUT_S))
    }

    /// The flags that parse back to these options (`servo-node run` followed by them).
    pub fn to_args(&self) -> Vec<String> {
        let mut a = self.node.to_args();
        if let Some(c) = &self.controller {
            a.extend(["--controller".into(), c.to_string()]);
        }
        if let Some(m) = self.mode {
            a.extend(["--mode".into(), m.as_str().into()]);
        }
        if let Some(d) = self.delay_periods {
            a.extend(["--delay-periods".into(), d.to_string()]);
        }
        a.extend(["--wait".into(), self.wait.as_str().into()]);
        a.extend([
            "--plant-timeout-ms".into(),
            self.plant_timeout_ms.to_string(),
            "--plant-loss".into(),
            self.plant_loss.as_str().into(),
        ]);
        if self.release_retract {
            a.push("--release-retract".into());
        }
        a.extend(self.trace.to_args());
        if let Some(p) = &self.summary {
            a.extend(["--summary".into(), p.display().to_string()]);
        }
        a.extend(self.rt.to_args());
        if let Some(p) = &self.doctor {
            a.extend(["--doctor".into(), p.display().to_string()]);
        }
        a
    }

    /// Loads the controller configuration (file or default, mode override), validated.
    pub fn load_config(&self) -> Result<ControllerConfig, NodeError> {
        let err = |source| NodeError::Controller {
            controller: self.controller.clone(),
            source,
        };
        let mut cfg = match &self.controller {
            Some(c) => ControllerConfig::from_source(c).map_err(err)?,
            None => ControllerConfig::default(),
        };
        if let Some(m) = self.mode {
            cfg.mode = m;
        }
        if let Some(d) = self.delay_periods {
            cfg.timing.delay_periods = d;
        }
        cfg.validate().map_err(err)?;
        Ok(cfg)
    }
}

/// A timeout given in seconds on the command line (`flag` names it in the error), in
/// (0, 3600] s: every node's ([`node_shell::timeout_from_s`]).
pub fn timeout_from_s(flag: &str, s: f64) -> Result<Duration, NodeError> {
    Ok(node_shell::timeout_from_s(flag, s)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        run: RunArgs,
    }

    fn parse(args: Vec<String>) -> RunArgs {
        Cli::try_parse_from(std::iter::once("servo-node".to_string()).chain(args))
            .unwrap()
            .run
    }

    #[test]
    fn the_flags_parse_back_to_the_same_options() {
        assert_eq!(parse(vec![]), RunArgs::default());
        let full = RunArgs {
            node: ServoNodeArgs {
                instance: wire::Instance::new("bench-1").unwrap(),
                peer_timeout_s: 0.1,
                quiet: true,
            },
            controller: Some(Source::File("c d.toml".into())),
            mode: Some(Mode::VcmOnly),
            delay_periods: Some(3),
            wait: WaitMode::Event,
            plant_timeout_ms: 25,
            plant_loss: PlantLoss::Wait,
            release_retract: true,
            trace: TraceArgs {
                trace: Some("t.csv".into()),
                trace_capacity: Some(10),
            },
            summary: Some("s.json".into()),
            rt: RtArgs {
                cpu: Some(0),
                lock_memory: true,
                priority: Some(50),
            },
            doctor: Some("run dir/doctor.json".into()),
        };
        for o in [RunArgs::default(), full] {
            assert_eq!(parse(o.to_args()), o);
        }
    }

    #[test]
    fn options_out_of_range_name_the_flag_and_the_range() {
        assert!(RunArgs::default().validate().is_ok());
        let cases = [
            (
                RunArgs {
                    trace: TraceArgs {
                        trace: None,
                        trace_capacity: Some(0),
                    },
                    ..RunArgs::default()
                },
                "--trace-capacity 0 is outside 1..=100000000",
            ),
            (
                RunArgs {
                    rt: RtArgs {
                        priority: Some(0),
                        ..Default::default()
                    },
                    ..RunArgs::default()
                },
                "--priority 0 is outside 1..=99",
            ),
            (
                RunArgs {
                    rt: RtArgs {
                        cpu: Some(100_000),
                        ..Default::default()
                    },
                    ..RunArgs::default()
                },
                "--cpu 100000 is outside 0..=",
            ),
            (
                RunArgs {
                    node: ServoNodeArgs {
                        peer_timeout_s: 0.0,
                        ..Default::default()
                    },
                    ..RunArgs::default()
                },
                "--peer-timeout-s 0 is outside (0, 3600]",
            ),
            (
                RunArgs {
                    plant_timeout_ms: 0,
                    ..RunArgs::default()
                },
                "--plant-timeout-ms 0 is outside 1..=3600000",
            ),
            (
                RunArgs {
                    plant_timeout_ms: 3_600_001,
                    ..RunArgs::default()
                },
                "--plant-timeout-ms 3600001 is outside 1..=3600000",
            ),
            (
                RunArgs {
                    trace: TraceArgs {
                        trace: Some("/nonexistent-servo-dir/t.csv".into()),
                        trace_capacity: None,
                    },
                    ..RunArgs::default()
                },
                "--trace /nonexistent-servo-dir/t.csv: folder /nonexistent-servo-dir does not exist",
            ),
        ];
        for (opts, text) in cases {
            let e = opts.validate().unwrap_err();
            assert_eq!(e.exit_code(), node_runtime::ExitCode::BadInput);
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
        let opts = RunArgs {
            mode: Some(Mode::VcmOnly),
            ..RunArgs::default()
        };
        assert_eq!(opts.load_config().unwrap().mode, Mode::VcmOnly);
        let opts = RunArgs {
            controller: Some(Source::File(PathBuf::from("/nonexistent/ctl.toml"))),
            ..RunArgs::default()
        };
        let e = opts.load_config().unwrap_err();
        assert_eq!(e.exit_code(), node_runtime::ExitCode::BadInput);
        assert!(
            e.to_string()
                .starts_with("--controller /nonexistent/ctl.toml: "),
            "{e}"
        );
        // A built-in name, and one that is none.
        let opts = parse(vec!["--controller".into(), "adaptive".into()]);
        assert_eq!(opts.controller, Some(Source::Builtin("adaptive".into())));
        assert!(opts.load_config().unwrap().adaptive.enabled);
        let e = parse(vec!["--controller".into(), "adaptiv".into()])
            .load_config()
            .unwrap_err();
        assert_eq!(e.exit_code(), node_runtime::ExitCode::BadInput);
        assert!(
            e.to_string()
                .starts_with("--controller adaptiv: `adaptiv` is no built-in controller"),
            "{e}"
        );
    }
}
