//! `bad-servo`: a servo that misbehaves on purpose, as an external program under the
//! launcher (`[servo] command`), so that the tests see what the drive does with it
//! (`tests/tests/external_servo.rs`; `crates/wire/CONTRACT.md`, "What the drive does with
//! a bad servo").
//!
//! ```text
//! bad-servo --instance NAME [--fault none|nan|over-range|wrong-tick|silent|next-version]
//!           [--from-sample N] [--burst B] [--exit-code C]
//! ```
//!
//! It speaks the contract through `loop-ipc`'s servo ports and answers every sample in
//! order with 0 V on both amplifiers (a quiet drive stays where it is), until sample
//! `--from-sample` (default 0), from which on it does its `--fault`:
//!
//! - `none`: nothing wrong (the baseline);
//! - `nan`: NaN on the VCM;
//! - `over-range`: for `--burst` samples (default 4) +1000 V on the VCM and −1000 V on
//!   the PZT, then as long the opposite (the head comes back to rest), then 0 V again;
//! - `wrong-tick`: each command for the tick before the one it answers;
//! - `silent`: no command and no telemetry at all;
//! - `next-version`: creates the `command` service with the next contract version's type
//!   name, and waits to be stopped.
//!
//! It ends after the plant's last sample (exit 0, or `--exit-code`), on SIGINT/SIGTERM
//! (exit 0), or when the plant is gone (exit 3).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use loop_ipc::services::{create_node, open_pubsub};
use loop_ipc::{ServoPorts, SERVO_ROLE};
use node_runtime::clock::monotonic_ns;
use wire::{Command, Instance, PositionSample, ServoTelemetry, FLAG_LAST, MODE_USER};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    None,
    Nan,
    OverRange,
    WrongTick,
    Silent,
    NextVersion,
}

struct Args {
    instance: Instance,
    fault: Fault,
    from: u64,
    burst: u64,
    exit_code: i32,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        instance: Instance::new("default").expect("a valid name"),
        fault: Fault::None,
        from: 0,
        burst: 4,
        exit_code: 0,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        let num = |v: String| v.parse::<u64>().map_err(|e| format!("{flag} {v}: {e}"));
        match flag.as_str() {
            "--instance" => a.instance = Instance::new(&value()?).map_err(|e| e.to_string())?,
            "--fault" => {
                a.fault = match value()?.as_str() {
                    "none" => Fault::None,
                    "nan" => Fault::Nan,
                    "over-range" => Fault::OverRange,
                    "wrong-tick" => Fault::WrongTick,
                    "silent" => Fault::Silent,
                    "next-version" => Fault::NextVersion,
                    f => return Err(format!("--fault {f}: not a fault")),
                }
            }
            "--from-sample" => a.from = num(value()?)?,
            "--burst" => a.burst = num(value()?)?,
            "--exit-code" => {
                a.exit_code = value()?.parse().map_err(|e| format!("--exit-code: {e}"))?
            }
            f => return Err(format!("unknown flag {f}")),
        }
    }
    Ok(a)
}

/// The voltages and the seq that answer sample `k`; `None`: no answer.
fn answer(a: &Args, k: u64) -> Option<(u64, f64, f64)> {
    if k < a.from {
        return Some((k, 0.0, 0.0));
    }
    let i = k - a.from;
    match a.fault {
        Fault::None | Fault::NextVersion => Some((k, 0.0, 0.0)),
        Fault::Nan => Some((k, f64::NAN, 0.0)),
        Fault::OverRange if i < a.burst => Some((k, 1000.0, -1000.0)),
        Fault::OverRange if i < 2 * a.burst => Some((k, -1000.0, 1000.0)),
        Fault::OverRange => Some((k, 0.0, 0.0)),
        Fault::WrongTick => Some((k.wrapping_sub(1), 0.0, 0.0)),
        Fault::Silent => None,
    }
}

fn next_version(a: &Args) -> Result<i32, String> {
    let node = create_node(SERVO_ROLE, &a.instance).map_err(|e| e.to_string())?;
    let svc = open_pubsub::<test_support::next::CommandNext>(&node, &a.instance)
        .map_err(|e| e.to_string())?;
    let _publisher = svc
        .publisher_builder()
        .create()
        .map_err(|e| format!("{e:?}"))?;
    let t0 = Instant::now();
    while !STOP.load(Ordering::Relaxed) && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(0)
}

fn serve(a: &Args) -> Result<i32, String> {
    let node = create_node(SERVO_ROLE, &a.instance).map_err(|e| e.to_string())?;
    let mut ports = ServoPorts::open(node, &a.instance, false).map_err(|e| e.to_string())?;
    ports.become_ready().map_err(|e| e.to_string())?;
    let mut idle_since = Instant::now();
    let mut seen = false;
    loop {
        if STOP.load(Ordering::Relaxed) {
            return Ok(0);
        }
        let Some(s): Option<PositionSample> = ports.receive_sample().map_err(|e| e.to_string())?
        else {
            std::hint::spin_loop();
            if idle_since.elapsed() > Duration::from_millis(200) {
                if seen && !ports.plant_present() {
                    eprintln!("bad-servo: the plant is gone");
                    return Ok(3);
                }
                idle_since = Instant::now();
            }
            continue;
        };
        idle_since = Instant::now();
        seen = true;
        let received_ns = monotonic_ns();
        if let Some((seq, u_vcm_v, u_pzt_v)) = answer(a, s.seq) {
            let sent_ns = monotonic_ns();
            ports
                .send_command(Command {
                    seq,
                    u_vcm_v,
                    u_pzt_v,
                    received_ns,
                    sent_ns,
                    ..Default::default()
                })
                .map_err(|e| e.to_string())?;
            ports
                .send_telemetry(ServoTelemetry {
                    seq: s.seq,
                    y_meas_um: s.y_meas_um,
                    u_vcm_v,
                    u_pzt_v,
                    sample_published_ns: s.published_ns,
                    received_ns,
                    sent_ns,
                    compute_ns: sent_ns - received_ns,
                    mode: MODE_USER,
                    ..Default::default()
                })
                .map_err(|e| e.to_string())?;
        }
        if s.flags & FLAG_LAST != 0 {
            return Ok(a.exit_code);
        }
    }
}

fn main() -> std::process::ExitCode {
    // SAFETY: the handler only stores to an atomic.
    unsafe {
        let handler = on_signal as extern "C" fn(libc::c_int) as *const () as libc::sighandler_t;
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
    let a = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("bad-servo: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let r = match a.fault {
        Fault::NextVersion => next_version(&a),
        _ => serve(&a),
    };
    match r {
        Ok(code) => std::process::ExitCode::from(code as u8),
        Err(e) => {
            eprintln!("bad-servo: {e}");
            std::process::ExitCode::from(1)
        }
    }
}
