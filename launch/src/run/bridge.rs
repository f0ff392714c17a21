//! The plant side of a `[bridge]` run: the board emulator (when the scenario asks for
//! it) and bridge-node in plant-node's place, each with its command line built from the
//! scenario.
//!
//! The emulator gets a `board.toml` written into the run directory (the drive, the seed,
//! the `[safety]` overrides, its watchdog and clock; `clock = "lockstep"` is its virtual
//! clock) and binds a free loopback port, which it prints (`board-emu: listening on
//! ADDR`); the launcher reads it from `board-emu.out` and hands it to the bridge. The
//! emulator writes `truth.csv` (the physics, as plant-node does) and `summary.json`; the
//! bridge writes `bridge.json` (the link test, the link's counts) and [`LINK_CSV`] (the
//! link as the host saw it, every tick), of which a board that writes no truth (any
//! board but the emulator) is reported: the measured view, "measured (no truth)".

use std::net::SocketAddr;
use std::path::Path;
use std::time::{Duration, Instant};

use board_emu::config::{BoardClock, BoardConfig};
use node_runtime::ClockMode;

use super::RunError;
use crate::bridge::{Board, BridgeConfig};
use crate::scenario::Scenario;

/// The board's configuration file in the run directory.
pub const BOARD_TOML: &str = "board.toml";
/// The bridge's link trace in the run directory: every `PlantTruth` it published (the
/// measured position, the sample's arrival, the servo's answer, whether the board held,
/// its safe state and counts; the physics NaN).
pub const LINK_CSV: &str = "link.csv";
/// The line board-emu prints once bound.
const LISTENING: &str = "board-emu: listening on ";

/// The scenario's `[bridge]` and where its board is (None: not a bridge run).
pub fn of(s: &Scenario) -> Option<(&BridgeConfig, Board)> {
    let b = s.file.bridge.as_ref()?;
    let at = b.check().expect("Scenario::from_file checked [bridge]");
    Some((b, at))
}

/// The emulator's configuration for this run.
pub fn board_config(s: &Scenario, b: &BridgeConfig, dir: &Path) -> BoardConfig {
    BoardConfig {
        drive: s.drive_source.path().map(Path::to_path_buf),
        seed: s.file.seed,
        disturbances_from_sample: s.file.disturbances_from_sample,
        trip_after_misses: s.file.safety.trip_after_misses,
        safe_output: s.file.safety.safe_output,
        watchdog_ticks: b.watchdog_ticks,
        clock: match s.file.clock {
            ClockMode::Lockstep => BoardClock::Virtual,
            ClockMode::Realtime => BoardClock::Realtime,
        },
        loss_timeout_ms: u64::from(b.loss_timeout_ms),
        samples: Some(s.file.samples),
        out_dir: Some(dir.to_path_buf()),
        spin_margin_us: u64::from(s.file.realtime.spin_margin_us),
        ..BoardConfig::default()
    }
}

/// Writes `board.toml`; returns the emulator's command line.
pub fn board_args(s: &Scenario, b: &BridgeConfig, dir: &Path) -> Result<Vec<String>, RunError> {
    let cfg = board_config(s, b, dir);
    let text = toml::to_string(&cfg)
        .map_err(|e| RunError::Setup(format!("cannot write {BOARD_TOML}: {e}")))?;
    let path = dir.join(BOARD_TOML);
    std::fs::write(&path, text)
        .map_err(|e| RunError::Setup(format!("cannot write {}: {e}", path.display())))?;
    let mut a = vec![
        "--config".into(),
        path.display().to_string(),
        "--quiet".into(),
    ];
    a.extend(super::args::rt_of(s, s.file.cpu.board).to_args());
    Ok(a)
}

/// The address the emulator printed in `out` (its stdout file), once it is there.
pub fn listening_addr(out: &Path) -> Option<SocketAddr> {
    let text = std::fs::read_to_string(out).ok()?;
    text.lines()
        .find_map(|l| l.strip_prefix(LISTENING))
        .and_then(|a| a.trim().parse().ok())
}

/// Waits for the emulator's address (or `give_up` after `timeout`).
pub fn wait_listening(
    out: &Path,
    timeout: Duration,
    mut alive: impl FnMut() -> Result<(), RunError>,
) -> Result<SocketAddr, RunError> {
    let t0 = Instant::now();
    loop {
        if let Some(a) = listening_addr(out) {
            return Ok(a);
        }
        alive()?;
        if t0.elapsed() > timeout {
            return Err(RunError::Setup(format!(
                "board-emu printed no address in {} after {timeout:?}",
                out.display()
            )));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The bridge's command line for this run, against the board at `board`.
pub fn bridge_args(s: &Scenario, b: &BridgeConfig, board: SocketAddr, dir: &Path) -> Vec<String> {
    let t = &s.controller.timing;
    let mut a = vec![
        "--instance".to_string(),
        s.instance.to_string(),
        "--board".into(),
        board.to_string(),
        "--bind".into(),
        b.bind.clone(),
        "--ts-s".into(),
        format!("{:?}", t.ts_s),
        "--td-s".into(),
        format!("{:?}", t.td_s),
        "--delay-periods".into(),
        b.delay_periods.to_string(),
        "--clock".into(),
        s.file.clock.as_str().into(),
        "--samples".into(),
        s.file.samples.to_string(),
        "--link-test-pings".into(),
        b.link_test_pings.to_string(),
        "--servo-compute-us".into(),
        format!("{:?}", b.servo_compute_us),
        "--error-limit".into(),
        b.error_limit.to_string(),
        "--wait".into(),
        s.file.realtime.wait.as_str().into(),
        "--summary".into(),
        dir.join("bridge.json").display().to_string(),
        "--trace".into(),
        dir.join(LINK_CSV).display().to_string(),
        "--trace-capacity".into(),
        s.file.samples.to_string(),
    ];
    if b.allow_any_interface {
        a.push("--allow-any-interface".into());
    }
    if b.arm_anyway {
        a.push("--arm-anyway".into());
    }
    a.extend(super::args::rt_of(s, s.file.cpu.plant).to_args());
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn scenario(extra: &str) -> Scenario {
        let text = format!(
            "name = \"b\"\nclock = \"lockstep\"\nsamples = 400\n[bridge]\ndelay_periods = 3\n{extra}"
        );
        let file: crate::scenario::ScenarioFile = toml::from_str(&text).unwrap();
        Scenario::from_file(file, Path::new("b.toml"), Path::new(".")).unwrap()
    }

    #[test]
    fn the_bridges_command_line_parses_back_to_the_scenarios_contract() {
        let mut s = scenario("link_test_pings = 50");
        s.file.realtime.wait = node_runtime::WaitMode::Event;
        let (b, at) = of(&s).unwrap();
        assert_eq!(at, Board::Emulator);
        assert_eq!(
            s.controller.timing.delay_periods, 3,
            "the controller is told D"
        );
        let addr: SocketAddr = "127.0.0.1:7401".parse().unwrap();
        let mut argv = vec!["bridge-node".to_string()];
        argv.extend(bridge_args(&s, b, addr, &std::env::temp_dir()));
        let t = &s.controller.timing;
        let parsed = bridge_node::BridgeArgs::try_parse_from(argv).unwrap();
        assert_eq!(
            (parsed.ts_s, parsed.td_s, parsed.delay_periods),
            (t.ts_s, t.td_s, 3)
        );
        let plan = parsed.plan().unwrap();
        assert_eq!((plan.timing.ts_ns, plan.timing.td_ns), (25_000, 10_000));
        assert_eq!(
            (parsed.board, parsed.samples, parsed.link_test_pings),
            (addr, Some(400), 50)
        );
        assert_eq!(
            parsed.trace.trace,
            Some(std::env::temp_dir().join(LINK_CSV)),
            "the link trace, for a board without truth"
        );
        assert_eq!(plan.trace_capacity, 400);
        assert_eq!(parsed.clock, ClockMode::Lockstep);
        assert_eq!(
            parsed.wait,
            node_runtime::WaitMode::Event,
            "the bridge waits as the servo does"
        );
        assert!(parsed.plan().is_ok());
    }

    #[test]
    fn the_emulator_runs_the_scenarios_drive_on_its_virtual_clock_in_lockstep() {
        let s = scenario("watchdog_ticks = 40");
        let (b, _) = of(&s).unwrap();
        let c = board_config(&s, b, Path::new("/tmp/run"));
        assert_eq!(
            (c.clock, c.watchdog_ticks, c.samples),
            (BoardClock::Virtual, 40, Some(400))
        );
        let text = toml::to_string(&c).unwrap();
        let back: BoardConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, c, "board.toml reads back as written");
        assert_eq!(
            listening_addr(Path::new("/nonexistent/board-emu.out")),
            None,
            "no file, no address"
        );
    }
}
