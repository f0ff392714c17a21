//! How the monitor process is scheduled (the runtime's [`Sched`], as the launcher's
//! own is), and what it cost.

pub use node_runtime::rt::{apply_scheduling, Sched};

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
