//! `launch doctor` on this host: it runs, exits 0 whatever the verdict, and explains
//! every finding it does not pass.

use crate::common::*;

#[test]
fn launch_doctor_json_runs_here_with_a_verdict_and_a_fix_for_every_finding_not_ok() {
    let _serial = serial();
    let o = launch(&["doctor", "--json", "--seconds", "0.2"]);
    assert!(o.status.success(), "{}", explain(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let verdict = r["verdict"].as_str().unwrap();
    assert!(
        ["can_hold", "marginal", "cannot_hold"].contains(&verdict),
        "{verdict}"
    );
    assert_eq!(r["scope"], "full");
    let findings = r["findings"].as_array().unwrap();
    for name in ["cores", "isolcpus", "rt_throttling", "steal", "timer_floor"] {
        assert!(
            findings.iter().any(|f| f["name"] == name),
            "no finding `{name}`"
        );
    }
    let mut not_ok = 0;
    for f in findings {
        if f["severity"] != "ok" {
            not_ok += 1;
            assert!(!f["fix"].as_str().unwrap().is_empty(), "{f}");
        }
        assert!(!f["observed"].as_str().unwrap().is_empty(), "{f}");
    }
    // The reasons are the findings of the worst severity, and only those.
    assert_eq!(verdict == "can_hold", not_ok == 0);
    let reasons = r["reasons"].as_array().unwrap();
    assert_eq!(verdict == "can_hold", reasons.is_empty(), "{reasons:?}");
    // The probes ran, every CPU spun, and the floor is the length asked for.
    let p = &r["probes"];
    assert_eq!(
        p["gaps"]["cpus"].as_array().unwrap().len(),
        node_runtime::host::cpus_online()
    );
    assert_eq!(p["floor"]["ticks"], 8000);
    assert_eq!(p["timer_sleep"]["stats"]["count"], 1000);
}

#[test]
fn launch_doctor_refuses_flags_out_of_range_naming_them() {
    let n = node_runtime::host::cpus_online();
    let cpu = n.to_string();
    for (args, want) in [
        (
            vec!["doctor", "--seconds", "0"],
            "--seconds 0 is outside (0, 60]".to_string(),
        ),
        (
            vec!["doctor", "--seconds", "61"],
            "--seconds 61 is outside (0, 60]".to_string(),
        ),
        (
            vec!["doctor", "--cpu", &cpu],
            format!("--cpu {n} is outside 0..={}", n - 1),
        ),
    ] {
        let o = launch(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", explain(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&want),
            "{args:?}: stderr `{err}` lacks `{want}`"
        );
        assert!(o.stdout.is_empty());
    }
    let help = launch(&["doctor", "--help"]);
    assert!(help.status.success());
    let text = String::from_utf8_lossy(&help.stdout);
    for want in [
        "--seconds",
        "--cpu",
        "--json",
        "cannot hold 40 kHz",
        "marginal",
    ] {
        assert!(text.contains(want), "--help lacks `{want}`");
    }
}
