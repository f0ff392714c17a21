//! What the static checks read: the text of this host's `/proc` and `/sys` files
//! ([`HostFiles::read`]) and this process's permissions ([`Permissions::probe`]), read
//! once here so that every parser in [`super::checks`] takes fixed text in its tests.

/// The raw text of every file the static checks read (`None`: absent or unreadable).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct HostFiles {
    /// CPUs online (`sysconf(_SC_NPROCESSORS_ONLN)`).
    pub cpus_online: usize,
    /// `/sys/devices/system/cpu/cpu<N>/topology/thread_siblings_list` of each online CPU.
    pub thread_siblings: Vec<Option<String>>,
    /// `/sys/devices/system/cpu/isolated`.
    pub isolated: Option<String>,
    /// `/sys/devices/system/cpu/nohz_full` (absent on a kernel without `NO_HZ_FULL`).
    pub nohz_full: Option<String>,
    /// `/proc/cmdline`.
    pub cmdline: Option<String>,
    /// `/proc/sys/kernel/sched_rt_runtime_us`.
    pub rt_runtime_us: Option<String>,
    /// `/proc/sys/kernel/sched_rt_period_us`.
    pub rt_period_us: Option<String>,
    /// `/sys/devices/system/cpu/cpu<N>/cpufreq/scaling_governor` of each online CPU.
    pub governors: Vec<Option<String>>,
    /// `/sys/devices/system/cpu/cpuidle/current_driver`.
    pub cpuidle_driver: Option<String>,
    /// `/sys/devices/system/clocksource/clocksource0/current_clocksource`.
    pub clocksource: Option<String>,
    /// `/proc/cpuinfo`.
    pub cpuinfo: Option<String>,
}

impl HostFiles {
    /// Reads this host's files (a few ms; nothing is written).
    pub fn read() -> Self {
        let read = |p: &str| std::fs::read_to_string(p).ok();
        let n = node_runtime::host::cpus_online();
        let cpu = |c: usize, f: &str| read(&format!("/sys/devices/system/cpu/cpu{c}/{f}"));
        Self {
            cpus_online: n,
            thread_siblings: (0..n)
                .map(|c| cpu(c, "topology/thread_siblings_list"))
                .collect(),
            isolated: read("/sys/devices/system/cpu/isolated"),
            nohz_full: read("/sys/devices/system/cpu/nohz_full"),
            cmdline: read("/proc/cmdline"),
            rt_runtime_us: read("/proc/sys/kernel/sched_rt_runtime_us"),
            rt_period_us: read("/proc/sys/kernel/sched_rt_period_us"),
            governors: (0..n).map(|c| cpu(c, "cpufreq/scaling_governor")).collect(),
            cpuidle_driver: read("/sys/devices/system/cpu/cpuidle/current_driver"),
            clocksource: read("/sys/devices/system/clocksource/clocksource0/current_clocksource"),
            cpuinfo: read("/proc/cpuinfo"),
        }
    }
}

/// What this process may do about real time.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Permissions {
    /// Effective user id (0: root).
    pub euid: u32,
    /// Soft `RLIMIT_RTPRIO` (the highest SCHED_FIFO priority an unprivileged process may
    /// take; `u64::MAX`: unlimited).
    pub rtprio_limit: u64,
    /// Soft `RLIMIT_MEMLOCK`, bytes (`u64::MAX`: unlimited).
    pub memlock_limit_bytes: u64,
    /// What `sched_setscheduler(SCHED_FIFO, 1)` did on a short-lived probe thread:
    /// `Ok` (it was put back to SCHED_OTHER), or the error.
    pub fifo: Result<(), String>,
}

impl Permissions {
    /// This process's ids and limits, and a SCHED_FIFO try on a thread that ends at once
    /// (the caller's own policy is not touched).
    pub fn probe() -> Self {
        // SAFETY: geteuid has no preconditions.
        let euid = unsafe { libc::geteuid() };
        let limit = |r| {
            let mut l = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            // SAFETY: l is a valid rlimit for getrlimit to fill.
            if unsafe { libc::getrlimit(r, &mut l) } != 0 || l.rlim_cur == libc::RLIM_INFINITY {
                u64::MAX
            } else {
                l.rlim_cur
            }
        };
        let fifo = std::thread::Builder::new()
            .name("doctor-fifo".into())
            .spawn(|| {
                let p = libc::sched_param { sched_priority: 1 };
                // SAFETY: valid sched_params; pid 0 is this (short-lived) thread.
                if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) } != 0 {
                    return Err(std::io::Error::last_os_error().to_string());
                }
                let back = libc::sched_param { sched_priority: 0 };
                // SAFETY: as above; SCHED_OTHER takes priority 0.
                unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &back) };
                Ok(())
            })
            .map_err(|e| e.to_string())
            .and_then(|h| {
                h.join()
                    .unwrap_or_else(|_| Err("the probe panicked".into()))
            });
        Self {
            euid,
            rtprio_limit: limit(libc::RLIMIT_RTPRIO),
            memlock_limit_bytes: limit(libc::RLIMIT_MEMLOCK),
            fifo,
        }
    }
}
