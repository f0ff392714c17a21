//! The measurements: pauses of a spinning thread on every CPU and who took them, the
//! cost of the timer sleep, and the node's own pacer's floor. Each runs on threads of
//! its own, pinned, so that the caller's affinity and policy are not touched.

use std::sync::{Arc, Barrier};

use serde::{Deserialize, Serialize};

use node_runtime::clock::{monotonic_ns, sleep_until_ns};
use node_runtime::fmt::fmt_ns;
use node_runtime::host::sched::{cpu_steal_ns, SchedStat};
use node_runtime::pacer::{floor, DEFAULT_SPIN_MARGIN_US};
use node_runtime::rt::{apply, Knob, RtArgs};
use node_runtime::stats::LatencyStats;

use super::{Finding, Severity, GAP_BLOCKS_NS, GAP_THRESHOLD_NS, LOOP_TD_NS, LOOP_TS_NS};
use super::{FLOOR_BLOCKS_PCT, FLOOR_DEGRADES_PCT};

/// Most pauses one CPU's spinner keeps (preallocated: it allocates nothing while it
/// spins); later ones are counted in [`CpuGaps::gaps_dropped`].
pub const MAX_GAPS_PER_CPU: usize = 4096;
/// How far ahead the timer-sleep probe sleeps, ns (the pacer's sleeps end 50 µs before
/// a tick, so this is the sleep it makes).
pub const SLEEP_AHEAD_NS: u64 = 50_000;

/// Who took a pause from a spinning thread, from its own scheduler accounting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GapCause {
    /// Mostly run delay: another task of this kernel ran on the CPU (a neighbour).
    Neighbour,
    /// Mostly neither on the CPU nor waiting for it: the hypervisor took the CPU (steal).
    Hypervisor,
    /// Neither: the time was charged to the thread as on-CPU time: this kernel's
    /// interrupts and softirqs or, in a VM, the host handling this vCPU's exits (which
    /// the guest does not see as steal). The two cannot be told apart from inside.
    Kernel,
}

/// The pauses of one cause on one CPU.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CauseTotals {
    /// Pauses mostly of this cause.
    pub gaps: u64,
    /// Time of this cause over every pause, ns (a pause's time is split by cause).
    pub total_ns: u64,
    /// The longest pause mostly of this cause, ns.
    pub longest_ns: u64,
}

/// What the spinner on one CPU saw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CpuGaps {
    /// The CPU.
    pub cpu: usize,
    /// Whether the spinner was pinned to it (if not, the figures are of some CPU).
    pub pinned: bool,
    /// Pauses longer than the threshold between two clock reads.
    pub gaps: u64,
    /// Pauses beyond [`MAX_GAPS_PER_CPU`], counted but not attributed.
    pub gaps_dropped: u64,
    /// Their total time, ns.
    pub total_gap_ns: u64,
    /// The longest, ns.
    pub longest_gap_ns: u64,
    /// Taken by another task of this kernel.
    pub neighbour: CauseTotals,
    /// Taken by the hypervisor.
    pub hypervisor: CauseTotals,
    /// Charged to the thread: this kernel's interrupts, or the host's handling of this
    /// vCPU's exits.
    pub kernel: CauseTotals,
    /// `/proc/stat` steal of this CPU over the probe, ns (in 10 ms ticks).
    pub proc_stat_steal_ns: u64,
}

impl CpuGaps {
    fn cause(&self, c: GapCause) -> &CauseTotals {
        match c {
            GapCause::Neighbour => &self.neighbour,
            GapCause::Hypervisor => &self.hypervisor,
            GapCause::Kernel => &self.kernel,
        }
    }
}

/// The gap probe: one spinning thread per CPU, all at once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GapProbe {
    /// How long each spun, s.
    pub seconds: f64,
    /// A pause counts when two consecutive clock reads are further apart than this, ns.
    pub threshold_ns: u64,
    /// Per CPU.
    pub cpus: Vec<CpuGaps>,
}

/// Figures of a probe of `clock_nanosleep`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SleepProbe {
    /// The CPU it ran on (pinned).
    pub cpu: usize,
    /// Timer sleep: wake-up minus target; past target: the call's duration; ns.
    pub stats: LatencyStats,
}

/// The node's own pacer, as the plant waits, with no IPC ([`node_runtime::pacer::floor`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorProbe {
    /// Length, s.
    pub seconds: f64,
    /// The CPU it ran on.
    pub cpu: usize,
    /// Whether it was pinned there.
    pub pinned: bool,
    /// Td it was judged against, ns.
    pub td_ns: u64,
    /// Ticks.
    pub ticks: u64,
    /// Ticks late by more than Td, %.
    pub late_td_pct: f64,
    /// Ticks late by more than a period, %.
    pub late_period_pct: f64,
    /// Wake-up minus deadline, ns.
    pub lateness: LatencyStats,
}

/// Every measurement of a doctor run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Probes {
    /// Pauses of a spinning thread on every CPU.
    pub gaps: GapProbe,
    /// `clock_nanosleep` to [`SLEEP_AHEAD_NS`] ahead: how late it wakes.
    pub timer_sleep: SleepProbe,
    /// `clock_nanosleep` on a target already past: what the call costs (the pacer
    /// never makes it: [`node_runtime::clock::sleep_until_ns`] checks first).
    pub past_target_sleep: SleepProbe,
    /// The pacer's floor.
    pub floor: FloorProbe,
}

fn pinned_thread<T: Send + 'static>(
    name: String,
    cpu: usize,
    f: impl FnOnce(bool) -> T + Send + 'static,
) -> std::io::Result<std::thread::JoinHandle<T>> {
    std::thread::Builder::new().name(name).spawn(move || {
        let r = apply(&RtArgs {
            cpu: Some(cpu),
            ..Default::default()
        });
        f(matches!(r.cpu, Knob::Applied(_)))
    })
}

fn join<T>(h: std::thread::JoinHandle<T>) -> std::io::Result<T> {
    h.join()
        .map_err(|_| std::io::Error::other("a doctor probe thread panicked"))
}

/// One pause: its length and the parts of it the thread's accounting explains.
#[derive(Debug, Clone, Copy)]
struct Gap {
    len_ns: u64,
    run_delay_ns: u64,
    lost_ns: u64,
}

impl Gap {
    /// The split of the pause: run delay, lost (hypervisor), the rest (kernel).
    fn split(&self) -> [(GapCause, u64); 3] {
        let rd = self.run_delay_ns.min(self.len_ns);
        let lost = self.lost_ns.min(self.len_ns - rd);
        [
            (GapCause::Neighbour, rd),
            (GapCause::Hypervisor, lost),
            (GapCause::Kernel, self.len_ns - rd - lost),
        ]
    }

    /// The cause that took most of it.
    fn cause(&self) -> GapCause {
        let s = self.split();
        s.iter()
            .max_by_key(|(_, ns)| *ns)
            .map(|(c, _)| *c)
            .unwrap_or(GapCause::Kernel)
    }
}

/// Spins for `dur_ns`, recording every pause over `threshold_ns`; after each, reads the
/// thread's accounting and attributes the pause from the change since the last reading.
fn spin_for_gaps(dur_ns: u64, threshold_ns: u64, start: &Barrier) -> (Vec<Gap>, u64) {
    let mut gaps = Vec::with_capacity(MAX_GAPS_PER_CPU);
    let mut dropped = 0;
    start.wait();
    let mut stat = SchedStat::of_this_thread().ok();
    let mut stat_ns = monotonic_ns();
    let end_ns = stat_ns + dur_ns;
    let mut last_ns = monotonic_ns();
    loop {
        let now_ns = monotonic_ns();
        if now_ns - last_ns > threshold_ns {
            let later = SchedStat::of_this_thread().ok();
            let later_ns = monotonic_ns();
            let (run_delay_ns, lost_ns) = match (stat, later) {
                (Some(a), Some(b)) => {
                    let d = a.delta(&b, later_ns - stat_ns);
                    (d.run_delay_ns, d.lost_ns())
                }
                _ => (0, 0),
            };
            if gaps.len() < gaps.capacity() {
                gaps.push(Gap {
                    len_ns: now_ns - last_ns,
                    run_delay_ns,
                    lost_ns,
                });
            } else {
                dropped += 1;
            }
            (stat, stat_ns) = (later, later_ns);
            // The reading itself is not a pause of the machine's.
            last_ns = monotonic_ns();
            continue;
        }
        if now_ns >= end_ns {
            return (gaps, dropped);
        }
        last_ns = now_ns;
        core::hint::spin_loop();
    }
}

fn totals(cpu: usize, pinned: bool, gaps: &[Gap], dropped: u64, steal_ns: u64) -> CpuGaps {
    let mut c = CpuGaps {
        cpu,
        pinned,
        gaps: gaps.len() as u64 + dropped,
        gaps_dropped: dropped,
        total_gap_ns: 0,
        longest_gap_ns: 0,
        neighbour: CauseTotals::default(),
        hypervisor: CauseTotals::default(),
        kernel: CauseTotals::default(),
        proc_stat_steal_ns: steal_ns,
    };
    for g in gaps {
        c.total_gap_ns += g.len_ns;
        c.longest_gap_ns = c.longest_gap_ns.max(g.len_ns);
        for (cause, ns) in g.split() {
            let t = match cause {
                GapCause::Neighbour => &mut c.neighbour,
                GapCause::Hypervisor => &mut c.hypervisor,
                GapCause::Kernel => &mut c.kernel,
            };
            t.total_ns += ns;
            if cause == g.cause() {
                t.gaps += 1;
                t.longest_ns = t.longest_ns.max(g.len_ns);
            }
        }
    }
    c
}

/// The gap probe: a thread pinned to each online CPU, all spinning at once for
/// `seconds`, each recording its pauses over [`GAP_THRESHOLD_NS`] and who took them;
/// `/proc/stat` steal per CPU over the same time.
pub fn gap_probe(seconds: f64) -> std::io::Result<GapProbe> {
    let n = node_runtime::host::cpus_online();
    let dur_ns = (seconds * 1e9) as u64;
    let start = Arc::new(Barrier::new(n + 1));
    let mut handles = Vec::with_capacity(n);
    for cpu in 0..n {
        let start = start.clone();
        handles.push(pinned_thread(
            format!("doctor-gaps-{cpu}"),
            cpu,
            move |pinned| {
                let (g, dropped) = spin_for_gaps(dur_ns, GAP_THRESHOLD_NS, &start);
                (pinned, g, dropped)
            },
        )?);
    }
    let steal_before = cpu_steal_ns().unwrap_or_default();
    start.wait();
    let mut cpus = Vec::with_capacity(n);
    let results: Vec<_> = handles.into_iter().map(join).collect::<Result<_, _>>()?;
    let steal_after = cpu_steal_ns().unwrap_or_default();
    for (cpu, (pinned, g, dropped)) in results.into_iter().enumerate() {
        let steal = |v: &Vec<u64>| v.get(cpu).copied().unwrap_or(0);
        let steal_ns = steal(&steal_after).saturating_sub(steal(&steal_before));
        cpus.push(totals(cpu, pinned, &g, dropped, steal_ns));
    }
    Ok(GapProbe {
        seconds,
        threshold_ns: GAP_THRESHOLD_NS,
        cpus,
    })
}

/// `clock_nanosleep` (`TIMER_ABSTIME`, `CLOCK_MONOTONIC`) `sleeps` times on `cpu`: to
/// [`SLEEP_AHEAD_NS`] ahead (how late it wakes), then on a target 1 µs past (how long
/// the call takes).
pub fn sleep_probes(cpu: usize, sleeps: usize) -> std::io::Result<(SleepProbe, SleepProbe)> {
    let h = pinned_thread("doctor-sleep".into(), cpu, move |_| {
        let mut late = Vec::with_capacity(sleeps);
        for _ in 0..sleeps {
            let target_ns = monotonic_ns() + SLEEP_AHEAD_NS;
            sleep_until_ns(target_ns);
            late.push(monotonic_ns().saturating_sub(target_ns));
        }
        let mut past = Vec::with_capacity(sleeps);
        for _ in 0..sleeps {
            let t0_ns = monotonic_ns();
            let target_ns = t0_ns - 1_000;
            let ts = libc::timespec {
                tv_sec: (target_ns / 1_000_000_000) as libc::time_t,
                tv_nsec: (target_ns % 1_000_000_000) as libc::c_long,
            };
            // SAFETY: ts is valid; a null remainder is allowed with TIMER_ABSTIME. The
            // raw call on purpose: this measures the call the pacer never makes.
            unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    core::ptr::null_mut(),
                )
            };
            past.push(monotonic_ns() - t0_ns);
        }
        (late, past)
    })?;
    let (late, past) = join(h)?;
    let probe = |v: Vec<u64>| SleepProbe {
        cpu,
        stats: LatencyStats::of_values(v).unwrap_or_default(),
    };
    Ok((probe(late), probe(past)))
}

/// The pacer's floor for `seconds` on `cpu`, at 40 kHz with the plant's default spin
/// margin, judged against the paper's Td.
pub fn floor_probe(cpu: usize, seconds: f64) -> std::io::Result<FloorProbe> {
    let h = pinned_thread("doctor-floor".into(), cpu, move |pinned| {
        let f = floor(
            seconds,
            LOOP_TS_NS,
            DEFAULT_SPIN_MARGIN_US * 1_000,
            None,
            LOOP_TD_NS,
        );
        FloorProbe {
            seconds,
            cpu,
            pinned,
            td_ns: LOOP_TD_NS,
            ticks: f.ticks,
            late_td_pct: f.late_td_pct(),
            late_period_pct: f.late_period_pct(),
            lateness: LatencyStats::of(&f.lateness),
        }
    })?;
    join(h)
}

fn cause_finding(p: &GapProbe, cause: GapCause) -> Finding {
    let (name, fix) = match cause {
        GapCause::Neighbour => (
            "preempted_by_task",
            "keep other tasks off the loop's CPUs (isolcpus, or a cpuset), and run the nodes \
             SCHED_FIFO (priority = 80 in the scenario's [realtime])",
        ),
        GapCause::Hypervisor => (
            "steal",
            "run on bare metal or a VM with dedicated vCPUs (pinned, not overcommitted)",
        ),
        GapCause::Kernel => (
            "kernel_or_vm_exits",
            "nohz_full and rcu_nocbs for the loop's CPUs, and irqaffinity= the others, on the \
             kernel command line; in a VM, dedicated vCPUs (the host's handling of exits is \
             charged to the guest)",
        ),
    };
    let mut parts = Vec::new();
    let mut longest = 0;
    let mut steal_ns = 0;
    for c in &p.cpus {
        let t = c.cause(cause);
        longest = longest.max(t.longest_ns);
        steal_ns += c.proc_stat_steal_ns;
        if t.gaps > 0 {
            parts.push(format!(
                "cpu{}: {} pauses, longest {}, {} in all",
                c.cpu,
                t.gaps,
                fmt_ns(t.longest_ns),
                fmt_ns(t.total_ns)
            ));
        }
    }
    let gaps: u64 = p.cpus.iter().map(|c| c.cause(cause).gaps).sum();
    let proc_steal = cause == GapCause::Hypervisor && steal_ns > 0;
    let severity = if longest >= GAP_BLOCKS_NS {
        Severity::Blocks
    } else if gaps > 0 || proc_steal {
        Severity::Degrades
    } else {
        Severity::Ok
    };
    let mut observed = if parts.is_empty() {
        format!(
            "no pause over {} in {} s of spinning",
            fmt_ns(p.threshold_ns),
            p.seconds
        )
    } else {
        format!("in {} s: {}", p.seconds, parts.join("; "))
    };
    if cause == GapCause::Hypervisor {
        observed.push_str(&format!("; /proc/stat steal {}", fmt_ns(steal_ns)));
    }
    Finding::new(name, severity, observed, fix)
}

/// The findings of the measurements: one per cause of pauses, the floor, the sleep.
pub fn probe_findings(p: &Probes) -> Vec<Finding> {
    let mut out: Vec<Finding> = [GapCause::Neighbour, GapCause::Hypervisor, GapCause::Kernel]
        .into_iter()
        .map(|c| cause_finding(&p.gaps, c))
        .collect();
    let f = &p.floor;
    let severity = if f.late_td_pct >= FLOOR_BLOCKS_PCT {
        Severity::Blocks
    } else if f.late_td_pct >= FLOOR_DEGRADES_PCT {
        Severity::Degrades
    } else {
        Severity::Ok
    };
    out.push(Finding::new(
        "timer_floor",
        severity,
        format!(
            "{:.4} % of {} ticks late by > Td ({}), {:.4} % by > a period; max {}",
            f.late_td_pct,
            f.ticks,
            fmt_ns(f.td_ns),
            f.late_period_pct,
            fmt_ns(f.lateness.max_ns)
        ),
        "the fixes of the pauses above (isolated CPUs, SCHED_FIFO without throttling, \
         dedicated vCPUs)",
    ));
    let s = &p.timer_sleep.stats;
    let margin_ns = DEFAULT_SPIN_MARGIN_US * 1_000;
    let late = s.p99_ns > margin_ns;
    out.push(Finding {
        name: "timer_sleep".into(),
        severity: if late {
            Severity::Degrades
        } else {
            Severity::Ok
        },
        observed: format!(
            "wakes late by p50 {} p99 {} (the pacer's spin margin is {})",
            fmt_ns(s.p50_ns),
            fmt_ns(s.p99_ns),
            fmt_ns(margin_ns)
        ),
        fix: if late {
            format!(
                "raise [realtime] spin_margin_us above the p99 ({} µs), or to 25000 to spin \
                 every period",
                s.p99_ns.div_ceil(1_000)
            )
        } else {
            String::new()
        },
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pause_is_split_by_its_accounting_and_named_by_its_largest_part() {
        let g = |len_ns, run_delay_ns, lost_ns| Gap {
            len_ns,
            run_delay_ns,
            lost_ns,
        };
        assert_eq!(g(2_000_000, 1_900_000, 50_000).cause(), GapCause::Neighbour);
        assert_eq!(g(1_200_000, 0, 1_190_000).cause(), GapCause::Hypervisor);
        assert_eq!(g(80_000, 0, 2_000).cause(), GapCause::Kernel);
        // Accounting larger than the pause (it spans the reading too) is clamped.
        let parts = g(1_000, 900, 900).split();
        assert_eq!(parts.map(|(_, ns)| ns), [900, 100, 0]);
        let c = totals(
            1,
            true,
            &[g(2_000_000, 1_900_000, 0), g(1_000_000, 0, 1_000_000)],
            3,
            10_000_000,
        );
        assert_eq!(
            (c.gaps, c.gaps_dropped, c.longest_gap_ns),
            (5, 3, 2_000_000)
        );
        assert_eq!(c.neighbour.gaps, 1);
        assert_eq!(c.hypervisor.total_ns, 1_000_000);
        assert_eq!(c.kernel.total_ns, 100_000);
    }

    #[test]
    fn the_probes_run_on_this_host_and_account_for_what_they_saw() {
        let p = gap_probe(0.05).unwrap();
        assert_eq!(p.cpus.len(), node_runtime::host::cpus_online());
        for c in &p.cpus {
            assert!(c.pinned, "{c:?}");
            let split = c.neighbour.total_ns + c.hypervisor.total_ns + c.kernel.total_ns;
            let attributed = c.gaps - c.gaps_dropped;
            assert_eq!(
                c.neighbour.gaps + c.hypervisor.gaps + c.kernel.gaps,
                attributed
            );
            assert!(
                split <= c.total_gap_ns && c.longest_gap_ns <= c.total_gap_ns,
                "{c:?}"
            );
        }
        let (late, past) = sleep_probes(0, 20).unwrap();
        assert_eq!((late.stats.count, past.stats.count), (20, 20));
        let f = floor_probe(0, 0.01).unwrap();
        assert_eq!(f.ticks, 400);
        assert!(f.pinned);
    }
}
