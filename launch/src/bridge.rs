//! The scenario's `[bridge]` table: the plant process swapped for a board behind a
//! UDP link (bridge-node on the loop's side, a board or the board emulator on the other),
//! with the link delay D the controller is then told.

use std::net::SocketAddr;

use serde::{Deserialize, Serialize};

/// Where the board is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoardAt {
    /// Start `board-emu` (the emulated drive behind the protocol) on loopback.
    Emulator,
}

/// `[bridge]` of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeConfig {
    /// The link delay D, whole periods (0..=8): the board applies command k at
    /// t_k + Td + D·Ts. The controller is told it (its `timing.delay_periods` becomes
    /// this). Default 0.
    #[serde(default)]
    pub delay_periods: u32,
    /// `"emulator"` (start board-emu on loopback, the default) or a board's UDP address
    /// (`"192.168.1.50:7401"`).
    #[serde(default = "emulator")]
    pub board: String,
    /// The bridge's own UDP address (default `"127.0.0.1:0"`, loopback on a free port).
    #[serde(default = "loopback_any_port")]
    pub bind: String,
    /// Allow `bind` to be every interface (`0.0.0.0`); default false.
    #[serde(default)]
    pub allow_any_interface: bool,
    /// Pings of the link test before arming (1..=100000). Default 2000.
    #[serde(default = "default_pings")]
    pub link_test_pings: u32,
    /// The servo's compute time the link verdict reserves, µs. Default 5.
    #[serde(default = "default_compute_us")]
    pub servo_compute_us: f64,
    /// The bridge's leaky error counter limit (hm2_eth: 10). Default 10.
    #[serde(default = "default_error_limit")]
    pub error_limit: u32,
    /// Arm even when the link test says the link cannot meet D. Default false.
    #[serde(default)]
    pub arm_anyway: bool,
    /// The emulator's watchdog: ticks without a valid datagram before it takes its safe
    /// state (1..=40000). Default 200 (5 ms at 40 kHz, hm2_eth's).
    #[serde(default = "default_watchdog")]
    pub watchdog_ticks: u32,
    /// The emulator's lockstep loss timeout, ms (1..=60000): how long a tick waits for a
    /// command before it counts it lost. Default 100.
    #[serde(default = "default_loss_timeout")]
    pub loss_timeout_ms: u32,
}

fn emulator() -> String {
    "emulator".into()
}
fn loopback_any_port() -> String {
    "127.0.0.1:0".into()
}
fn default_pings() -> u32 {
    2000
}
fn default_compute_us() -> f64 {
    5.0
}
fn default_error_limit() -> u32 {
    10
}
fn default_watchdog() -> u32 {
    200
}
fn default_loss_timeout() -> u32 {
    100
}

/// Where the board is, resolved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Board {
    /// The emulator, started by the launcher.
    Emulator,
    /// A board at this address.
    At(SocketAddr),
}

impl BridgeConfig {
    /// Checks the keys; the error is (dotted key, value, what is allowed).
    pub fn check(&self) -> Result<Board, (String, String, String)> {
        let bad = |k: &str, v: String, a: &str| Err((format!("bridge.{k}"), v, a.to_string()));
        if self.delay_periods > node_runtime::MAX_DELAY_PERIODS {
            return bad(
                "delay_periods",
                self.delay_periods.to_string(),
                "must be in 0..=8 (whole periods beyond Td)",
            );
        }
        let board = if self.board == "emulator" {
            Board::Emulator
        } else {
            match self.board.parse::<SocketAddr>() {
                Ok(a) => Board::At(a),
                Err(_) => {
                    return bad(
                        "board",
                        format!("{:?}", self.board),
                        "must be \"emulator\" or a UDP address such as \"192.168.1.50:7401\"",
                    )
                }
            }
        };
        let bind = match self.bind.parse::<SocketAddr>() {
            Ok(a) => a,
            Err(_) => {
                return bad(
                    "bind",
                    format!("{:?}", self.bind),
                    "must be a UDP address such as \"127.0.0.1:0\"",
                )
            }
        };
        if bind.ip().is_unspecified() && !self.allow_any_interface {
            return bad(
                "bind",
                format!("{:?}", self.bind),
                "binds every interface: set bridge.allow_any_interface = true to allow it",
            );
        }
        if !(1..=100_000).contains(&self.link_test_pings) {
            return bad(
                "link_test_pings",
                self.link_test_pings.to_string(),
                "must be in 1..=100000",
            );
        }
        if !(self.servo_compute_us.is_finite() && (0.0..=1000.0).contains(&self.servo_compute_us)) {
            return bad(
                "servo_compute_us",
                self.servo_compute_us.to_string(),
                "must be in 0..=1000 µs",
            );
        }
        if !(3..=1000).contains(&self.error_limit) {
            return bad(
                "error_limit",
                self.error_limit.to_string(),
                "must be in 3..=1000 (above the +2 of one error)",
            );
        }
        if !(1..=40_000).contains(&self.watchdog_ticks) {
            return bad(
                "watchdog_ticks",
                self.watchdog_ticks.to_string(),
                "must be in 1..=40000",
            );
        }
        if !(1..=60_000).contains(&self.loss_timeout_ms) {
            return bad(
                "loss_timeout_ms",
                self.loss_timeout_ms.to_string(),
                "must be in 1..=60000",
            );
        }
        Ok(board)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(t: &str) -> BridgeConfig {
        toml::from_str(t).unwrap()
    }

    #[test]
    fn the_defaults_are_an_emulator_on_loopback_with_hm2_eths_limits() {
        let b = parse("");
        assert_eq!(b.check(), Ok(Board::Emulator));
        assert_eq!(
            (b.delay_periods, b.error_limit, b.watchdog_ticks),
            (0, 10, 200)
        );
        assert_eq!(b.bind, "127.0.0.1:0");
    }

    #[test]
    fn bad_keys_are_named_with_what_is_allowed() {
        for (text, key, allowed) in [
            ("delay_periods = 9", "bridge.delay_periods", "0..=8"),
            (
                "board = \"dsp\"",
                "bridge.board",
                "\"emulator\" or a UDP address",
            ),
            (
                "bind = \"0.0.0.0:7000\"",
                "bridge.bind",
                "allow_any_interface",
            ),
            (
                "link_test_pings = 0",
                "bridge.link_test_pings",
                "1..=100000",
            ),
            (
                "servo_compute_us = -1.0",
                "bridge.servo_compute_us",
                "0..=1000",
            ),
            ("error_limit = 2", "bridge.error_limit", "3..=1000"),
            ("watchdog_ticks = 0", "bridge.watchdog_ticks", "1..=40000"),
            ("loss_timeout_ms = 0", "bridge.loss_timeout_ms", "1..=60000"),
        ] {
            let (k, _, a) = parse(text).check().unwrap_err();
            assert_eq!(k, key, "{text}");
            assert!(a.contains(allowed), "{text}: {a}");
        }
        assert!(
            toml::from_str::<BridgeConfig>("delay = 3").is_err(),
            "unknown keys refused"
        );
        let any = parse("bind = \"0.0.0.0:7000\"\nallow_any_interface = true");
        assert!(any.check().is_ok());
        let at = parse("board = \"10.0.0.2:7401\"").check().unwrap();
        assert_eq!(at, Board::At("10.0.0.2:7401".parse().unwrap()));
    }
}
