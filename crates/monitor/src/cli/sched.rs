//! How the monitor process is scheduled, and what it cost.

use clap::ValueEnum;

/// Scheduling policy of the monitor process (`--sched`, a scenario's `monitor.sched`).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Sched {
    /// SCHED_OTHER: the default time-sharing class.
    Other,
    /// SCHED_BATCH: time-sharing, but a wake-up never preempts a running task (the
    /// default).
    #[default]
    Batch,
    /// SCHED_IDLE: runs only when nothing else wants the CPU (may starve behind two
    /// spinning nodes on two cores and then lose messages).
    Idle,
}

impl Sched {
    /// `other`, `batch` or `idle`, as files and command lines spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            Sched::Other => "other",
            Sched::Batch => "batch",
            Sched::Idle => "idle",
        }
    }
}

fn errno_text() -> String {
    std::io::Error::last_os_error().to_string()
}

/// Applies the scheduling policy and nice value to this thread (before any other thread
/// exists, so that they inherit it); says what took effect.
pub(super) fn apply_scheduling(sched: Sched, nice: i32) -> String {
    let (policy, name) = match sched {
        Sched::Other => (libc::SCHED_OTHER, "SCHED_OTHER"),
        Sched::Batch => (libc::SCHED_BATCH, "SCHED_BATCH"),
        Sched::Idle => (libc::SCHED_IDLE, "SCHED_IDLE"),
    };
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: param is a valid sched_param; 0 is this thread.
    let policy_text = if unsafe { libc::sched_setscheduler(0, policy, &param) } == 0 {
        name.to_string()
    } else {
        format!("{name} REFUSED ({})", errno_text())
    };
    // SAFETY: setpriority has no memory-safety preconditions.
    let nice_text = if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, nice) } == 0 {
        format!("nice {nice}")
    } else {
        format!("nice {nice} REFUSED ({})", errno_text())
    };
    format!("{policy_text} {nice_text}")
}

/// CPU time (user + system) and context switches of this process so far.
pub(super) fn rusage() -> (f64, i64, i64) {
    // SAFETY: rusage is plain old data; getrusage fills it.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: u is a valid rusage.
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return (0.0, 0, 0);
    }
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    (
        tv(u.ru_utime) + tv(u.ru_stime),
        u.ru_nvcsw as i64,
        u.ru_nivcsw as i64,
    )
}
