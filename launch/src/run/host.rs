//! What the launcher does while a real-time ipc run goes on, beside watching its
//! children: it samples the host (`host.csv`, the report's "where each outage's time
//! went") and keeps out of the loop's way.
//!
//! **Sampling.** At every poll of the children (every [`super::supervise`] period, 5 ms)
//! it reads the host's steal and the plant's and the servo's scheduler accounting and
//! context switches ([`HostSample`]: four small /proc files, a few µs). The report takes
//! the difference of the two samples around each outage ([`monitor::report::Outage::host`]).
//!
//! **Out of the way.** Once every node runs, the launcher moves itself onto the monitor's
//! CPU (the plant's in the default scenario) and into SCHED_BATCH: its 200 wake-ups a
//! second then never land on the servo's CPU, where a wake-up of a time-sharing task
//! preempts the node running there (a preempted servo misses, a preempted plant only
//! ticks late: the reason the scenario places the monitor there too), and SCHED_BATCH
//! never preempts on wake-up. (An ftrace of a default run before this,
//! `tools/outage-ftrace.py`, found the launcher on the servo's CPU in one of its 61
//! outages, for 0.09 ms.) The children are started before it moves, so none of them
//! inherits it.

use std::path::Path;

use node_runtime::host::sched::HostSample;
use node_runtime::rt::{apply, apply_scheduling, RtArgs, Sched};
use wire::trace::write_csv;

use crate::scenario::Scenario;

/// The host samples of one run.
pub(super) struct HostWatch {
    samples: Vec<HostSample>,
    plant_pid: Option<i32>,
    servo_pid: Option<i32>,
}

impl HostWatch {
    /// A watch of the two nodes, with room for `expected` samples (it grows if the run
    /// goes on longer: a keep-running plant waiting for a servo).
    pub(super) fn new(plant_pid: Option<i32>, servo_pid: Option<i32>, expected: usize) -> Self {
        Self {
            samples: Vec::with_capacity(expected),
            plant_pid,
            servo_pid,
        }
    }

    /// Takes one sample now.
    pub(super) fn sample(&mut self) {
        self.samples
            .push(HostSample::now(self.plant_pid, self.servo_pid));
    }

    /// Writes `host.csv` into the run directory.
    pub(super) fn write(&self, dir: &Path) -> Result<(), String> {
        write_csv(&dir.join(HOST_CSV), &self.samples)
            .map_err(|e| format!("writing {HOST_CSV}: {e}"))
    }
}

/// The run directory's host samples.
pub const HOST_CSV: &str = "host.csv";

/// Moves the launcher into SCHED_BATCH and onto the monitor's CPU (the scenario's choice
/// of where a preemption hurts least: the plant's in the default scenario, a core of its
/// own on a tuned host), else the plant's, once every child runs (see the [module
/// documentation](self)); says what took effect.
pub(super) fn step_aside(s: &Scenario) -> String {
    let cpu = &s.file.cpu;
    let target = cpu.monitor.filter(|&m| Some(m) != cpu.servo).or(cpu.plant);
    let pinned = target.map(|cpu| {
        apply(&RtArgs {
            cpu: Some(cpu),
            ..Default::default()
        })
        .cpu
        .to_string()
    });
    format!(
        "{} on cpu {}",
        apply_scheduling(Sched::Batch, 0),
        pinned.as_deref().unwrap_or("(any)")
    )
}
