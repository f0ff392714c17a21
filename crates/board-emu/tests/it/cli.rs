//! The `board-emu` binary: it prints its address, runs a bounded virtual run to its end
//! and writes its files; bad input is refused naming the field, exit 2.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use crate::rig::{command_for, hello, Scratch, SESSION, WATCHDOG};
use bridge_link::{Endpoint, EndpointConfig};
use dsa_protocol::{decode, Arm, Frame, Message, MAX_FRAME_LEN};

const BIN: &str = env!("CARGO_BIN_EXE_board-emu");

/// Runs the binary for a bounded virtual run of 5 ticks (with `extra` flags) as a host
/// would, to its end; its folder, where it wrote its files.
fn five_tick_run(tag: &str, extra: &[&str]) -> Scratch {
    let dir = Scratch::new(tag);
    let mut child = Command::new(BIN)
        .args(["--clock", "virtual", "--samples", "5"])
        .args(extra)
        .arg("--out")
        .arg(&dir.0)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    let addr = first
        .strip_prefix("board-emu: listening on ")
        .unwrap_or_else(|| panic!("{first}"))
        .parse()
        .unwrap();
    let host = Endpoint::bind(&EndpointConfig::default()).unwrap();
    let mut out = [0u8; MAX_FRAME_LEN];
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut send = |m| host.send_frame(&Frame::new(m), &mut out, addr).unwrap();
    send(hello(SESSION, 25_000, 10_000, 0));
    send(Message::Arm(Arm {
        session_id: SESSION,
    }));
    let start = std::time::Instant::now();
    let mut n = 0;
    while n < 5 {
        assert!(start.elapsed() < WATCHDOG, "watchdog: the binary's samples");
        let Some((len, _)) = host.recv(&mut buf).unwrap() else {
            host.wait_readable(Duration::from_millis(5)).unwrap();
            continue;
        };
        if let Message::Sample(s) = decode(&buf[..len]).unwrap().message {
            send(command_for(&s, n));
            n += 1;
        }
    }
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0));
    let last = lines.next().unwrap().unwrap();
    assert!(last.starts_with("board-emu: 5 ticks (answered 5"), "{last}");
    dir
}

#[test]
fn the_binary_runs_a_bounded_virtual_run_and_writes_truth_and_summary() {
    let dir = five_tick_run("cli", &[]);
    let rows: Vec<wire::PlantTruth> = wire::trace::read_csv(&dir.0.join("truth.csv")).unwrap();
    assert_eq!(rows.len(), 5);
    let json = std::fs::read_to_string(dir.0.join("summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(
        (v["ticks"].as_u64(), v["outcome"].as_str()),
        (Some(5), Some("completed"))
    );
    assert_eq!(v["session_id"].as_u64(), Some(SESSION));
}

#[test]
fn a_board_with_its_truth_off_writes_its_summary_and_no_truth() {
    // A board as hardware is: nobody knows its head's true position.
    let dir = five_tick_run("cli-no-truth", &["--no-truth"]);
    assert!(!dir.0.join("truth.csv").exists());
    let json = std::fs::read_to_string(dir.0.join("summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(
        (v["ticks"].as_u64(), v["outcome"].as_str()),
        (Some(5), Some("completed"))
    );
    assert_eq!(
        (v["trace_rows"].as_u64(), v["trace_dropped"].as_u64()),
        (Some(0), Some(0))
    );
    // The same as a configuration key.
    let path = dir.0.join("board.toml");
    std::fs::write(&path, "truth = false\n").unwrap();
    let cfg = board_emu::config::BoardConfig::load(&path).unwrap();
    assert!(!cfg.truth && cfg.plan().unwrap().trace_capacity == 0);
    assert!(board_emu::config::BoardConfig::default().truth);
}

#[test]
fn a_bad_configuration_is_refused_naming_the_field_with_exit_2() {
    let dir = Scratch::new("cli-bad");
    let path = dir.0.join("board.toml");
    std::fs::write(&path, "watchdog_ticks = 0\n").unwrap();
    let out = Command::new(BIN)
        .arg("--config")
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("watchdog_ticks 0 is outside 1..=400000"),
        "{err}"
    );
}
