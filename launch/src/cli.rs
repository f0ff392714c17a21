//! The `launch` command line.
//!
//! - `launch` (no arguments): runs the default scenario (`launch/scenarios/default.toml`).
//! - `launch run [FILE]`: runs a scenario file.
//! - `launch paper`: the paper's Table I and track-following comparison, in process.
//! - `launch bench`: the loop's round trip and miss rate beside raw iceoryx2 and the
//!   machine's own timer floor.
//! - `launch sweep`: seeks over a grid of lengths, modes, controllers and drives.
//! - `launch delay`: the paper's controller behind a link delay D = 0…4 (margins, PES, seeks).
//! - `launch faults`: the fault-injection suite.
//! - `launch doctor`: what this host can do for a 40 kHz loop, checked and explained.
//!
//! The same executable is also every node process of a run: started as `launch
//! plant-node …`, `launch servo-node …` or `launch monitor …` it is exactly the
//! `plant-node`, `servo-node` or `monitor` binary (their libraries' `cli::main`). The
//! launcher starts its children that way, so one `cargo run -p launch` builds and runs
//! everything, and the children can never be stale builds of other packages.

use std::ffi::OsString;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use plant_node::DriveConfig;
use servo_node::ControllerConfig;

use crate::report::render_text;
use crate::run::{run, LaunchOptions};
use crate::scenario::{ClockMode, Scenario, Transport};
use lab::paper::{render_text as render_paper, reproduce_with, PaperSetup};
use node_runtime::ExitCode as Exit;

/// Runs the dual-stage servo of Zheng, Fu, Wang and Du (IEEE TCST 2008) against an
/// emulated hard-disk drive: controller and drive as separate processes exchanging every
/// 25 µs sample over iceoryx2 shared memory, or in process.
///
/// With no arguments, runs the default scenario: three seconds of real-time 40 kHz
/// control with seeks of 0.5, 2, 5 and 10 µm and a track-following stretch, and prints
/// settling times, PES 3σ, deadline misses and round-trip percentiles.
#[derive(Parser, Debug)]
#[command(name = "launch", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Runs a scenario file (TOML; see launch/scenarios/default.toml for every key).
    ///
    /// Starts the servo-node, sends it the seek schedule, starts the monitor if the
    /// scenario asks for it, then the plant-node (the clock master). Ctrl-C stops every
    /// process; the first process to fail stops the others. Writes a run directory
    /// (traces, node summaries, report.json) and prints the report.
    ///
    /// Exit codes: 0 done; 2 bad scenario; 11, 12, 13 the plant, the servo or the
    /// monitor failed; 14 shared memory left behind; 15 instance busy (live processes
    /// hold it; nothing was started); 16 the loop diverged; 130 interrupted; 1 other.
    Run {
        /// The scenario; default: the default scenario.
        file: Option<PathBuf>,
        /// Run directory (default: `<output_dir>/<name>-<UTC time>`).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Overrides the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Overrides the scenario's iceoryx2 instance name.
        #[arg(long)]
        instance: Option<String>,
        /// Overrides the scenario's clock.
        #[arg(long, value_enum)]
        clock: Option<ClockMode>,
        /// Overrides the scenario's transport.
        #[arg(long, value_enum)]
        transport: Option<Transport>,
        /// A `[bridge]` run: arm even when the link test says the link cannot meet D
        /// (the verdict is still printed and in bridge.json).
        #[arg(long, conflicts_with = "plant_node")]
        arm_anyway: bool,
        /// A `[bridge]` scenario run over IPC instead, against plant-node: the same drive,
        /// seed, seeks, window, wait and monitor, plant-node on the board's CPU
        /// (`[cpu] board`), D = 0 (plant-node's contract). The run to set beside the
        /// bridge's.
        #[arg(long)]
        plant_node: bool,
        /// Record the run as an MCAP file too, monitor/run.mcap (the scenario's
        /// `[monitor] mcap = true`; starts the monitor if the scenario has none).
        #[arg(long)]
        mcap: bool,
        /// Print the report as JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Reproduces the paper's Table I (settling times of conventional and proposed
    /// control for seeks of 0.5–10 µm) and its track-following comparison (PES 3σ, VCM
    /// alone against both stages), in-process on the full emulated drive: resonances,
    /// notches, estimator, computation delay Td and sensor quantization. Prints both
    /// beside the paper's numbers. Deterministic for a given seed. An executable whose
    /// servo runs a law of your own (`launch::cli::main_with_law`) adds that law's Table I
    /// row and track-following PES 3σ after the paper's tables.
    Paper {
        /// Print the results as JSON instead of tables.
        #[arg(long)]
        json: bool,
        /// Drive model (TOML, schema of crates/plant-node/drives/paper.toml); default: the paper's drive.
        #[arg(long, value_name = "FILE")]
        plant: Option<PathBuf>,
        /// The controller: a built-in name (paper, tuned, adaptive, robust-notch,
        /// decoupled) or a file (TOML, schema of crates/servo-node/controllers/paper.toml);
        /// default: the paper's.
        #[arg(long, value_name = "NAME|FILE")]
        controller: Option<node_runtime::config_file::Source>,
        /// Seed of the drive's runout and noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Measures the loop against raw iceoryx2 and the machine's timer floor, in one run
    /// on the same cores, and prints a table (see docs/guide.md, "Measuring the loop").
    Bench(crate::bench::BenchArgs),
    /// Sweeps seeks over seek length, mode, controller, drive or drive family, Td and
    /// seed, in process on every core; writes cases.csv, summary.txt and SVG plots
    /// (`launch sweep --help`; `merge`, `tune`, `goals`).
    Sweep(Box<lab::sweep::cli::SweepArgs>),
    /// The paper's controller behind a link delay of D = 0..=--max-delay periods, in
    /// process on the emulated drive: the PZT and VCM loops' crossover, phase and gain
    /// margins measured by sine injection (controller told D, and not told), PES 3σ in
    /// track following and the Table I settling times (told D).
    Delay(lab::delay::DelayArgs),
    /// The fault-injection suite: SIGKILL of each process at a random moment, SIGSTOP of
    /// the servo for 50 ms, a plant restarted under a running servo, a non-finite
    /// sample, a second launch on a busy instance; every trial checks that nothing is
    /// left, ticks = answered + missed, the survivors' records are complete, the arm
    /// stays inside its stroke and the safe state comes at the M-th missed command.
    /// Exit 1 when a trial failed.
    Faults(crate::faults::FaultsArgs),
    /// What this host can do for a 40 kHz loop, checked and explained (after LinuxCNC's
    /// latency-test and rt-tests' cyclictest): static checks of /proc and /sys (cores
    /// and SMT, isolcpus, nohz_full, rcu_nocbs, RT throttling, SCHED_FIFO and memlock
    /// permission, cpufreq governor, cpuidle driver, clocksource, VM), then probes: a
    /// spinning thread on every CPU for 1 s records each pause over 50 µs and who took
    /// it (another task, the hypervisor, or this kernel and VM exits), 1000 timer sleeps and past-target
    /// sleeps, and the plant's own pacer for --seconds on --cpu. Prints one verdict
    /// (`can hold 40 kHz`, `marginal`, `cannot hold 40 kHz`), each finding with the
    /// tuning step that would fix it, and the figures.
    ///
    /// Exit codes: 0 whatever the verdict; 2 a bad flag; 1 an I/O failure.
    #[command(after_help = host_doctor::RULE)]
    Doctor(crate::doctor::DoctorArgs),
}

enum Failure {
    Usage(anyhow::Error),
    Run(crate::run::RunError),
    Other(anyhow::Error),
}

/// What `launch run` changes in the scenario file.
#[derive(Debug, Default)]
struct Overrides {
    seed: Option<u64>,
    instance: Option<String>,
    clock: Option<ClockMode>,
    transport: Option<Transport>,
    arm_anyway: bool,
    plant_node: bool,
    mcap: bool,
}

impl Overrides {
    fn any(&self) -> bool {
        self.seed.is_some()
            || self.instance.is_some()
            || self.clock.is_some()
            || self.transport.is_some()
            || self.arm_anyway
            || self.plant_node
            || self.mcap
    }
}

/// Applies the command line's overrides and checks the scenario again; `base` is the
/// scenario file's folder, which its relative drive and controller paths are relative to.
fn apply_overrides(s: &mut Scenario, o: Overrides, base: &std::path::Path) -> anyhow::Result<()> {
    let mut f = s.file.clone();
    if let Some(v) = o.seed {
        f.seed = v;
    }
    if let Some(v) = o.instance {
        f.instance = Some(v);
    }
    if let Some(c) = o.clock {
        f.clock = c;
    }
    if let Some(t) = o.transport {
        f.transport = t;
        if f.transport == Transport::Inproc && f.monitor.enabled {
            // An in-process run has no processes to monitor; its report is the same.
            f.monitor.enabled = false;
            eprintln!("launch: --transport inproc: no monitor process (the report is complete)");
        }
    }
    if o.mcap {
        if f.transport == Transport::Inproc {
            anyhow::bail!(
                "--mcap: the monitor writes the MCAP file of an ipc run; an in-process run has no monitor"
            );
        }
        f.monitor.enabled = true;
        f.monitor.mcap = true;
    }
    if o.arm_anyway || o.plant_node {
        let flag = if o.plant_node {
            "--plant-node"
        } else {
            "--arm-anyway"
        };
        let Some(b) = f.bridge.as_mut() else {
            anyhow::bail!("{flag}: the scenario has no [bridge] table");
        };
        if o.plant_node {
            f.cpu.plant = f.cpu.board.take();
            f.bridge = None;
        } else {
            b.arm_anyway = true;
        }
    }
    // Re-check with the overrides (an inproc realtime run is refused, say).
    let resolved = Scenario::from_file(f, std::path::Path::new("(command line)"), base)?;
    s.file = resolved.file;
    s.instance = resolved.instance;
    // An external servo's `{instance}` follows `--instance`.
    s.servo = resolved.servo;
    if o.plant_node {
        // The controller was told the bridge's D; plant-node's contract is D = 0.
        s.controller.timing.delay_periods = 0;
    }
    Ok(())
}

fn run_scenario(
    file: Option<PathBuf>,
    out: Option<PathBuf>,
    overrides: Overrides,
    json: bool,
) -> Result<(), Failure> {
    let mut s = match &file {
        Some(p) => Scenario::load(p).map_err(|e| Failure::Usage(e.into()))?,
        None => Scenario::default_scenario().map_err(|e| Failure::Usage(e.into()))?,
    };
    if overrides.any() {
        let base = file
            .as_deref()
            .and_then(std::path::Path::parent)
            .unwrap_or(std::path::Path::new("."));
        apply_overrides(&mut s, overrides, base).map_err(Failure::Usage)?;
    }
    let stop = node_shell::stop_flag().map_err(|e| Failure::Other(e.into()))?;
    let opts = LaunchOptions {
        run_dir: out,
        node_exe: None,
    };
    let report = run(&s, &opts, &stop).map_err(Failure::Run)?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).map_err(|e| Failure::Other(e.into()))?
        );
    } else {
        print!("{}", render_text(&report));
    }
    if let Some(how) = &report.servo_failed {
        return Err(Failure::Run(crate::run::RunError::ServoFailed(how.clone())));
    }
    if let Some(how) = &report.link_failed {
        return Err(Failure::Run(crate::run::RunError::LinkFaulted(how.clone())));
    }
    if let Some(how) = &report.monitor_failed {
        // The loop's own report is complete; the exit code says that the monitor's
        // record is not.
        return Err(Failure::Run(crate::run::RunError::MonitorFailed(
            how.clone(),
        )));
    }
    Ok(())
}

fn paper(
    json: bool,
    plant: Option<PathBuf>,
    controller: Option<node_runtime::config_file::Source>,
    seed: u64,
) -> anyhow::Result<()> {
    let mut setup = PaperSetup {
        seed,
        ..PaperSetup::default()
    };
    if let Some(p) = plant {
        setup.drive = DriveConfig::load(&p)
            .with_context(|| format!("loading the drive model {}", p.display()))?;
    }
    if let Some(c) = controller {
        setup.controller = ControllerConfig::from_source(&c)
            .with_context(|| format!("loading the controller {c}"))?;
    }
    let report = reproduce_with(&setup, &crate::law::servo_law().lab)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", render_paper(&report));
    }
    Ok(())
}

/// The launcher whose servo runs `law` (a law of your own: see [`crate::law`]): every
/// command of `launch`, and every node process it starts, with that law in the servo.
/// A crate of yours calls it from its `main`.
pub fn main_with_law<I, T>(args: I, law: crate::law::ServoLaw) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    if let Err(held) = crate::law::set(law) {
        eprintln!("launch: the servo's law is {} already", held.name);
        return ExitCode::from(1);
    }
    main(args)
}

/// Runs the launcher (or, as `launch plant-node|servo-node|monitor|bridge-node|board-emu …`,
/// that node).
pub fn main<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let args: Vec<OsString> = args.into_iter().map(Into::into).collect();
    // The node processes of a run are this executable with the node's name first.
    if let Some(role) = args.get(1).and_then(|a| a.to_str()) {
        let rest = args[1..].to_vec();
        match role {
            "plant-node" => return plant_node::cli::main(rest),
            "servo-node" => return (crate::law::servo_law().node_main)(rest),
            "monitor" => return monitor::cli::main(rest),
            "bridge-node" => return bridge_node::main(rest),
            "board-emu" => return board_emu::cli::main(rest),
            "iox-echo" => return crate::bench::echo_main(&rest),
            _ => {}
        }
    }
    // The one path from a clap error to its exit code (2, or 0 for help and version).
    let cli = match node_shell::parse::<Cli, _, _>(&args) {
        Ok(c) => c,
        Err(code) => return code.into(),
    };
    let result = match cli.command {
        None => run_scenario(None, None, Overrides::default(), false),
        Some(Cmd::Run {
            file,
            out,
            seed,
            instance,
            clock,
            transport,
            arm_anyway,
            plant_node,
            mcap,
            json,
        }) => run_scenario(
            file,
            out,
            Overrides {
                seed,
                instance,
                clock,
                transport,
                arm_anyway,
                plant_node,
                mcap,
            },
            json,
        ),
        Some(Cmd::Paper {
            json,
            plant,
            controller,
            seed,
        }) => paper(json, plant, controller, seed).map_err(Failure::Other),
        Some(Cmd::Bench(a)) => crate::bench::run(&a).map_err(Failure::Other),
        Some(Cmd::Sweep(a)) => {
            lab::sweep::cli::main_with(&a, crate::law::servo_law().lab).map_err(Failure::Other)
        }
        Some(Cmd::Delay(a)) => lab::delay::main(&a).map_err(Failure::Other),
        Some(Cmd::Faults(a)) => crate::faults::main(&a).map_err(Failure::Other),
        Some(Cmd::Doctor(a)) => crate::doctor::run(&a).map_err(|e| match e {
            crate::doctor::DoctorError::Usage(e) => Failure::Usage(e.into()),
            e @ crate::doctor::DoctorError::Io(_) => Failure::Other(e.into()),
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Usage(e)) => {
            eprintln!("launch: {e:#}");
            Exit::BadInput.into()
        }
        Err(Failure::Run(e)) => {
            eprintln!("launch: {e}");
            e.exit_code().into()
        }
        Err(Failure::Other(e)) => {
            eprintln!("launch: {e:#}");
            Exit::Failure.into()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm_anyway() -> Overrides {
        Overrides {
            arm_anyway: true,
            ..Overrides::default()
        }
    }

    fn plant_node() -> Overrides {
        Overrides {
            plant_node: true,
            ..Overrides::default()
        }
    }

    fn scenarios_dir() -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
    }

    #[test]
    fn an_override_keeps_the_scenarios_relative_controller_path() {
        // A scenario whose controller file sits beside it, run from another folder.
        let dir = std::env::temp_dir().join(format!("launch-override-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("ctl.toml"), "mode = \"conventional\"\n").unwrap();
        let text = std::fs::read_to_string(scenarios_dir().join("lockstep.toml"))
            .unwrap()
            .replace("controller = \"paper\"", "controller = \"ctl.toml\"")
            .replace("mode = \"proposed\"", "mode = \"conventional\"");
        std::fs::write(dir.join("s.toml"), text).unwrap();
        let mut s = Scenario::load(&dir.join("s.toml")).unwrap();
        let o = Overrides {
            seed: Some(7),
            ..Overrides::default()
        };
        let applied = apply_overrides(&mut s, o, &dir);
        std::fs::remove_dir_all(&dir).unwrap();
        applied.unwrap();
        assert_eq!(s.file.seed, 7);
        assert_eq!(s.controller.mode, servo_node::Mode::Conventional);
    }

    fn bridge_scenario() -> Scenario {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/bridge.toml");
        Scenario::load(&path).unwrap()
    }

    #[test]
    fn plant_node_runs_a_bridge_scenario_over_ipc_on_the_boards_cpu_with_d_0() {
        let mut s = bridge_scenario();
        let board_cpu = s.file.cpu.board;
        assert!(s.controller.timing.delay_periods > 0);
        apply_overrides(&mut s, plant_node(), &scenarios_dir()).unwrap();
        assert!(s.file.bridge.is_none());
        assert_eq!(s.file.cpu.plant, board_cpu);
        assert_eq!(s.file.cpu.board, None);
        assert_eq!(
            s.controller.timing.delay_periods, 0,
            "plant-node's contract"
        );
        // Everything else is the scenario's own.
        let f = bridge_scenario().file;
        assert_eq!(
            (
                s.file.samples,
                s.file.seed,
                &s.file.seek,
                s.file.realtime.wait
            ),
            (f.samples, f.seed, &f.seek, f.realtime.wait)
        );
        assert_eq!(s.file.monitor.enabled, f.monitor.enabled);
    }

    #[test]
    fn a_max_delay_beyond_the_pipeline_is_refused() {
        let code = main(["launch", "delay", "--max-delay", "9"]);
        assert_eq!(code, ExitCode::from(2));
    }

    #[test]
    fn arm_anyway_sets_the_bridges_flag_and_both_need_a_bridge() {
        let mut s = bridge_scenario();
        apply_overrides(&mut s, arm_anyway(), &scenarios_dir()).unwrap();
        assert!(s.file.bridge.as_ref().unwrap().arm_anyway);
        assert!(
            s.controller.timing.delay_periods > 0,
            "D stays the bridge's"
        );
        for o in [arm_anyway(), plant_node()] {
            let mut plain = Scenario::default_scenario().unwrap();
            let e = apply_overrides(&mut plain, o, &scenarios_dir())
                .unwrap_err()
                .to_string();
            assert!(e.contains("has no [bridge] table"), "{e}");
        }
    }
}
