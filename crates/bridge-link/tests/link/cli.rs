//! The `dsa-shim` binary: arguments in, the shim running, the counts out.

use std::net::SocketAddr;
use std::path::Path;
use std::process::Command;

use dsa_protocol::{Frame, MAX_FRAME_LEN};
use node_runtime::procs::Child;

use crate::rig::{command, loopback, until, WATCHDOG};

const BIN: &str = env!("CARGO_BIN_EXE_dsa-shim");

#[test]
fn the_binary_forwards_until_ctrl_c_and_prints_the_counts() {
    let board = loopback();
    let logs = std::env::temp_dir().join(format!("dsa-shim-cli-{}", std::process::id()));
    std::fs::create_dir_all(&logs).unwrap();
    let args = ["--board", &board.local_addr().to_string(), "--seed", "5"].map(String::from);
    let mut child = Child::spawn(Path::new(BIN), &args, &logs, "dsa-shim").unwrap();
    // "dsa-shim: host sends to 127.0.0.1:PORT; board ..."
    let listen: SocketAddr = child
        .wait_for_stdout(WATCHDOG, |l| {
            l.split("host sends to ")
                .nth(1)?
                .split(';')
                .next()?
                .parse()
                .ok()
        })
        .unwrap();
    let host = loopback();
    let mut buf = [0u8; MAX_FRAME_LEN];
    host.send_frame(&Frame::new(command(1)), &mut buf, listen)
        .unwrap();
    let mut got = Vec::new();
    until("the board gets the command", || {
        let _ = board.wait_readable(std::time::Duration::from_millis(10));
        let mut buf = [0u8; MAX_FRAME_LEN];
        if let Some((len, _)) = board.recv(&mut buf).unwrap() {
            got.push(buf[..len].to_vec());
        }
        !got.is_empty()
    });
    child.signal(libc::SIGINT);
    let status = child.wait(WATCHDOG).unwrap();
    let rest = child.stdout();
    drop(child);
    let _ = std::fs::remove_dir_all(&logs);
    assert_eq!(
        status.code(),
        Some(0),
        "stopped by SIGINT, as asked; stdout {rest}"
    );
    assert!(
        rest.contains("host_to_board: received 1, forwarded 1, dropped 0"),
        "{rest}"
    );
    assert!(rest.contains("board_to_host: received 0"), "{rest}");
}

#[test]
fn a_bad_rate_exits_with_bad_input_naming_the_field() {
    let out = Command::new(BIN)
        .args([
            "--board",
            "127.0.0.1:9",
            "--drop",
            "b2h=1.5",
            "--seconds",
            "0",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("board_to_host.drop = 1.5: a probability per datagram; allowed: 0 to 1"),
        "{err}"
    );
}

#[test]
fn seconds_ends_a_clean_run_with_exit_0() {
    let out = Command::new(BIN)
        .args(["--board", "127.0.0.1:9", "--seconds", "0.05"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("host_to_board: received 0"), "{text}");
}
