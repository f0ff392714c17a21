//! The verdict rule on constructed probe results, the report's file, the rule's text.

use super::probes::{probe_findings, CauseTotals, CpuGaps, FloorProbe, GapProbe, SleepProbe};
use super::*;
use node_runtime::stats::LatencyStats;

fn stats(p50_ns: u64, p99_ns: u64, max_ns: u64) -> LatencyStats {
    LatencyStats {
        count: 1000,
        p50_ns,
        p99_ns,
        p999_ns: max_ns,
        max_ns,
        mean_ns: p50_ns as f64,
    }
}

fn quiet_cpu(cpu: usize) -> CpuGaps {
    CpuGaps {
        cpu,
        pinned: true,
        gaps: 0,
        gaps_dropped: 0,
        total_gap_ns: 0,
        longest_gap_ns: 0,
        neighbour: CauseTotals::default(),
        hypervisor: CauseTotals::default(),
        kernel: CauseTotals::default(),
        proc_stat_steal_ns: 0,
    }
}

/// A host whose probes saw nothing: no pause, a clean floor, prompt sleeps.
fn clean_probes() -> Probes {
    Probes {
        gaps: GapProbe {
            seconds: 1.0,
            threshold_ns: GAP_THRESHOLD_NS,
            cpus: vec![quiet_cpu(0), quiet_cpu(1)],
        },
        timer_sleep: SleepProbe {
            cpu: 1,
            stats: stats(6_000, 12_000, 30_000),
        },
        past_target_sleep: SleepProbe {
            cpu: 1,
            stats: stats(25_000, 40_000, 90_000),
        },
        floor: FloorProbe {
            seconds: 2.0,
            cpu: 1,
            pinned: true,
            td_ns: LOOP_TD_NS,
            ticks: 80_000,
            late_td_pct: 0.0,
            late_period_pct: 0.0,
            lateness: stats(60, 200, 4_000),
        },
    }
}

fn ok(name: &str) -> Finding {
    Finding {
        name: name.into(),
        severity: Severity::Ok,
        observed: "fine".into(),
        fix: String::new(),
    }
}

fn verdict_of(p: &Probes) -> (Verdict, Vec<String>) {
    let mut f = vec![ok("cores"), ok("isolcpus")];
    f.extend(probe_findings(p));
    decide(&f)
}

#[test]
fn a_clean_host_can_hold_40_khz_with_no_reasons() {
    assert_eq!(verdict_of(&clean_probes()), (Verdict::CanHold, vec![]));
    assert_eq!(decide(&[]), (Verdict::CanHold, vec![]));
}

#[test]
fn a_floor_late_by_td_on_one_percent_of_ticks_cannot_hold() {
    let mut p = clean_probes();
    p.floor.late_td_pct = FLOOR_BLOCKS_PCT;
    let (v, reasons) = verdict_of(&p);
    assert_eq!(v, Verdict::CannotHold);
    assert_eq!(reasons.len(), 1);
    assert!(
        reasons[0].starts_with("timer_floor: 1.0000 % of 80000 ticks late by > Td (10.0 µs)"),
        "{reasons:?}"
    );
}

#[test]
fn a_pause_of_a_millisecond_cannot_hold_and_names_its_cause() {
    for (cause, name) in [
        (0, "preempted_by_task"),
        (1, "steal"),
        (2, "kernel_or_vm_exits"),
    ] {
        let mut p = clean_probes();
        let c = &mut p.gaps.cpus[1];
        c.gaps = 1;
        c.total_gap_ns = GAP_BLOCKS_NS;
        c.longest_gap_ns = GAP_BLOCKS_NS;
        let t = CauseTotals {
            gaps: 1,
            total_ns: GAP_BLOCKS_NS,
            longest_ns: GAP_BLOCKS_NS,
        };
        match cause {
            0 => c.neighbour = t,
            1 => c.hypervisor = t,
            _ => c.kernel = t,
        }
        let (v, reasons) = verdict_of(&p);
        assert_eq!(v, Verdict::CannotHold, "{name}");
        assert_eq!(reasons.len(), 1, "{reasons:?}");
        assert!(
            reasons[0].starts_with(&format!("{name}: in 1 s: cpu1: 1 pauses, longest 1.00 ms")),
            "{reasons:?}"
        );
    }
}

#[test]
fn fewer_than_two_cores_cannot_hold_whatever_the_probes_saw() {
    let mut f = probe_findings(&clean_probes());
    f.push(Finding {
        name: "cores".into(),
        severity: Severity::Blocks,
        observed: "1 CPUs online, 1 physical core".into(),
        fix: "a machine with 2 cores".into(),
    });
    let (v, reasons) = decide(&f);
    assert_eq!(v, Verdict::CannotHold);
    assert_eq!(reasons, vec!["cores: 1 CPUs online, 1 physical core"]);
}

#[test]
fn a_rare_late_tick_a_short_pause_steal_or_a_late_sleep_is_marginal() {
    let mut floor = clean_probes();
    floor.floor.late_td_pct = FLOOR_DEGRADES_PCT;
    let mut pause = clean_probes();
    pause.gaps.cpus[0].gaps = 1;
    pause.gaps.cpus[0].hypervisor = CauseTotals {
        gaps: 1,
        total_ns: GAP_BLOCKS_NS - 1,
        longest_ns: GAP_BLOCKS_NS - 1,
    };
    let mut steal = clean_probes();
    steal.gaps.cpus[1].proc_stat_steal_ns = 10_000_000;
    let mut sleep = clean_probes();
    sleep.timer_sleep.stats.p99_ns = 60_000;
    for (p, name) in [
        (floor, "timer_floor"),
        (pause, "steal"),
        (steal, "steal"),
        (sleep, "timer_sleep"),
    ] {
        let (v, reasons) = verdict_of(&p);
        assert_eq!(v, Verdict::Marginal, "{name}");
        assert_eq!(reasons.len(), 1, "{reasons:?}");
        assert!(reasons[0].starts_with(&format!("{name}: ")), "{reasons:?}");
    }
    // Just under the line is still a clean floor.
    let mut p = clean_probes();
    p.floor.late_td_pct = FLOOR_DEGRADES_PCT / 2.0;
    assert_eq!(verdict_of(&p).0, Verdict::CanHold);
}

#[test]
fn every_probe_finding_that_is_not_ok_has_a_fix() {
    let mut p = clean_probes();
    p.floor.late_td_pct = 5.0;
    p.timer_sleep.stats.p99_ns = 80_000;
    p.gaps.cpus[0].proc_stat_steal_ns = 20_000_000;
    for f in probe_findings(&p) {
        assert_eq!(f.severity == Severity::Ok, f.fix.is_empty(), "{f:?}");
    }
    assert!(probe_findings(&p).iter().any(|f| f
        .fix
        .starts_with("raise [realtime] spin_margin_us above the p99 (80 µs)")));
}

#[test]
fn the_rule_in_words_carries_the_constants() {
    let floor_blocks = format!("{FLOOR_BLOCKS_PCT} % of ticks or more");
    let floor_degrades = format!("{FLOOR_DEGRADES_PCT} % or more");
    let td = format!("Td ({} µs)", LOOP_TD_NS / 1_000);
    let gap_blocks = format!("pause of {} ms or longer", GAP_BLOCKS_NS / 1_000_000);
    let gap = format!("pause over {} µs", GAP_THRESHOLD_NS / 1_000);
    let margin = format!(
        "{} µs spin margin",
        node_runtime::pacer::DEFAULT_SPIN_MARGIN_US
    );
    for want in [floor_blocks, floor_degrades, td, gap_blocks, gap, margin] {
        assert!(RULE.contains(&want), "RULE lacks `{want}`");
    }
    assert_eq!(GAP_BLOCKS_NS / LOOP_TS_NS, 40, "1 ms is 40 ticks");
}

#[test]
fn a_report_reads_back_and_an_edited_or_garbage_one_is_refused() {
    let dir = std::env::temp_dir().join(format!("doctor-read-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("doctor.json");
    let mut findings = vec![ok("cores")];
    let p = clean_probes();
    findings.extend(probe_findings(&p));
    let r = DoctorReport::of(Scope::Quick, findings, Some(p));
    std::fs::write(&path, serde_json::to_string(&r).unwrap()).unwrap();
    assert_eq!(DoctorReport::read(&path).unwrap(), r);
    let v = node_verdict("--doctor", Some(&path)).unwrap();
    assert_eq!(v, r.verdict());
    assert!(v.probes_ran());
    assert_eq!(v.line(), "can hold 40 kHz (quick probes)");

    let mut edited = r.clone();
    edited.verdict = Verdict::Marginal;
    std::fs::write(&path, serde_json::to_string(&edited).unwrap()).unwrap();
    let e = DoctorReport::read(&path).unwrap_err();
    assert!(e.contains("is not that of its findings"), "{e}");

    std::fs::write(&path, "{\"verdict\": 3}").unwrap();
    let e = node_verdict("--doctor", Some(&path))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(&format!("--doctor {}: not a doctor report", path.display())),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_static_checks_run_on_this_host_and_serialize_in_snake_case() {
    let r = run(&DoctorOptions::static_only()).unwrap();
    assert_eq!(r.scope, Scope::StaticOnly);
    assert!(r.probes.is_none());
    assert!(r.findings.iter().any(|f| f.name == "cores"));
    let json = serde_json::to_value(&r).unwrap();
    let v = json["verdict"].as_str().unwrap();
    assert!(["can_hold", "marginal", "cannot_hold"].contains(&v), "{v}");
    assert_eq!(json["scope"], "static_only");
    let v = node_verdict("--doctor", None).unwrap();
    assert!(!v.probes_ran());
    assert_eq!(v.verdict, r.verdict);
}

#[test]
fn options_out_of_range_name_the_flag() {
    let n = node_runtime::host::cpus_online();
    for bad in [0.0, -1.0, 61.0, f64::NAN] {
        let e = DoctorOptions::full(bad, 0)
            .validate()
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("--seconds ") && e.ends_with("is outside (0, 60]"),
            "{e}"
        );
    }
    let e = DoctorOptions::full(2.0, n)
        .validate()
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        format!("--cpu {n} is outside 0..={} (this machine's CPUs)", n - 1)
    );
    DoctorOptions::full(60.0, default_cpu()).validate().unwrap();
    DoctorOptions::quick(0).validate().unwrap();
}
