//! The `dsa-shim` command line: the addresses, the seed and the fault rates in, the
//! shim run until Ctrl-C or `--seconds`, the counts out. Every node's path from the
//! arguments to the exit code ([`node_shell::main`]): 0 at the end of `--seconds` or at
//! SIGINT/SIGTERM, 2 bad input, 1 anything else.

use std::ffi::OsString;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use node_shell::{Ended, Failed};

use super::config::{Blackout, Faults, ShimConfig, WrongVersion};
use super::{Direction, Shim};

/// A value for one direction or both: `V` (both), `h2b=V`, `b2h=V`, or `h2b=V,b2h=W`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PerDirection<T> {
    h2b: Option<T>,
    b2h: Option<T>,
}

fn per_direction<T: Copy>(
    text: &str,
    value: impl Fn(&str) -> Result<T, String>,
) -> Result<PerDirection<T>, String> {
    if !text.contains('=') {
        let v = value(text)?;
        return Ok(PerDirection {
            h2b: Some(v),
            b2h: Some(v),
        });
    }
    let mut out = PerDirection {
        h2b: None,
        b2h: None,
    };
    for part in text.split(',') {
        let (dir, v) = part
            .split_once('=')
            .ok_or_else(|| format!("{part:?}: expected h2b=VALUE or b2h=VALUE"))?;
        let v = value(v)?;
        match dir {
            "h2b" => out.h2b = Some(v),
            "b2h" => out.b2h = Some(v),
            other => return Err(format!("{other:?}: a direction is h2b or b2h")),
        }
    }
    Ok(out)
}

fn rate(text: &str) -> Result<PerDirection<f64>, String> {
    per_direction(text, |v| {
        v.parse::<f64>().map_err(|e| format!("{v:?}: {e}"))
    })
}

fn ticks(text: &str) -> Result<PerDirection<u32>, String> {
    per_direction(text, |v| {
        v.parse::<u32>().map_err(|e| format!("{v:?}: {e}"))
    })
}

fn blackout(text: &str) -> Result<PerDirection<Blackout>, String> {
    per_direction(text, |v| {
        let (start, len) = v
            .split_once(':')
            .ok_or_else(|| format!("{v:?}: expected START:TICKS"))?;
        Ok(Blackout {
            start_tick: start.parse().map_err(|e| format!("{start:?}: {e}"))?,
            ticks: len.parse().map_err(|e| format!("{len:?}: {e}"))?,
        })
    })
}

fn wrong_version(text: &str) -> Result<WrongVersion, String> {
    if let Some(major) = text.strip_prefix("major=") {
        return major
            .parse()
            .map(WrongVersion::Major)
            .map_err(|e| format!("{major:?}: {e}"));
    }
    if let Some(hash) = text.strip_prefix("schema=") {
        let digits = hash.trim_start_matches("0x");
        return u32::from_str_radix(digits, 16)
            .map(WrongVersion::SchemaHash)
            .map_err(|e| format!("{hash:?}: {e}"));
    }
    Err(format!("{text:?}: expected major=N or schema=0xHASH"))
}

/// `dsa-shim`: a seeded UDP fault proxy between a bridge (host) and a DSP board.
///
/// The host sends to the shim's listening address instead of the board's. A rate is a
/// probability per datagram, for both directions (`0.01`) or per direction
/// (`h2b=0.01,b2h=0.002`; h2b is host to board). Prints the listening address at the
/// start and the counts at the end (Ctrl-C, or after --seconds).
#[derive(Debug, clap::Parser)]
#[command(name = "dsa-shim", version)]
pub struct ShimArgs {
    /// The board's address (where host datagrams go).
    #[arg(long)]
    pub board: SocketAddr,
    /// The address the host sends to.
    #[arg(long, default_value = "127.0.0.1:0")]
    pub listen: SocketAddr,
    /// The address the shim talks to the board from.
    #[arg(long, default_value = "127.0.0.1:0")]
    pub board_side: SocketAddr,
    /// Allow --listen or --board-side to be 0.0.0.0 or :: (every interface).
    #[arg(long)]
    pub allow_any_interface: bool,
    /// A TOML shim configuration (ShimConfig); the flags below override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The seed of every decision.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Drop rate.
    #[arg(long, value_parser = rate)]
    drop: Option<PerDirection<f64>>,
    /// Corruption rate (one magic byte flipped).
    #[arg(long, value_parser = rate)]
    corrupt: Option<PerDirection<f64>>,
    /// Rate of Hellos rewritten to another version.
    #[arg(long, value_parser = rate)]
    wrong_hello: Option<PerDirection<f64>>,
    /// The version a rewritten Hello claims: major=N or schema=0xHASH.
    #[arg(long, value_parser = wrong_version)]
    wrong_hello_as: Option<WrongVersion>,
    /// Delay rate.
    #[arg(long, value_parser = rate)]
    delay: Option<PerDirection<f64>>,
    /// Ticks a delayed datagram is held.
    #[arg(long, value_parser = ticks)]
    delay_ticks: Option<PerDirection<u32>>,
    /// Reorder rate (swap with the next datagram).
    #[arg(long, value_parser = rate)]
    reorder: Option<PerDirection<f64>>,
    /// Duplicate rate.
    #[arg(long, value_parser = rate)]
    duplicate: Option<PerDirection<f64>>,
    /// A blackout span START:TICKS of the board's ticks.
    #[arg(long, value_parser = blackout)]
    blackout: Option<PerDirection<Blackout>>,
    /// Stop after this many seconds (default: at Ctrl-C).
    #[arg(long)]
    pub seconds: Option<f64>,
}

impl ShimArgs {
    /// The configuration these arguments ask for (the file's, then the flags').
    pub fn config(&self) -> Result<ShimConfig, String> {
        let mut c = match &self.config {
            Some(path) => node_runtime::config_file::load(path).map_err(|e| e.to_string())?,
            None => ShimConfig::new(self.board),
        };
        c.board = self.board;
        c.listen.bind = self.listen;
        c.board_side.bind = self.board_side;
        c.listen.allow_any_interface |= self.allow_any_interface;
        c.board_side.allow_any_interface |= self.allow_any_interface;
        if let Some(seed) = self.seed {
            c.seed = seed;
        }
        for d in Direction::BOTH {
            let faults = match d {
                Direction::HostToBoard => &mut c.host_to_board,
                Direction::BoardToHost => &mut c.board_to_host,
            };
            self.apply(d, faults);
        }
        c.validate().map_err(|e| e.to_string())?;
        Ok(c)
    }

    fn apply(&self, d: Direction, f: &mut Faults) {
        fn pick<T: Copy>(v: &Option<PerDirection<T>>, d: Direction) -> Option<T> {
            let v = (*v)?;
            match d {
                Direction::HostToBoard => v.h2b,
                Direction::BoardToHost => v.b2h,
            }
        }
        let set = |slot: &mut f64, v: &Option<PerDirection<f64>>| {
            if let Some(x) = pick(v, d) {
                *slot = x;
            }
        };
        set(&mut f.drop, &self.drop);
        set(&mut f.corrupt, &self.corrupt);
        set(&mut f.wrong_hello, &self.wrong_hello);
        set(&mut f.delay, &self.delay);
        set(&mut f.reorder, &self.reorder);
        set(&mut f.duplicate, &self.duplicate);
        if let Some(t) = pick(&self.delay_ticks, d) {
            f.delay_ticks = t;
        }
        if let Some(b) = pick(&self.blackout, d) {
            f.blackout = Some(b);
        }
        if let Some(v) = self.wrong_hello_as {
            f.wrong_hello_as = v;
        }
    }
}

/// Runs `dsa-shim` with these arguments (the binary's whole `main`).
pub fn main(args: impl IntoIterator<Item = OsString>) -> std::process::ExitCode {
    node_shell::main("dsa-shim", args, |args: ShimArgs| match run(&args) {
        Ok(counts) => Ended::with_line(false, || counts),
        Err(e) => Ended::failed(true, &e),
    })
}

/// Runs the shim until `--seconds` or SIGINT/SIGTERM; the counts, as text.
fn run(args: &ShimArgs) -> Result<String, Failed> {
    let config = args.config().map_err(Failed::bad_input)?;
    let deadline = match args.seconds {
        Some(s) if s.is_finite() && s >= 0.0 => Some(Instant::now() + Duration::from_secs_f64(s)),
        Some(s) => {
            return Err(Failed::bad_input(format!(
                "--seconds = {s}: allowed: 0 or more"
            )))
        }
        None => None,
    };
    let stop = node_shell::stop_flag().map_err(Failed::other)?;
    let shim = Shim::spawn(config).map_err(Failed::other)?;
    println!(
        "dsa-shim: host sends to {}; board {} sees us as {}; seed {}",
        shim.listen_addr(),
        config.board,
        shim.board_side_addr(),
        config.seed
    );
    while !stop.load(Ordering::Relaxed) && deadline.is_none_or(|d| Instant::now() < d) {
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(shim.stop().counts.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn parse(extra: &[&str]) -> ShimArgs {
        let mut argv = vec!["dsa-shim", "--board", "127.0.0.1:9000"];
        argv.extend_from_slice(extra);
        ShimArgs::try_parse_from(argv).unwrap()
    }

    #[test]
    fn rates_apply_to_both_directions_or_to_the_one_named() {
        let c = parse(&[
            "--drop",
            "0.25",
            "--delay",
            "h2b=0.5,b2h=0.1",
            "--delay-ticks",
            "b2h=3",
        ])
        .config()
        .unwrap();
        assert_eq!((c.host_to_board.drop, c.board_to_host.drop), (0.25, 0.25));
        assert_eq!((c.host_to_board.delay, c.board_to_host.delay), (0.5, 0.1));
        assert_eq!(
            (c.host_to_board.delay_ticks, c.board_to_host.delay_ticks),
            (1, 3)
        );
        let c = parse(&[
            "--blackout",
            "b2h=100:40",
            "--wrong-hello",
            "h2b=1",
            "--wrong-hello-as",
            "schema=0xdeadbeef",
            "--seed",
            "9",
        ])
        .config()
        .unwrap();
        assert_eq!(
            c.board_to_host.blackout,
            Some(Blackout {
                start_tick: 100,
                ticks: 40
            })
        );
        assert_eq!(c.host_to_board.blackout, None);
        assert_eq!(c.host_to_board.wrong_hello, 1.0);
        assert_eq!(
            c.host_to_board.wrong_hello_as,
            WrongVersion::SchemaHash(0xDEAD_BEEF)
        );
        assert_eq!(c.seed, 9);
    }

    #[test]
    fn a_bad_rate_is_refused_naming_the_field() {
        let err = parse(&["--reorder", "b2h=2"]).config().unwrap_err();
        assert_eq!(
            err,
            "board_to_host.reorder = 2: a probability per datagram; allowed: 0 to 1"
        );
        assert!(ShimArgs::try_parse_from([
            "dsa-shim",
            "--board",
            "127.0.0.1:1",
            "--drop",
            "up=0.1"
        ])
        .is_err());
        let err = parse(&["--listen", "0.0.0.0:0"]).config().unwrap_err();
        assert!(err.starts_with("listen.bind = 0.0.0.0:0"), "{err}");
    }
}
