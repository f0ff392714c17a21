//! `launch sweep`: what a user relies on. The sweep gives `launch paper`'s settling times
//! to the sample, a sharded sweep merges into the unsharded one byte for byte, the tuned
//! schedule meets the goals (on a subset of the lengths that CI can afford; the
//! full run is in docs/results.md), and the split notches keep every Table I length
//! settling with the resonances 5 % off.

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use lab::paper::{reproduce, PaperSetup, TABLE1_LENGTHS_UM};
use lab::sweep::goals::{check, GoalsSetup};
use lab::sweep::grid::{Directions, LengthsFile, Plan, SweepFile, PAPER};
use lab::sweep::run::run_cases;
use lab::sweep::shard::{merge, read_dir, Shard};
use lab::sweep::write_outputs;
use plant_node::family::{DriveFamily, Variation};
use plant_node::DriveConfig;
use servo_node::{ControllerConfig, Mode};

fn repo(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(p)
        .to_string_lossy()
        .into_owned()
}

fn lengths(values: &[f64], directions: Directions) -> LengthsFile {
    LengthsFile {
        values_um: Some(values.to_vec()),
        directions: Some(directions),
        ..LengthsFile::default()
    }
}

fn run_all(file: &SweepFile) -> (Plan, Vec<lab::sweep::run::CaseRow>) {
    let plan = Plan::resolve(file).expect("the grid resolves");
    let all: Vec<usize> = (0..plan.grid.cases).collect();
    let rows = run_cases(&plan, &all, &ProgressBar::hidden()).expect("every case runs");
    (plan, rows)
}

/// A fresh directory under the system's temp dir, removed first if a killed run left it.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("launch-sweep-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn the_sweep_gives_launch_papers_settling_times_to_the_sample() {
    let paper = reproduce(&PaperSetup::default()).unwrap();
    let (_, rows) = run_all(&SweepFile {
        lengths: lengths(&TABLE1_LENGTHS_UM, Directions::Both),
        modes: Some(vec![Mode::Proposed, Mode::Conventional]),
        ..SweepFile::default()
    });
    for r in &rows {
        let p = paper
            .seek
            .iter()
            .find(|s| s.length_um == r.length_um.abs())
            .unwrap();
        let expected = match r.mode {
            Mode::Proposed => p.proposed_ms,
            _ => p.conventional_ms,
        };
        // Both are whole samples rounded to the ns: equal means the same sample.
        assert_eq!(
            r.settling_5pct_ms, expected,
            "{} µm {:?}: sweep vs launch paper",
            r.length_um, r.mode
        );
    }
    assert_eq!(rows.len(), 6 * 2 * 2);
}

#[test]
fn a_sharded_sweep_merges_into_the_unsharded_one_byte_for_byte() {
    // A family (the shift plot is drawn too), two controllers, two modes, both directions.
    let file = SweepFile {
        lengths: lengths(&[0.3, 2.0, 7.0], Directions::Both),
        modes: Some(vec![Mode::Proposed, Mode::Conventional]),
        controllers: Some(vec![
            PAPER.to_owned(),
            repo("crates/servo-node/controllers/tuned.toml"),
        ]),
        drives: Some(vec![PAPER.to_owned()]),
        families: Some(vec![repo("crates/plant-node/drives/family-shift.toml")]),
        ..SweepFile::default()
    };
    let (plan, rows) = run_all(&file);
    let whole = scratch("whole");
    write_outputs(&whole, &plan.grid, &rows, None).unwrap();

    let n = 3;
    let mut parts = Vec::new();
    for i in 1..=n {
        let shard = Shard { index: i, count: n };
        let idx = shard.cases(plan.grid.cases);
        let part = run_cases(&plan, &idx, &ProgressBar::hidden()).unwrap();
        let dir = scratch(&format!("shard{i}"));
        write_outputs(&dir, &plan.grid, &part, Some(shard)).unwrap();
        let (m, back) = read_dir(&dir).unwrap();
        parts.push((dir, m, back));
    }
    // Any order of the shard directories.
    parts.reverse();
    let dirs: Vec<PathBuf> = parts.iter().map(|p| p.0.clone()).collect();
    let (grid, merged_rows) = merge(parts).unwrap();
    let merged = scratch("merged");
    write_outputs(&merged, &grid, &merged_rows, None).unwrap();

    let mut names: Vec<String> = std::fs::read_dir(&whole)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "cases.csv",
            "settling_5pct.svg",
            "settling_track.svg",
            "settling_vs_shift.svg",
            "summary.txt",
            "sweep.json"
        ]
    );
    for name in &names {
        let a = std::fs::read(whole.join(name)).unwrap();
        let b = std::fs::read(merged.join(name)).unwrap();
        assert!(
            a == b,
            "{name} differs between the unsharded and the merged sweep"
        );
    }
    for d in dirs.iter().chain([&whole, &merged]) {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn merging_refuses_a_missing_or_doubled_shard() {
    let file = SweepFile {
        lengths: lengths(&[1.0, 2.0], Directions::Forward),
        modes: Some(vec![Mode::Proposed]),
        ..SweepFile::default()
    };
    let (plan, _) = run_all(&file);
    let mut parts = Vec::new();
    for i in [1, 1] {
        let shard = Shard { index: i, count: 2 };
        let idx = shard.cases(plan.grid.cases);
        let part = run_cases(&plan, &idx, &ProgressBar::hidden()).unwrap();
        let m = lab::sweep::shard::Manifest::new(plan.grid.clone(), Some(shard));
        parts.push((PathBuf::from(format!("s{i}")), m, part));
    }
    let e = merge(parts.clone()).unwrap_err().to_string();
    assert!(e.contains("given twice"), "{e}");
    let e = merge(parts[..1].to_vec()).unwrap_err().to_string();
    assert!(e.contains("2/2 missing"), "{e}");
}

#[test]
fn the_tuned_schedule_meets_the_goals_on_a_subset_of_lengths() {
    // Lengths where the schedules differ most: the short end, just above the paper's
    // 0.5 µm switch (where eq. 36 gives ζ1 ≈ 0 and never settles), the middle, the long
    // end; plus Table I. Both directions on the nominal drive; forward over the family
    // (the loop is odd-symmetric: a test in paper.rs checks it bit for bit).
    let setup = GoalsSetup {
        tuned: repo("crates/servo-node/controllers/tuned.toml"),
        family: Some(repo("crates/plant-node/drives/family-nominal.toml")),
        lengths: LengthsFile {
            values_um: Some(vec![0.05, 0.2, 0.501, 0.6, 0.9, 1.5, 4.0, 14.7, 20.0]),
            table1: Some(true),
            ..LengthsFile::default()
        },
        family_lengths: lengths(&[0.3, 0.55, 2.0, 10.0, 20.0], Directions::Forward),
        pes: true,
    };
    let r = check(&setup).unwrap();
    assert_eq!(r.goals.len(), 4);
    for g in &r.goals {
        assert!(g.met, "goal not met: {}: {}", g.name, g.detail);
    }
}

#[test]
fn split_notches_keep_every_table1_length_settling_five_percent_off() {
    // Every resonance moved together, the notches where they were designed.
    let (_, rows) = run_all(&SweepFile {
        lengths: lengths(&TABLE1_LENGTHS_UM, Directions::Forward),
        modes: Some(vec![Mode::Proposed, Mode::Conventional]),
        controllers: Some(vec![
            PAPER.to_owned(),
            repo("crates/servo-node/controllers/robust-notch.toml"),
        ]),
        drives: Some(Vec::new()),
        families: Some(vec![repo("crates/plant-node/drives/family-shift.toml")]),
        ..SweepFile::default()
    });
    let within = |r: &&lab::sweep::run::CaseRow| r.variation.vcm_resonance_shift_pct.abs() <= 5.0;
    for r in rows.iter().filter(within) {
        if r.controller != PAPER {
            assert!(
                r.settling_5pct_ms.is_some(),
                "split notches, {:?}, {} µm, shift {} %: not settled",
                r.mode,
                r.length_um,
                r.variation.vcm_resonance_shift_pct
            );
        }
    }
    // The weakness they fix: the paper's notches at 3 % off, 0.5 µm.
    for shift in [-3.0, 3.0] {
        let r = rows
            .iter()
            .find(|r| {
                r.controller == PAPER
                    && r.mode == Mode::Proposed
                    && r.length_um == 0.5
                    && r.variation.vcm_resonance_shift_pct == shift
            })
            .unwrap();
        // Not settled, or settled only after 4 ms of ringing inside the record.
        assert!(
            r.settling_5pct_ms.is_none_or(|t| t > 4.0),
            "paper's notches, 0.5 µm, shift {shift} %: {:?}",
            r.settling_5pct_ms
        );
    }
}

#[test]
fn split_notches_keep_track_following_stable_five_percent_off() {
    // A settled 5 ms seek does not prove a stable loop (a slowly growing oscillation
    // fits in it); 2 s of track following with the runout does. Stable: PES 3σ within
    // 20 % of the paper's 143.4 nm (the paper's notches give over 10 µm at ±5 %).
    let robust = ControllerConfig::load(Path::new(&repo(
        "crates/servo-node/controllers/robust-notch.toml",
    )))
    .unwrap();
    for shift in [-5.0, 5.0] {
        let v = Variation {
            vcm_resonance_shift_pct: shift,
            pzt_resonance_shift_pct: shift,
            ..Variation::default()
        };
        let drive = v.apply(&DriveConfig::default()).unwrap();
        let r = reproduce(&PaperSetup {
            drive,
            controller: robust.clone(),
            ..PaperSetup::default()
        })
        .unwrap();
        let pes = r.track_following.pes_3sigma_dual_nm;
        assert!(
            pes < 1.2 * 143.4,
            "shift {shift} %: dual-stage PES 3σ {pes} nm"
        );
    }
}

#[test]
fn the_shipped_family_and_sweep_files_load() {
    let f = DriveFamily::load(Path::new(&repo(
        "crates/plant-node/drives/family-nominal.toml",
    )))
    .unwrap();
    let m = f.members().unwrap();
    assert_eq!(m.len(), 32);
    // Member 0 is the nominal drive itself.
    assert_eq!(m[0].drive, DriveConfig::default());
    for name in ["default.toml", "notch-robustness.toml"] {
        let file =
            lab::sweep::grid::SweepFile::load(Path::new(&repo(&format!("launch/sweeps/{name}"))))
                .unwrap();
        Plan::resolve(&file).unwrap();
    }
    // The default sweep file is the default sweep.
    let default = SweepFile::load(Path::new(&repo("launch/sweeps/default.toml"))).unwrap();
    assert_eq!(
        Plan::resolve(&default).unwrap().grid,
        Plan::resolve(&SweepFile::default()).unwrap().grid
    );
}
