//! Where a thread's time went, from the kernel's own accounting: on a CPU, waiting in
//! the guest's run queue, or neither (taken by the hypervisor, or asleep).
//!
//! - `/proc/<pid>/task/<tid>/schedstat` ([`SchedStat`]): time on a CPU, time runnable
//!   but waiting for one (`run_delay`: another task of this kernel had it), and the
//!   number of times the thread was switched in. All in ns, exact.
//! - `/proc/<pid>/status` ([`CtxSwitches`]): voluntary and involuntary context switches.
//! - `/proc/stat` ([`cpu_steal_ns`]): per CPU, the time the hypervisor ran something
//!   else while this CPU had work (steal), in the kernel's `USER_HZ` ticks (10 ms here),
//!   converted to ns.
//!
//! With `CONFIG_PARAVIRT_TIME_ACCOUNTING` (the kernels of KVM and Firecracker guests)
//! stolen time is not charged to the running thread: for a thread that never sleeps (a
//! busy-polling node), wall time − on-CPU − run delay is the time the hypervisor took
//! from it, to the nanosecond ([`SchedDelta::lost_ns`]). That is finer than `/proc/stat`
//! steal, whose 10 ms ticks cannot resolve a 2 ms outage.
//!
//! Reading one of these files costs a few µs (open, read, close): never in a node's
//! 25 µs period; the monitor samples them between drains, the doctor around its probes.

use std::io;

/// One thread's scheduler accounting (`schedstat`), ns.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SchedStat {
    /// Time on a CPU, ns.
    pub on_cpu_ns: u64,
    /// Time runnable but waiting for a CPU another task of this kernel had, ns.
    pub run_delay_ns: u64,
    /// Times it was switched in (each preemption or sleep adds one).
    pub timeslices: u64,
}

impl SchedStat {
    /// Parses the three numbers of a `schedstat` file.
    pub fn parse(text: &str) -> Option<Self> {
        let mut it = text.split_ascii_whitespace().map(|f| f.parse::<u64>().ok());
        Some(Self {
            on_cpu_ns: it.next()??,
            run_delay_ns: it.next()??,
            timeslices: it.next()??,
        })
    }

    /// The main thread of process `pid` (the nodes run their loop on it).
    pub fn of_pid(pid: i32) -> io::Result<Self> {
        read_parsed(&format!("/proc/{pid}/schedstat"), Self::parse)
    }

    /// The calling thread, its on-CPU time up to now.
    ///
    /// The kernel adds a running thread's current slice to the file's on-CPU time only
    /// at a scheduler tick or a switch, so a thread that spins reads a figure up to a
    /// tick old (here wall − on-CPU of a spinning thread swung from −0.9 to +1.3 ms over
    /// 3 ms). Reading the thread's CPU clock first ([`thread_cpu_ns`], one system call)
    /// brings it up to date; the error is then the few µs of the reads themselves.
    pub fn of_this_thread() -> io::Result<Self> {
        thread_cpu_ns();
        read_parsed("/proc/thread-self/schedstat", Self::parse)
    }

    /// What happened between `self` (earlier) and `later`, over `wall_ns` of wall time.
    pub fn delta(&self, later: &Self, wall_ns: u64) -> SchedDelta {
        SchedDelta {
            wall_ns,
            on_cpu_ns: later.on_cpu_ns.saturating_sub(self.on_cpu_ns),
            run_delay_ns: later.run_delay_ns.saturating_sub(self.run_delay_ns),
            timeslices: later.timeslices.saturating_sub(self.timeslices),
        }
    }
}

/// The calling thread's on-CPU time, ns (`CLOCK_THREAD_CPUTIME_ID`; reading it also
/// brings the kernel's accounting of the current slice up to date).
pub fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: ts is a valid timespec; the calling thread's CPU clock always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// A thread's time over one interval, split by where it went.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SchedDelta {
    /// The interval, ns.
    pub wall_ns: u64,
    /// On a CPU, ns.
    pub on_cpu_ns: u64,
    /// Runnable, waiting while another task of this kernel ran, ns.
    pub run_delay_ns: u64,
    /// Times switched in.
    pub timeslices: u64,
}

impl SchedDelta {
    /// Neither on a CPU nor waiting in this kernel's run queue, ns: for a thread that
    /// never sleeps, the time the hypervisor took (see the [module documentation](self)).
    pub fn lost_ns(&self) -> u64 {
        self.wall_ns
            .saturating_sub(self.on_cpu_ns)
            .saturating_sub(self.run_delay_ns)
    }
}

/// A process's context switches (`/proc/<pid>/status`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct CtxSwitches {
    /// It gave up the CPU (slept, blocked).
    pub voluntary: u64,
    /// It was preempted.
    pub involuntary: u64,
}

impl CtxSwitches {
    /// Parses the `voluntary_ctxt_switches` and `nonvoluntary_ctxt_switches` lines.
    pub fn parse(status: &str) -> Option<Self> {
        let field = |name: &str| {
            status
                .lines()
                .find_map(|l| l.strip_prefix(name))
                .and_then(|v| v.trim_start_matches(':').trim().parse().ok())
        };
        Some(Self {
            voluntary: field("voluntary_ctxt_switches")?,
            involuntary: field("nonvoluntary_ctxt_switches")?,
        })
    }

    /// The main thread of process `pid`.
    pub fn of_pid(pid: i32) -> io::Result<Self> {
        read_parsed(&format!("/proc/{pid}/status"), Self::parse)
    }

    /// The calling thread.
    pub fn of_this_thread() -> io::Result<Self> {
        read_parsed("/proc/thread-self/status", Self::parse)
    }
}

/// What the launcher samples of a running node (its main thread): scheduler accounting
/// and context switches, read together.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ProcSample {
    /// `schedstat`.
    pub sched: SchedStat,
    /// Context switches.
    pub ctx: CtxSwitches,
}

impl ProcSample {
    /// Process `pid`'s main thread now.
    pub fn of_pid(pid: i32) -> io::Result<Self> {
        Ok(Self {
            sched: SchedStat::of_pid(pid)?,
            ctx: CtxSwitches::of_pid(pid)?,
        })
    }
}

/// One row of a run's `host.csv`: at `t_ns`, the host's steal over all CPUs and the two
/// nodes' accounting (all counters since they started; a node not running yet or gone
/// reads 0). The launcher writes one every few ms of a real-time run; the report takes
/// the difference of the two rows around each outage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct HostSample {
    /// When, monotonic ns (the clock of every stamp of the traces).
    pub t_ns: u64,
    /// Steal summed over all CPUs, ns (whole `USER_HZ` ticks).
    pub steal_ns: u64,
    /// The plant's time on a CPU, ns.
    pub plant_on_cpu_ns: u64,
    /// The plant's run delay, ns.
    pub plant_run_delay_ns: u64,
    /// The plant's voluntary context switches.
    pub plant_voluntary: u64,
    /// The plant's involuntary context switches (preemptions).
    pub plant_involuntary: u64,
    /// The servo's time on a CPU, ns.
    pub servo_on_cpu_ns: u64,
    /// The servo's run delay, ns.
    pub servo_run_delay_ns: u64,
    /// The servo's voluntary context switches.
    pub servo_voluntary: u64,
    /// The servo's involuntary context switches (preemptions).
    pub servo_involuntary: u64,
}
wire::csv_record!(HostSample {
    t_ns,
    steal_ns,
    plant_on_cpu_ns,
    plant_run_delay_ns,
    plant_voluntary,
    plant_involuntary,
    servo_on_cpu_ns,
    servo_run_delay_ns,
    servo_voluntary,
    servo_involuntary,
});

impl HostSample {
    /// Samples now: the steal of every CPU and the two processes (`None`, or a process
    /// that cannot be read any more, gives zeros).
    pub fn now(plant_pid: Option<i32>, servo_pid: Option<i32>) -> Self {
        let t_ns = crate::clock::monotonic_ns();
        let steal_ns = cpu_steal_ns().map_or(0, |v| v.iter().sum());
        let read = |pid: Option<i32>| {
            pid.and_then(|p| ProcSample::of_pid(p).ok())
                .unwrap_or_default()
        };
        let (p, s) = (read(plant_pid), read(servo_pid));
        Self {
            t_ns,
            steal_ns,
            plant_on_cpu_ns: p.sched.on_cpu_ns,
            plant_run_delay_ns: p.sched.run_delay_ns,
            plant_voluntary: p.ctx.voluntary,
            plant_involuntary: p.ctx.involuntary,
            servo_on_cpu_ns: s.sched.on_cpu_ns,
            servo_run_delay_ns: s.sched.run_delay_ns,
            servo_voluntary: s.ctx.voluntary,
            servo_involuntary: s.ctx.involuntary,
        }
    }

    /// One node's counters in this row.
    pub fn node(&self, side: NodeSide) -> ProcSample {
        match side {
            NodeSide::Plant => ProcSample {
                sched: SchedStat {
                    on_cpu_ns: self.plant_on_cpu_ns,
                    run_delay_ns: self.plant_run_delay_ns,
                    timeslices: 0,
                },
                ctx: CtxSwitches {
                    voluntary: self.plant_voluntary,
                    involuntary: self.plant_involuntary,
                },
            },
            NodeSide::Servo => ProcSample {
                sched: SchedStat {
                    on_cpu_ns: self.servo_on_cpu_ns,
                    run_delay_ns: self.servo_run_delay_ns,
                    timeslices: 0,
                },
                ctx: CtxSwitches {
                    voluntary: self.servo_voluntary,
                    involuntary: self.servo_involuntary,
                },
            },
        }
    }
}

/// The two nodes of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeSide {
    /// plant-node.
    Plant,
    /// servo-node.
    Servo,
}

/// The kernel's `USER_HZ`: the unit of `/proc/stat`'s times, ticks per second.
pub fn user_hz() -> u64 {
    // SAFETY: sysconf is always safe to call.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if hz > 0 {
        hz as u64
    } else {
        100
    }
}

/// Per-CPU steal from the text of `/proc/stat`, in `USER_HZ` ticks, indexed by CPU
/// (a CPU missing from the file, offline say, reads 0).
pub fn parse_steal_ticks(proc_stat: &str) -> Vec<u64> {
    let mut out = Vec::new();
    for line in proc_stat.lines() {
        // "cpu0 …", "cpu1 …"; not the "cpu  …" total line.
        let Some(rest) = line
            .strip_prefix("cpu")
            .filter(|r| r.starts_with(|c: char| c.is_ascii_digit()))
        else {
            continue;
        };
        let mut fields = rest.split_ascii_whitespace();
        let Some(Ok(cpu)) = fields.next().map(str::parse::<usize>) else {
            continue;
        };
        // user nice system idle iowait irq softirq steal
        let Some(Ok(steal)) = fields.nth(7).map(str::parse::<u64>) else {
            continue;
        };
        if out.len() <= cpu {
            out.resize(cpu + 1, 0);
        }
        out[cpu] = steal;
    }
    out
}

/// Per-CPU steal so far, ns (a multiple of one `USER_HZ` tick: 10 ms at 100 Hz).
pub fn cpu_steal_ns() -> io::Result<Vec<u64>> {
    let ns_per_tick = 1_000_000_000 / user_hz();
    let text = std::fs::read_to_string("/proc/stat")?;
    Ok(parse_steal_ticks(&text)
        .into_iter()
        .map(|t| t.saturating_mul(ns_per_tick))
        .collect())
}

fn read_parsed<T>(path: &str, parse: impl Fn(&str) -> Option<T>) -> io::Result<T> {
    let text = std::fs::read_to_string(path)?;
    parse(&text).ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{path}: not in the kernel's format"),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::monotonic_ns;

    #[test]
    fn schedstat_and_status_parse_the_kernels_format() {
        assert_eq!(
            SchedStat::parse("107339 102207 2\n"),
            Some(SchedStat {
                on_cpu_ns: 107_339,
                run_delay_ns: 102_207,
                timeslices: 2
            })
        );
        assert_eq!(SchedStat::parse("12 x 3"), None);
        let status = "Name:\tx\nvoluntary_ctxt_switches:\t7\nnonvoluntary_ctxt_switches:\t31\n";
        assert_eq!(
            CtxSwitches::parse(status),
            Some(CtxSwitches {
                voluntary: 7,
                involuntary: 31
            })
        );
        assert_eq!(CtxSwitches::parse("Name:\tx\n"), None);
    }

    #[test]
    fn steal_is_the_eighth_number_of_each_cpu_line() {
        let stat = "cpu  937859 407411 118847 392452 8568 0 2004 1772 0 0\n\
                    cpu0 456334 204728 49817 218940 2700 0 160 900 0 0\n\
                    cpu1 481524 202683 69030 173511 5868 0 1843 871 0 0\n\
                    intr 8095910 0 0\nctxt 10302253\n";
        assert_eq!(parse_steal_ticks(stat), vec![900, 871]);
    }

    #[test]
    fn a_spinning_thread_is_on_a_cpu_for_most_of_its_wall_time() {
        let a = SchedStat::of_this_thread().unwrap();
        let t0 = monotonic_ns();
        while monotonic_ns() - t0 < 20_000_000 {
            std::hint::spin_loop();
        }
        let wall = monotonic_ns() - t0;
        let d = a.delta(&SchedStat::of_this_thread().unwrap(), wall);
        // Whatever the machine did to it, the three parts add up to the wall time, and
        // the thread ran for some of it (a machine that gave it nothing in 20 ms of
        // spinning is not one the nodes can run on).
        assert_eq!(
            d.on_cpu_ns + d.run_delay_ns + d.lost_ns(),
            wall.max(d.on_cpu_ns + d.run_delay_ns)
        );
        assert!(d.on_cpu_ns > 0);
        assert!(CtxSwitches::of_this_thread().is_ok());
        assert!(!cpu_steal_ns().unwrap().is_empty());
    }

    #[test]
    fn a_spinning_threads_on_cpu_time_is_read_up_to_date() {
        // 20 ms of spinning: without the refresh the file's on-CPU time lags by up to a
        // scheduler tick (ms). With it, the thread's CPU clock read right after differs
        // only by the CPU time of the reads themselves (µs): CPU time, not wall time, so
        // neither preemption nor steal between the two reads can add to it.
        let t0 = monotonic_ns();
        while monotonic_ns() - t0 < 20_000_000 {
            std::hint::spin_loop();
        }
        let s = SchedStat::of_this_thread().unwrap();
        let cpu = thread_cpu_ns();
        assert!(cpu >= s.on_cpu_ns, "{cpu} < {}", s.on_cpu_ns);
        assert!(
            cpu - s.on_cpu_ns < 500_000,
            "the on-CPU time read is {} ns of CPU time old",
            cpu - s.on_cpu_ns
        );
    }
}
