//! The process harness of the servo's process tests (`node.rs`, `faults.rs`): the real
//! binary with a trace and a summary in a folder of its own, its exit, and the checks
//! every test makes.
#![allow(dead_code)] // each module uses its own part of it

use std::path::PathBuf;
use std::process::{Child, Command as Process, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use loop_ipc::services::instance_services_exist;
use node_runtime::clock::monotonic_ns;
use wire::trace::read_csv;
use wire::{Instance, PositionSample, ServoTelemetry};

pub const BIN: &str = env!("CARGO_BIN_EXE_servo-node");
pub const TS_NS: u32 = 25_000;
pub const TD_NS: u32 = 10_000;

pub fn unique(tag: &str) -> Instance {
    test_support::unique_instance(&format!("servotest-{tag}"))
}

pub fn sample(seq: u64, y_meas_um: f64, flags: u32) -> PositionSample {
    PositionSample {
        seq,
        t_s: seq as f64 * TS_NS as f64 * 1e-9,
        y_meas_um,
        published_ns: monotonic_ns(),
        ts_ns: TS_NS,
        td_ns: TD_NS,
        flags,
        ..Default::default()
    }
}

/// The servo binary, with a trace and a summary in a folder of its own.
pub struct Servo {
    child: Option<Child>,
    dir: PathBuf,
}

pub struct Exit {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
    pub elapsed: Duration,
}

impl Servo {
    pub fn spawn(inst: &Instance, extra: &[&str]) -> Self {
        let dir = std::env::temp_dir().join(format!("servo-node-test-{inst}"));
        std::fs::create_dir_all(&dir).unwrap();
        let mut args: Vec<String> = vec![
            "run".into(),
            "--instance".into(),
            inst.to_string(),
            "--trace".into(),
            dir.join("trace.csv").display().to_string(),
            "--trace-capacity".into(),
            "20000".into(),
            "--summary".into(),
            dir.join("summary.json").display().to_string(),
        ];
        if !extra.contains(&"--peer-timeout-s") {
            args.extend(["--peer-timeout-s".to_string(), "10".to_string()]);
        }
        args.extend(extra.iter().map(|s| s.to_string()));
        let child = Process::new(BIN)
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        Self {
            child: Some(child),
            dir,
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().unwrap().id()
    }

    pub fn wait_exit(&mut self, timeout: Duration) -> Exit {
        let t0 = Instant::now();
        let mut child = self.child.take().expect("waited twice");
        loop {
            if child.try_wait().unwrap().is_some() {
                break;
            }
            if t0.elapsed() > timeout {
                let _ = child.kill();
                let out = child.wait_with_output().unwrap();
                panic!(
                    "servo-node did not end within {timeout:?}; stderr: {}",
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        let elapsed = t0.elapsed();
        let out = child.wait_with_output().unwrap();
        Exit {
            status: out.status,
            stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
            elapsed,
        }
    }

    pub fn trace(&self) -> Vec<ServoTelemetry> {
        read_csv(&self.dir.join("trace.csv")).unwrap()
    }

    pub fn summary(&self) -> serde_json::Value {
        let text = std::fs::read_to_string(self.dir.join("summary.json")).unwrap();
        serde_json::from_str(&text).unwrap()
    }
}

impl Drop for Servo {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

pub fn servo_cli(args: &[&str]) -> Exit {
    let t0 = Instant::now();
    let out = Process::new(BIN).args(args).output().unwrap();
    Exit {
        status: out.status,
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        elapsed: t0.elapsed(),
    }
}

pub fn assert_exit(e: &Exit, code: i32) {
    assert_eq!(
        e.status.code(),
        Some(code),
        "stdout: {}\nstderr: {}",
        e.stdout,
        e.stderr
    );
}

pub fn assert_nothing_left(inst: &Instance) {
    assert!(
        !instance_services_exist(inst),
        "services of instance {inst} are left behind"
    );
}
