//! A drive file that makes the closed loop unstable: `launch run` ends with an error that
//! names what diverged and exit code 16, never a panic or a report of NaN figures.

use std::process::Command;

use plant_node::DriveConfig;

#[test]
fn a_diverging_loop_ends_with_an_error_naming_what_diverged_and_exit_16() {
    let dir = std::env::temp_dir().join(format!("launch-diverged-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // The VCM pushes the other way than the controller's model says: positive feedback.
    let mut drive = DriveConfig::default();
    let b1 = &mut drive.vcm.nominal.as_mut().unwrap().b1;
    *b1 = -*b1;
    std::fs::write(dir.join("reversed.toml"), toml::to_string(&drive).unwrap()).unwrap();
    std::fs::write(
        dir.join("s.toml"),
        r#"
name = "diverge"
clock = "lockstep"
transport = "inproc"
samples = 20000
drive = "reversed.toml"

[[seek]]
at_sample = 100
yr_um = 2.0

[monitor]
enabled = false
"#,
    )
    .unwrap();
    let out = dir.join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_launch"))
        .args([
            "run",
            dir.join("s.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(o.status.code(), Some(16), "{err}");
    assert!(
        err.contains("the closed loop diverged") || err.contains("the arm hit a crash stop"),
        "{err}"
    );
    assert!(err.contains(" at sample "), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(o.stdout.is_empty(), "no report of a diverged loop");
}
