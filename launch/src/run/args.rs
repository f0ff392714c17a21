//! Each child's options for a run, built as the child's own typed command line
//! (`plant_node::node::RunArgs`, `servo_node::node::RunArgs`,
//! `monitor::cli::RecordArgs`), whose `to_args` the launcher passes: a flag cannot be
//! misspelt, and a test checks that every child parses back what the launcher meant.

use std::path::Path;

use node_runtime::RtArgs;
use node_shell::TraceArgs;

use crate::scenario::Scenario;

/// The scenario's real-time knobs for a node on `cpu`.
pub(super) fn rt_of(s: &Scenario, cpu: Option<usize>) -> RtArgs {
    RtArgs {
        cpu,
        lock_memory: s.file.realtime.lock_memory,
        priority: s.file.realtime.priority,
    }
}

/// The quick doctor's file, for a run that has one ([`super::needs_doctor`]).
fn doctor_file(s: &Scenario, dir: &Path) -> Option<std::path::PathBuf> {
    super::needs_doctor(s).then(|| dir.join(crate::doctor::DOCTOR_FILE))
}

/// The servo's options for this run (its command line is their [`to_args`]).
///
/// [`to_args`]: servo_node::node::RunArgs::to_args
pub fn servo_args(s: &Scenario, dir: &Path) -> servo_node::node::RunArgs {
    servo_node::node::RunArgs {
        node: servo_node::node::ServoNodeArgs::new(s.instance.clone()),
        controller: (!s.controller_source.is_paper()).then(|| s.controller_source.clone()),
        mode: Some(s.controller.mode),
        // A board behind the bridge applies command k at t_k + Td + D·Ts: tell the servo.
        delay_periods: s.file.bridge.as_ref().map(|b| b.delay_periods),
        wait: s.file.realtime.wait,
        trace: TraceArgs {
            trace: Some(dir.join("telemetry.csv")),
            trace_capacity: Some(s.file.samples),
        },
        summary: Some(dir.join("servo.json")),
        rt: rt_of(s, s.file.cpu.servo),
        doctor: doctor_file(s, dir),
        ..servo_node::node::RunArgs::default()
    }
}

/// The plant's options for this run (its command line is their [`to_args`]).
///
/// [`to_args`]: plant_node::node::RunArgs::to_args
pub fn plant_args(s: &Scenario, dir: &Path) -> plant_node::node::RunArgs {
    plant_node::node::RunArgs {
        drive: s.drive_source.path().map(Path::to_path_buf),
        seed: s.file.seed,
        disturbances_from_sample: s.file.disturbances_from_sample,
        clock: s.file.clock,
        samples: Some(s.file.samples),
        spin_margin_us: u64::from(s.file.realtime.spin_margin_us),
        yield_margin_us: s.file.realtime.yield_margin_us.map(u64::from),
        wait: s.file.realtime.wait,
        trace: TraceArgs {
            trace: Some(dir.join("truth.csv")),
            trace_capacity: None,
        },
        summary: Some(dir.join("plant.json")),
        safe_output: s.file.safety.safe_output,
        trip_after_misses: s.file.safety.trip_after_misses,
        servo_loss: s.file.safety.servo_exit,
        rt: rt_of(s, s.file.cpu.plant),
        doctor: doctor_file(s, dir),
        ..plant_node::node::RunArgs::new(s.instance.clone())
    }
}

/// The monitor's options for this run (its command line is their [`to_args`]).
///
/// [`to_args`]: monitor::cli::RecordArgs::to_args
pub fn monitor_args(s: &Scenario, dir: &Path) -> monitor::cli::RecordArgs {
    let m = &s.file.monitor;
    monitor::cli::RecordArgs {
        ts_s: s.ts_s(),
        track_pitch_nm: s.track_pitch_nm(),
        track_following: s
            .file
            .track_following
            .iter()
            .map(|t| monitor::report::SeqRange {
                from_seq: t.from_sample,
                to_seq: t.to_sample,
            })
            .collect(),
        disturbances_from_sample: (s.file.disturbances_from_sample > 0)
            .then_some(s.file.disturbances_from_sample),
        drain_interval_ms: u64::from(m.drain_interval_ms),
        yield_every: monitor_yield_every(s),
        nice: m.nice,
        sched: m.sched,
        cpu: s.file.cpu.monitor,
        expect_samples: Some(s.file.samples),
        scenario: Some(s.file.name.clone()),
        mcap: m.mcap,
        mcap_compression: m.mcap_compression,
        plotjuggler: m.plotjuggler.as_deref().map(|a| {
            a.parse()
                .expect("monitor.plotjuggler was checked when the scenario loaded")
        }),
        view_service: m.view_service,
        view_every: m.view_every,
        ..monitor::cli::RecordArgs::new(s.instance.clone(), dir.join("monitor"))
    }
}

/// The monitor takes turns with the plant (yields every
/// [`monitor::cli::SHARED_CPU_YIELD_EVERY`] messages) only when the two are
/// pinned to one CPU and the plant yields between its ticks; beside a node that spins
/// (a board emulator, a plant without `yield_margin_us`) or on a CPU of its own it does
/// not, or it would wait a scheduler slice for every turn.
fn monitor_yield_every(s: &Scenario) -> u64 {
    let cpu = &s.file.cpu;
    let beside_the_plant = cpu.monitor.is_some() && cpu.monitor == cpu.plant;
    let plant_yields = s.file.realtime.yield_margin_us.is_some() && s.file.bridge.is_none();
    if beside_the_plant && plant_yields {
        monitor::cli::SHARED_CPU_YIELD_EVERY
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use node_runtime::{ClockMode, WaitMode};

    #[test]
    fn the_monitor_takes_turns_only_with_a_plant_that_yields_on_its_cpu() {
        let default = Scenario::default_scenario().unwrap();
        assert_eq!(
            monitor_args(&default, Path::new("d")).yield_every,
            monitor::cli::SHARED_CPU_YIELD_EVERY
        );
        let mut spins = default.clone();
        spins.file.realtime.yield_margin_us = None;
        assert_eq!(monitor_args(&spins, Path::new("d")).yield_every, 0);
        let mut apart = default.clone();
        apart.file.cpu.monitor = Some(0);
        assert_eq!(monitor_args(&apart, Path::new("d")).yield_every, 0);
        let bridge =
            Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/bridge.toml"))
                .unwrap();
        assert_eq!(
            monitor_args(&bridge, Path::new("d")).yield_every,
            0,
            "beside a spinning board"
        );
    }

    #[test]
    fn each_child_gets_what_the_scenario_says() {
        let s = Scenario::default_scenario().unwrap();
        let dir = Path::new("/tmp/run-x");
        let f = &s.file;

        let p = plant_args(&s, dir);
        assert_eq!(p.node.instance, s.instance);
        assert_eq!(
            (p.seed, p.samples, p.clock),
            (f.seed, Some(f.samples), f.clock)
        );
        assert_eq!(p.disturbances_from_sample, f.disturbances_from_sample);
        assert_eq!(p.rt.cpu, f.cpu.plant);
        assert_eq!(
            p.trace.trace.as_deref(),
            Some(dir.join("truth.csv").as_path())
        );
        assert_eq!(p.drive, None, "the paper's drive is built in");
        // A real-time ipc run: both nodes embed the launcher's quick doctor.
        let doctor = Some(dir.join("doctor.json"));
        assert_eq!(p.doctor, doctor);
        assert_eq!(servo_args(&s, dir).doctor, doctor);

        let v = servo_args(&s, dir);
        assert_eq!(v.mode, Some(s.controller.mode));
        assert_eq!(v.rt.cpu, f.cpu.servo);
        assert_eq!(v.trace.trace_capacity, Some(f.samples));
        assert_eq!(v.wait, f.realtime.wait);

        let m = monitor_args(&s, dir);
        assert_eq!(m.out, dir.join("monitor"));
        assert_eq!(m.expect_samples, Some(f.samples));
        assert_eq!(m.cpu, f.cpu.monitor);
        assert_eq!(m.track_following.len(), f.track_following.len());
        assert_eq!(m.sched, f.monitor.sched);
        assert!(!m.mcap && m.plotjuggler.is_none() && !m.view_service);
        let mut out = s.clone();
        out.file.monitor.mcap = true;
        out.file.monitor.plotjuggler = Some("127.0.0.1:9870".into());
        out.file.monitor.view_service = true;
        out.file.monitor.view_every = 40;
        let line = monitor_args(&out, dir).to_args().join(" ");
        for flag in [
            "--mcap --mcap-compression none",
            "--plotjuggler 127.0.0.1:9870",
            "--view-service",
            "--view-every 40",
        ] {
            assert!(line.contains(flag), "{flag}: {line}");
        }

        // What the default scenario asks for, spelled on the children's command lines.
        let plant = p.to_args().join(" ");
        assert!(
            plant.contains(&format!("--samples {}", f.samples)),
            "{plant}"
        );
        assert!(
            plant.contains(&format!("--clock {}", ClockMode::Realtime.as_str())),
            "{plant}"
        );
        let servo = v.to_args().join(" ");
        assert!(servo.contains("--mode proposed"), "{servo}");
        assert!(
            servo.contains(&format!("--wait {}", WaitMode::Spin.as_str())),
            "{servo}"
        );
    }
}
