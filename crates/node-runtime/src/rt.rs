//! Real-time knobs that every node applies before its first tick, best effort.
//!
//! Each knob is asked for on the command line ([`RtArgs`]: `--cpu`, `--lock-memory`,
//! `--priority`; every node's CLI flattens the same struct, through `node-shell`, which
//! turns on this crate's `clap` feature); timer slack is always set
//! to its minimum. Where the system refuses (no privilege, an offline CPU), the node
//! says so once, loudly, and goes on; [`RtReport`] records which knobs took effect so
//! that a run's summary can say how trustworthy its latency figures are. A SCHED_FIFO
//! process is throttled by the kernel (`sched_rt_runtime_us` of every
//! `sched_rt_period_us`, by default 950 ms of each second): a busy-polling node would
//! lose 50 ms a second, so [`apply`] detects the limit and reports it.

use serde::{Deserialize, Serialize};

use crate::error::ArgError;
use crate::host::cpus_online;

/// The lowest and highest SCHED_FIFO priority accepted.
pub const PRIORITY_RANGE: core::ops::RangeInclusive<i32> = 1..=99;

/// What a node is asked to do: the real-time flags of every node's command line (a
/// clap struct with the `clap` feature; plain data, [`apply`]'s input, without it).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct RtArgs {
    /// Pin the process to this CPU.
    #[cfg_attr(feature = "clap", arg(long, value_name = "N"))]
    pub cpu: Option<usize>,
    /// Lock all present and future memory (mlockall) and pre-fault the stack.
    #[cfg_attr(feature = "clap", arg(long))]
    pub lock_memory: bool,
    /// Run under SCHED_FIFO at this priority (1–99).
    #[cfg_attr(feature = "clap", arg(long, value_name = "P"))]
    pub priority: Option<i32>,
}

impl RtArgs {
    /// Checks the knobs against this machine: `--cpu` below the online CPUs,
    /// `--priority` in [`PRIORITY_RANGE`].
    pub fn validate(&self) -> Result<(), ArgError> {
        if let Some(c) = self.cpu {
            let n = cpus_online();
            if c >= n {
                return Err(ArgError::range(
                    "--cpu",
                    c,
                    format!("0..={} (this machine's CPUs)", n - 1),
                ));
            }
        }
        if let Some(p) = self.priority {
            if !PRIORITY_RANGE.contains(&p) {
                return Err(ArgError::range(
                    "--priority",
                    p,
                    format!("{}..={}", PRIORITY_RANGE.start(), PRIORITY_RANGE.end()),
                ));
            }
        }
        Ok(())
    }

    /// The flags that give back these options when parsed.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(c) = self.cpu {
            a.extend(["--cpu".into(), c.to_string()]);
        }
        if self.lock_memory {
            a.push("--lock-memory".into());
        }
        if let Some(p) = self.priority {
            a.extend(["--priority".into(), p.to_string()]);
        }
        a
    }
}

/// What became of one knob.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "state", content = "detail")]
pub enum Knob {
    /// Not asked for.
    NotRequested,
    /// In effect.
    Applied(String),
    /// Asked for and refused by the system; the reason.
    Refused(String),
}

impl Knob {
    fn refused(&self) -> bool {
        matches!(self, Knob::Refused(_))
    }
}

impl core::fmt::Display for Knob {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Knob::NotRequested => f.write_str("off"),
            Knob::Applied(d) => write!(f, "{d}"),
            Knob::Refused(d) => write!(f, "REFUSED ({d})"),
        }
    }
}

/// Which knobs took effect.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtReport {
    /// CPU affinity.
    pub cpu: Knob,
    /// mlockall.
    pub lock_memory: Knob,
    /// SCHED_FIFO.
    pub priority: Knob,
    /// Timer slack (always asked for: 1 ns).
    pub timer_slack: Knob,
    /// Set when SCHED_FIFO is in effect and the kernel throttles real-time tasks: the
    /// budget, e.g. "950000 us of every 1000000 us".
    pub rt_throttle: Option<String>,
}

impl RtReport {
    /// Whether a knob that was asked for was refused, or real-time throttling applies.
    pub fn degraded(&self) -> bool {
        self.cpu.refused()
            || self.lock_memory.refused()
            || self.priority.refused()
            || self.timer_slack.refused()
            || self.rt_throttle.is_some()
    }

    /// One line for a summary: `cpu=1 mlock=on fifo=REFUSED (EPERM) slack=1ns`.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "cpu={} mlock={} fifo={} slack={}",
            self.cpu, self.lock_memory, self.priority, self.timer_slack
        );
        if let Some(t) = &self.rt_throttle {
            s.push_str(&format!(" rt-throttle={t}"));
        }
        s
    }

    /// Says, once and loudly on stderr, what was refused.
    pub fn warn(&self, node: &str) {
        if self.degraded() {
            eprintln!(
                "{node}: not real-time: latency figures will be worse than on a tuned host ({})",
                self.summary()
            );
            if let Some(t) = &self.rt_throttle {
                eprintln!(
                    "{node}: the kernel throttles SCHED_FIFO tasks to {t}: a busy-polling node \
                     stalls for the rest of each period (echo -1 > /proc/sys/kernel/sched_rt_runtime_us lifts it)"
                );
            }
        }
    }
}

fn errno_text() -> String {
    std::io::Error::last_os_error().to_string()
}

/// A time-sharing scheduling policy: the monitor's (`--sched`, a scenario's
/// `monitor.sched`) and the launcher's own while it watches a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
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

/// Applies the scheduling policy and nice value to this thread (threads it starts
/// afterwards inherit them); says what took effect, e.g. `SCHED_BATCH nice 0`.
pub fn apply_scheduling(sched: Sched, nice: i32) -> String {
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

/// Applies what `opts` asks, best effort, and says what took effect.
pub fn apply(opts: &RtArgs) -> RtReport {
    let cpu = match opts.cpu {
        None => Knob::NotRequested,
        Some(c) if c >= cpus_online() || c >= libc::CPU_SETSIZE as usize => Knob::Refused(format!(
            "cpu {c} does not exist: this machine has cpus 0..{}",
            cpus_online() - 1
        )),
        Some(c) => {
            // SAFETY: set is a plain bitset, zeroed and filled by libc's macros.
            let r = unsafe {
                let mut set: libc::cpu_set_t = core::mem::zeroed();
                libc::CPU_SET(c, &mut set);
                libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set)
            };
            if r == 0 {
                Knob::Applied(format!("{c}"))
            } else {
                Knob::Refused(errno_text())
            }
        }
    };
    let lock_memory = if opts.lock_memory {
        // SAFETY: mlockall has no memory-safety preconditions.
        let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if r == 0 {
            prefault_stack();
            Knob::Applied("on".into())
        } else {
            Knob::Refused(errno_text())
        }
    } else {
        Knob::NotRequested
    };
    let priority = match opts.priority {
        None => Knob::NotRequested,
        Some(p) if !PRIORITY_RANGE.contains(&p) => Knob::Refused(format!(
            "priority {p} is outside {}..={}",
            PRIORITY_RANGE.start(),
            PRIORITY_RANGE.end()
        )),
        Some(p) => {
            let param = libc::sched_param { sched_priority: p };
            // SAFETY: param is a valid sched_param.
            let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
            if r == 0 {
                Knob::Applied(format!("SCHED_FIFO {p}"))
            } else {
                Knob::Refused(errno_text())
            }
        }
    };
    // SAFETY: PR_SET_TIMERSLACK takes an unsigned long; 1 ns is the minimum.
    let r = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
    let timer_slack = if r == 0 {
        Knob::Applied("1ns".into())
    } else {
        Knob::Refused(errno_text())
    };
    let rt_throttle = match priority {
        Knob::Applied(_) => rt_throttle_budget(),
        _ => None,
    };
    RtReport {
        cpu,
        lock_memory,
        priority,
        timer_slack,
        rt_throttle,
    }
}

/// The kernel's real-time budget: SCHED_FIFO and SCHED_RR tasks together may run
/// `runtime_us` of every `period_us` on a CPU (`/proc/sys/kernel/sched_rt_runtime_us`,
/// `sched_rt_period_us`; a runtime of -1 is no limit).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtBudget {
    /// Real-time run time allowed per period, µs (-1: no limit).
    pub runtime_us: i64,
    /// The period, µs.
    pub period_us: i64,
}

impl RtBudget {
    /// The budget from the text of the two files (`None` when either is not a number).
    pub fn parse(runtime_text: &str, period_text: &str) -> Option<Self> {
        Some(Self {
            runtime_us: runtime_text.trim().parse().ok()?,
            period_us: period_text.trim().parse().ok()?,
        })
    }

    /// This kernel's budget (`None` when the files cannot be read).
    pub fn read() -> Option<Self> {
        let read = |p: &str| std::fs::read_to_string(p).ok();
        Self::parse(
            &read("/proc/sys/kernel/sched_rt_runtime_us")?,
            &read("/proc/sys/kernel/sched_rt_period_us")?,
        )
    }

    /// Whether a real-time task that never sleeps is stopped for part of each period.
    pub fn throttles(&self) -> bool {
        self.runtime_us >= 0 && self.runtime_us < self.period_us
    }
}

/// The kernel's real-time budget, when it throttles: "950000 us of every 1000000 us".
pub fn rt_throttle_budget() -> Option<String> {
    let b = RtBudget::read()?;
    b.throttles()
        .then(|| format!("{} us of every {} us", b.runtime_us, b.period_us))
}

/// Touches 256 KiB of stack so that its pages are resident before the first tick.
#[inline(never)]
pub fn prefault_stack() {
    let mut buf = [0u8; 256 * 1024];
    for i in (0..buf.len()).step_by(4096) {
        buf[i] = 1;
    }
    std::hint::black_box(&buf);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_asked_changes_only_the_timer_slack() {
        let r = apply(&RtArgs::default());
        assert_eq!(r.cpu, Knob::NotRequested);
        assert_eq!(r.lock_memory, Knob::NotRequested);
        assert_eq!(r.priority, Knob::NotRequested);
        assert_eq!(r.timer_slack, Knob::Applied("1ns".into()));
        assert!(!r.degraded());
    }

    #[test]
    fn impossible_requests_are_refused_with_a_reason_not_a_crash() {
        let asked = RtArgs {
            cpu: Some(100_000),
            lock_memory: false,
            priority: Some(0),
        };
        let r = apply(&asked);
        match &r.cpu {
            Knob::Refused(why) => assert!(why.contains("does not exist"), "{why}"),
            k => panic!("{k:?}"),
        }
        match &r.priority {
            Knob::Refused(why) => assert!(why.contains("1..=99"), "{why}"),
            k => panic!("{k:?}"),
        }
        assert!(r.degraded());
        assert!(r.summary().contains("REFUSED"));
        let e = asked.validate().unwrap_err().to_string();
        assert!(e.starts_with("--cpu 100000 is outside 0..="), "{e}");
        let e = RtArgs {
            priority: Some(0),
            ..Default::default()
        }
        .validate()
        .unwrap_err();
        assert_eq!(e.to_string(), "--priority 0 is outside 1..=99");
    }

    #[test]
    fn pinning_to_cpu_0_takes_effect() {
        // Every machine has cpu 0, and changing one's own affinity needs no privilege.
        let r = apply(&RtArgs {
            cpu: Some(0),
            ..Default::default()
        });
        assert_eq!(r.cpu, Knob::Applied("0".into()));
    }

    #[test]
    fn the_rt_budget_throttles_unless_it_is_minus_one() {
        let b = RtBudget::parse("950000\n", "1000000\n").unwrap();
        assert_eq!((b.runtime_us, b.period_us), (950_000, 1_000_000));
        assert!(b.throttles());
        assert!(!RtBudget::parse("-1\n", "1000000\n").unwrap().throttles());
        assert!(!RtBudget::parse("1000000", "1000000").unwrap().throttles());
        assert_eq!(RtBudget::parse("lots", "1000000"), None);
    }

    #[test]
    fn a_report_reads_back_from_its_json() {
        let r = apply(&RtArgs::default());
        let back: RtReport = serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
        assert_eq!(back, r);
    }
}
