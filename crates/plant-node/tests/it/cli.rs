//! The `plant-node` binary: replay round trip and refusals, bode output, help texts.

use std::process::Command;

use plant_node::replay::{parse_input, replay, OUTPUT_HEADER};
use plant_node::{Drive, DriveConfig};

use crate::TempDir;

const BIN: &str = env!("CARGO_BIN_EXE_plant-node");

fn input_csv(rows: usize) -> String {
    let mut s = String::from("t_s,u_vcm_v,u_pzt_v\n");
    for k in 0..rows {
        let t = k as f64 * 25e-6;
        s.push_str(&format!(
            "{t},{},{}\n",
            0.01 * (k % 3) as f64,
            if k > 10 { 1.0 } else { 0.0 }
        ));
    }
    s
}

fn entries(dir: &TempDir) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(&dir.0)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn replay_round_trips_a_small_file_exactly_like_the_library() {
    let dir = TempDir::new("replay-ok");
    let text = input_csv(50);
    std::fs::write(dir.path("u.csv"), &text).unwrap();
    let out = Command::new(BIN)
        .args(["replay", "--input"])
        .arg(dir.path("u.csv"))
        .arg("--output")
        .arg(dir.path("y.csv"))
        .args(["--seed", "3"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(entries(&dir), ["u.csv", "y.csv"]);

    let mut drive = Drive::new(&DriveConfig::default(), 3).unwrap();
    let rows = parse_input(&text, drive.ts_s()).unwrap();
    let want = replay(&mut drive, &rows);
    let got = std::fs::read_to_string(dir.path("y.csv")).unwrap();
    let mut lines = got.lines();
    assert_eq!(lines.next(), Some(OUTPUT_HEADER));
    let body: Vec<&str> = lines.collect();
    assert_eq!(body.len(), 50);
    for (line, s) in body.iter().zip(&want) {
        // Rust prints the shortest string that parses back to the same f64: exact.
        let v: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        assert_eq!(v, [s.t_s, s.y_um, s.yv_um, s.yp_um, s.y_meas_um, s.d_um]);
    }
    // Row 0 is the state before the first command; the PZT step of row 11 shows from row 12.
    assert_eq!(want[11].yp_um, 0.0);
    assert!(want[12].yp_um > 0.0);
}

fn refused(text: &str, line: &str) {
    let dir = TempDir::new("replay-bad");
    std::fs::write(dir.path("u.csv"), text).unwrap();
    let out = Command::new(BIN)
        .args(["replay", "--input"])
        .arg(dir.path("u.csv"))
        .arg("--output")
        .arg(dir.path("y.csv"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(line), "stderr `{err}` should name `{line}`");
    assert_eq!(entries(&dir), ["u.csv"], "nothing may be written");
}

#[test]
fn replay_refuses_a_malformed_file_with_its_line_number_and_writes_nothing() {
    let good = input_csv(20);
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[7] = "0.000150,abc,0".into();
    refused(&(lines.join("\n") + "\n"), "line 8");
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    // Line 14 holds row 12 and should be at 0.0003; repeating row 11's time is refused.
    lines[13] = "0.000275,0,0".into();
    refused(&(lines.join("\n") + "\n"), "line 14");
    refused(
        &good.replace("t_s,u_vcm_v,u_pzt_v", "t,u_vcm_v,u_pzt_v"),
        "line 1",
    );
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[4] = "0.000075,0".into();
    refused(&(lines.join("\n") + "\n"), "line 5");
}

#[test]
fn replay_with_a_broken_plant_file_is_refused_and_writes_nothing() {
    let dir = TempDir::new("replay-plant");
    std::fs::write(dir.path("u.csv"), input_csv(5)).unwrap();
    std::fs::write(dir.path("drive.toml"), "[timing]\nts_s = 25e-6\n").unwrap();
    let out = Command::new(BIN)
        .args(["replay", "--plant"])
        .arg(dir.path("drive.toml"))
        .arg("--input")
        .arg(dir.path("u.csv"))
        .arg("--output")
        .arg(dir.path("y.csv"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing field"));
    assert_eq!(entries(&dir), ["drive.toml", "u.csv"]);
}

#[test]
fn bode_prints_the_header_and_one_row_per_point() {
    for (args, rows) in [
        (vec!["bode"], 400),
        (vec!["bode", "--points", "37", "--compensated"], 37),
    ] {
        let out = Command::new(BIN).args(&args).output().unwrap();
        assert!(out.status.success());
        let text = String::from_utf8(out.stdout).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("freq_hz,vcm_mag_db,vcm_phase_deg,pzt_mag_db,pzt_phase_deg")
        );
        let body: Vec<&str> = lines.collect();
        assert_eq!(body.len(), rows, "{args:?}");
        let first: Vec<f64> = body[0].split(',').map(|c| c.parse().unwrap()).collect();
        let last: Vec<f64> = body[rows - 1]
            .split(',')
            .map(|c| c.parse().unwrap())
            .collect();
        assert_eq!((first[0], last[0]), (100.0, 20_000.0));
    }
}

#[test]
fn bode_loads_the_modal_drive_file() {
    let out = Command::new(BIN)
        .args(["bode", "--points", "10", "--plant"])
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/drives/modal.toml"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(String::from_utf8(out.stdout).unwrap().lines().count(), 11);
}

#[test]
fn each_help_explains_units_the_td_split_and_the_notches() {
    let help = |cmd: &str| {
        let out = Command::new(BIN).args([cmd, "--help"]).output().unwrap();
        assert!(out.status.success());
        String::from_utf8(out.stdout).unwrap()
    };
    let r = help("replay");
    for part in ["t_s,u_vcm_v,u_pzt_v", "Td", "µm", "BEFORE", "line number"] {
        assert!(r.contains(part), "replay --help lacks `{part}`");
    }
    let b = help("bode");
    for part in ["dB", "µm/V", "--compensated", "ζ1", "notch"] {
        assert!(b.contains(part), "bode --help lacks `{part}`");
    }
}
