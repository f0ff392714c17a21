//! Outages: runs of consecutive ticks whose command did not come in time, each explained.
//!
//! For every outage the report says when it was, how long it lasted, what the drive did
//! (its safe state, the peak |PES|), which side of the loop was late (from the traces'
//! own stamps), and, where the launcher sampled the host during the run (`host.csv`, see
//! [`node_runtime::host::sched::HostSample`]), where the late node's time went over it:
//!
//! - **plant late**: some tick of the outage woke at least half the outage's length
//!   after its deadline (the plant itself was held up; its catch-up ticks come faster
//!   than any servo answers, and those it skips are misses);
//! - **servo late**: from the publication of the outage's first sample on, the servo sent
//!   no command for at least half the outage's length;
//! - **both**, or **neither** (commands came, each one just too late).
//!
//! The cause, from the late node's scheduler accounting over the host samples around the
//! outage ([`OutageCause`]): another task of this kernel had its CPU (run delay), it
//! slept or was stopped, or neither: the hypervisor took the CPU or an interrupt ran
//! (the guest cannot tell the two apart per outage; an ftrace of the run can, see
//! `docs/guide.md`, "Why the loop misses"). Over the whole run, [`HostRun`] gives the
//! time each node lost (neither on a CPU nor waiting: for a node that never sleeps, what
//! the hypervisor took) beside the host's steal.

use node_runtime::host::sched::{HostSample, NodeSide};
use serde::{Deserialize, Serialize};
use wire::{PlantTruth, SafeStateCode, ServoTelemetry, SAFE_NONE};

/// The shortest run of consecutive misses reported as an outage, ticks: the default trip
/// count of the drive's amplifier watchdog (100 µs at 40 kHz), so that every outage that
/// could have made the drive take its safe state is listed.
pub const OUTAGE_MIN_TICKS: u64 = node_runtime::safety::DEFAULT_TRIP_AFTER_MISSES as u64;
/// How long after an outage its effect on the head is still counted, ticks (1 ms at
/// 40 kHz: the servo's recovery from the drift).
pub const OUTAGE_RECOVERY_TICKS: u64 = 40;

/// One outage: consecutive ticks whose command did not come in time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Outage {
    /// The first missed tick.
    pub from_seq: u64,
    /// Its time t_k, s.
    pub at_s: f64,
    /// Consecutive missed ticks.
    pub ticks: u64,
    /// Their duration, ms (ticks · Ts).
    pub duration_ms: f64,
    /// The safe state the drive took during it (`none`: it held the last command for the
    /// whole outage: shorter than its watchdog's trip count, or `hold` configured).
    pub safe_state: SafeStateCode,
    /// The tick at which the drive took it, if it did.
    pub safe_from_seq: Option<u64>,
    /// The largest |PES| = |y − d − yr| of the true head, µm, over the outage and the
    /// [`OUTAGE_RECOVERY_TICKS`] after it (yr: the servo's last reference before it);
    /// of the measured head, |y_meas − yr|, for a plant side without truth
    /// ([`PositionSource::Measured`](crate::position::PositionSource)).
    pub peak_abs_pes_um: f64,
    /// The latest wake-up of the plant over the outage's ticks (wake − deadline), µs.
    #[serde(default)]
    pub plant_late_max_us: f64,
    /// The longest time in which the servo sent no command, from the publication of the
    /// outage's first sample to its first command for a sample after the outage, µs
    /// (`None`: it never answered after the outage).
    #[serde(default)]
    pub servo_silent_us: Option<f64>,
    /// Which side was late, from the traces' own stamps ([`LateSide`]).
    #[serde(default)]
    pub late_side: LateSide,
    /// Where the late node's time went, from the host samples around the outage (`None`:
    /// the host was not sampled: a lockstep or in-process run).
    #[serde(default)]
    pub host: Option<OutageHost>,
}

/// Which side of the loop an outage came from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LateSide {
    /// The plant woke late.
    Plant,
    /// The servo did not answer.
    Servo,
    /// Both.
    Both,
    /// Neither: commands came, each just too late.
    #[default]
    Neither,
}

impl LateSide {
    /// The side as the text report writes it.
    pub fn describe(self) -> &'static str {
        match self {
            LateSide::Plant => "the plant woke late",
            LateSide::Servo => "the servo did not answer",
            LateSide::Both => "the plant woke late and the servo did not answer",
            LateSide::Neither => "commands came, each just too late",
        }
    }
}

/// Where the late node's time went over an outage: the difference of the two host
/// samples around it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutageHost {
    /// The node whose accounting this is (the late one; the servo when neither or both).
    pub node: NodeSide,
    /// The sampled window that holds the outage, ms.
    pub window_ms: f64,
    /// Runnable but waiting while another task of this kernel had its CPU, ms: the waits
    /// that ended in the window (the kernel adds a wait, exactly, when the node gets its
    /// CPU back; one that began before the window counts whole, so this may exceed it).
    pub run_delay_ms: f64,
    /// Times it was preempted.
    pub involuntary: u64,
    /// Times it slept.
    pub voluntary: u64,
    /// The host's steal over all CPUs in the window, ms (`/proc/stat`, in whole 10 ms
    /// ticks: too coarse for one outage, summed over a run it is the cross-check).
    pub steal_ms: f64,
    /// The cause this points to.
    pub cause: OutageCause,
}

/// Where each node's time went over the whole sampled run (first to last host sample
/// with both nodes running): exact to a scheduler tick (4 ms) at each end.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HostRun {
    /// The sampled span, ms.
    pub wall_ms: f64,
    /// Host samples in it.
    pub samples: u64,
    /// The host's steal over it, all CPUs, ms (`/proc/stat`).
    pub steal_ms: f64,
    /// The plant's accounting.
    pub plant: NodeTime,
    /// The servo's accounting.
    pub servo: NodeTime,
}

/// One node's time over [`HostRun`]'s span.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeTime {
    /// On a CPU, ms.
    pub on_cpu_ms: f64,
    /// Runnable, waiting while another task of this kernel ran, ms.
    pub run_delay_ms: f64,
    /// Neither, ms: for a node that never sleeps (`voluntary` 0), what the hypervisor
    /// took.
    pub lost_ms: f64,
    /// Preemptions.
    pub involuntary: u64,
    /// Sleeps.
    pub voluntary: u64,
}

impl HostRun {
    /// The run's span of `host` (increasing time); `None` without two samples with both
    /// nodes running.
    pub fn of(host: &[HostSample]) -> Option<Self> {
        let running = |h: &&HostSample| h.plant_on_cpu_ns > 0 && h.servo_on_cpu_ns > 0;
        let a = host.iter().find(running)?;
        let b = host.iter().rev().find(running)?;
        if b.t_ns <= a.t_ns {
            return None;
        }
        let wall_ns = b.t_ns - a.t_ns;
        let node = |side: NodeSide| {
            let (pa, pb) = (a.node(side), b.node(side));
            let d = pa.sched.delta(&pb.sched, wall_ns);
            NodeTime {
                on_cpu_ms: d.on_cpu_ns as f64 / 1e6,
                run_delay_ms: d.run_delay_ns as f64 / 1e6,
                lost_ms: d.lost_ns() as f64 / 1e6,
                involuntary: pb.ctx.involuntary.saturating_sub(pa.ctx.involuntary),
                voluntary: pb.ctx.voluntary.saturating_sub(pa.ctx.voluntary),
            }
        };
        Some(Self {
            wall_ms: wall_ns as f64 / 1e6,
            samples: host
                .iter()
                .filter(|h| (a.t_ns..=b.t_ns).contains(&h.t_ns))
                .count() as u64,
            steal_ms: b.steal_ns.saturating_sub(a.steal_ns) as f64 / 1e6,
            plant: node(NodeSide::Plant),
            servo: node(NodeSide::Servo),
        })
    }
}

/// What took the late node's time, from its scheduler accounting over the host samples
/// around the outage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutageCause {
    /// Another task of this kernel had its CPU (run delay ≥ half the late time).
    Preempted,
    /// It slept (or was stopped) in the window.
    Slept,
    /// Neither: this kernel's scheduler did not take its CPU, so the hypervisor did
    /// (steal) or an interrupt ran. The guest cannot tell the two apart per outage (its
    /// on-CPU time of a running thread is brought up to date only at a scheduler tick,
    /// 4 ms here, so wall − on-CPU − run delay is ±4 ms per sample); an ftrace of the run
    /// can (no guest event at all during the gap: the hypervisor), and over a whole run
    /// the lost time is exact ([`HostRun`]).
    NotScheduled,
}

impl OutageCause {
    /// The cause as the text report writes it.
    pub fn describe(self) -> &'static str {
        match self {
            OutageCause::Preempted => "preempted by another task",
            OutageCause::Slept => "asleep or stopped",
            OutageCause::NotScheduled => "not descheduled by this kernel (hypervisor or interrupt)",
        }
    }
}

/// The outages among `ticks` ((seq, missed), in order): every run of at least
/// [`OUTAGE_MIN_TICKS`] consecutive misses, as (index of its first tick, its length). The
/// one definition of an outage: the report's list and the PES "untouched by an outage"
/// both use it.
pub fn outage_spans(ticks: impl IntoIterator<Item = bool>) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut run_from = None;
    let mut n = 0;
    for (i, missed) in ticks.into_iter().enumerate() {
        n = i + 1;
        match (missed, run_from) {
            (true, None) => run_from = Some(i),
            (false, Some(from)) => {
                if (i - from) as u64 >= OUTAGE_MIN_TICKS {
                    out.push((from, i - from));
                }
                run_from = None;
            }
            _ => {}
        }
    }
    if let Some(from) = run_from {
        if (n - from) as u64 >= OUTAGE_MIN_TICKS {
            out.push((from, n - from));
        }
    }
    out
}

/// The outages of `truth` (every tick, in order), with the references of `telemetry`.
pub fn outages(truth: &[PlantTruth], telemetry: &[ServoTelemetry]) -> Vec<Outage> {
    explain_outages(truth, telemetry, &[])
}

/// [`outages`], each with where the late node's time went from `host`: the host samples
/// of the run, in increasing time (empty: not sampled, [`Outage::host`] stays `None`).
pub fn explain_outages(
    truth: &[PlantTruth],
    telemetry: &[ServoTelemetry],
    host: &[HostSample],
) -> Vec<Outage> {
    let source = crate::position::PositionSource::of_truth(truth);
    let ts_s = match truth {
        [a, b, ..] => b.t_s - a.t_s,
        _ => 0.0,
    };
    let mut out = Vec::new();
    let mut tel = telemetry.iter().peekable();
    let mut yr_um = 0.0;
    for (start, ticks) in outage_spans(truth.iter().map(|t| t.miss != 0)) {
        // The servo's last reference before the outage.
        while let Some(m) = tel.peek() {
            if m.seq >= truth[start].seq {
                break;
            }
            yr_um = m.yr_um;
            tel.next();
        }
        let k = start + ticks;
        let run = &truth[start..k];
        let safe = run.iter().find(|t| t.safe_state != SAFE_NONE);
        let until = (k + OUTAGE_RECOVERY_TICKS as usize).min(truth.len());
        let peak_abs_pes_um = truth[start..until]
            .iter()
            .map(|t| source.truth_pes_um(t, yr_um).abs())
            .fold(0.0, f64::max);
        let duration_ms = ticks as f64 * ts_s * 1e3;
        let first = &truth[start];
        let plant_late_max_us =
            run.iter().map(|t| t.lateness_ns.max(0)).max().unwrap_or(0) as f64 / 1e3;
        // The servo's commands over the outage and its first after it: the longest time
        // from the outage's first sample on in which it sent nothing.
        let end_seq = truth[k - 1].seq;
        let mut silent_ns = 0u64;
        let mut since_ns = first.published_ns;
        let mut answered_after = None;
        for m in telemetry[telemetry.partition_point(|m| m.seq < first.seq)..].iter() {
            silent_ns = silent_ns.max(m.sent_ns.saturating_sub(since_ns));
            since_ns = since_ns.max(m.sent_ns);
            if m.seq > end_seq {
                answered_after = Some(m.sent_ns);
                break;
            }
        }
        let servo_silent_us = answered_after.map(|_| silent_ns as f64 / 1e3);
        let half_us = duration_ms * 1e3 / 2.0;
        let plant_late = plant_late_max_us > 0.0 && plant_late_max_us >= half_us;
        let servo_late = servo_silent_us.is_none_or(|r| r >= half_us);
        let late_side = match (plant_late, servo_late) {
            (true, true) => LateSide::Both,
            (true, false) => LateSide::Plant,
            (false, true) => LateSide::Servo,
            (false, false) => LateSide::Neither,
        };
        // The span the late side was held up over, monotonic ns.
        let last = &truth[k - 1];
        let from_ns = first.deadline_ns;
        let to_ns = last.wake_ns.max(answered_after.unwrap_or(last.wake_ns));
        let (node, late_us) = match late_side {
            LateSide::Plant => (NodeSide::Plant, plant_late_max_us),
            _ => (
                NodeSide::Servo,
                servo_silent_us.unwrap_or(duration_ms * 1e3),
            ),
        };
        out.push(Outage {
            from_seq: first.seq,
            at_s: first.t_s,
            ticks: ticks as u64,
            duration_ms,
            safe_state: SafeStateCode(safe.map_or(SAFE_NONE, |t| t.safe_state)),
            safe_from_seq: safe.map(|t| t.seq),
            peak_abs_pes_um,
            plant_late_max_us,
            servo_silent_us,
            late_side,
            host: host_over(host, node, from_ns, to_ns, late_us),
        });
    }
    out
}

/// Where `node`'s time went between the last host sample at or before `from_ns` and the
/// first at or after `to_ns`; `late_us`: how long it was late, for the cause.
fn host_over(
    host: &[HostSample],
    node: NodeSide,
    from_ns: u64,
    to_ns: u64,
    late_us: f64,
) -> Option<OutageHost> {
    let a = host[..host.partition_point(|h| h.t_ns <= from_ns)].last()?;
    let b = host.get(host.partition_point(|h| h.t_ns < to_ns))?;
    let (pa, pb) = (a.node(node), b.node(node));
    // A node not running yet (or gone) at either end reads zeros: no window.
    if pa.sched.on_cpu_ns == 0 || pb.sched.on_cpu_ns < pa.sched.on_cpu_ns {
        return None;
    }
    let d = pa.sched.delta(&pb.sched, b.t_ns - a.t_ns);
    let voluntary = pb.ctx.voluntary.saturating_sub(pa.ctx.voluntary);
    let involuntary = pb.ctx.involuntary.saturating_sub(pa.ctx.involuntary);
    let ms = |ns: u64| ns as f64 / 1e6;
    let half_late_ns = (late_us * 1e3 / 2.0) as u64;
    let cause = if d.run_delay_ns >= half_late_ns {
        OutageCause::Preempted
    } else if voluntary > 0 {
        OutageCause::Slept
    } else {
        OutageCause::NotScheduled
    };
    Some(OutageHost {
        node,
        window_ms: ms(d.wall_ns),
        run_delay_ms: ms(d.run_delay_ns),
        involuntary,
        voluntary,
        steal_ms: ms(b.steal_ns.saturating_sub(a.steal_ns)),
        cause,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use wire::{SAFE_COAST, SAFE_NONE};

    /// 200 ticks at 25 µs, the head 0.1 µm off a track at yr = 2 µm, with misses over
    /// `gaps` (from, len); the watchdog coasting from the 4th miss, and the head drifting
    /// 0.01 µm per coasting tick.
    pub(crate) fn trace(gaps: &[(usize, usize)]) -> (Vec<PlantTruth>, Vec<ServoTelemetry>) {
        let mut truth = Vec::new();
        let mut tele = Vec::new();
        let mut drift = 0.0;
        for k in 0..200usize {
            let gap = gaps.iter().find(|(f, n)| (*f..f + n).contains(&k));
            let miss = gap.is_some();
            let safe = gap.is_some_and(|(f, _)| k >= f + 3);
            if safe {
                drift += 0.01;
            } else if !miss {
                drift = 0.0;
            }
            truth.push(PlantTruth {
                seq: k as u64,
                t_s: k as f64 * 25e-6,
                y_um: 2.1 + drift,
                miss: u32::from(miss),
                safe_state: if safe { SAFE_COAST } else { SAFE_NONE },
                ..Default::default()
            });
            if !miss {
                tele.push(ServoTelemetry {
                    seq: k as u64,
                    yr_um: 2.0,
                    ..Default::default()
                });
            }
        }
        (truth, tele)
    }

    #[test]
    fn every_run_of_four_or_more_misses_is_an_outage_with_its_safe_state() {
        let (truth, tele) = trace(&[(10, 3), (50, 4), (120, 20)]);
        let o = outages(&truth, &tele);
        assert_eq!(o.len(), 2, "3 misses are not an outage: {o:?}");
        assert_eq!((o[0].from_seq, o[0].ticks), (50, 4));
        assert_eq!((o[1].from_seq, o[1].ticks), (120, 20));
        assert!((o[1].duration_ms - 0.5).abs() < 1e-12);
        assert!((o[1].at_s - 120.0 * 25e-6).abs() < 1e-15);
        assert_eq!(o[0].safe_state, SafeStateCode(SAFE_COAST));
        assert_eq!(
            (o[0].safe_from_seq, o[1].safe_from_seq),
            (Some(53), Some(123))
        );
        // 17 (and 1) coasting ticks of 0.01 µm on top of the 0.1 µm offset.
        assert!(
            (o[1].peak_abs_pes_um - 0.27).abs() < 1e-9,
            "{}",
            o[1].peak_abs_pes_um
        );
        assert!(
            (o[0].peak_abs_pes_um - 0.11).abs() < 1e-9,
            "{}",
            o[0].peak_abs_pes_um
        );
        let t = crate::report::LoopTiming::of_traces(&truth, &tele, &[]);
        assert_eq!((t.outages.len(), t.longest_miss_run), (2, 20));
        assert!(outages(&trace(&[]).0, &trace(&[]).1).is_empty());
        // A run at the very end counts too.
        let m = |v: &[u8]| outage_spans(v.iter().map(|&b| b == 1));
        assert_eq!(m(&[0, 1, 1, 1, 1]), [(1, 4)]);
        assert_eq!(m(&[1, 1, 1, 0, 1, 1, 1, 1, 0]), [(4, 4)]);
    }

    const T0_NS: u64 = 1_000_000_000;
    const TS_NS: u64 = 25_000;

    /// 400 ticks with real stamps: each wakes at its deadline, publishes 0.5 µs later and
    /// is answered 1.5 µs after that; over `servo_gap` (from, len) the servo sends
    /// nothing; over `plant_stall` (from, len) the plant wakes at once for all of them
    /// when the last is due, and misses them.
    fn stamped(
        servo_gap: (u64, u64),
        plant_stall: (u64, u64),
    ) -> (Vec<PlantTruth>, Vec<ServoTelemetry>) {
        let within = |(f, n): (u64, u64), k: u64| (f..f + n).contains(&k);
        let mut truth = Vec::new();
        let mut tele = Vec::new();
        for k in 0..400u64 {
            let deadline_ns = T0_NS + k * TS_NS;
            let wake_ns = if within(plant_stall, k) {
                T0_NS + (plant_stall.0 + plant_stall.1) * TS_NS + (k - plant_stall.0) * 100
            } else {
                deadline_ns
            };
            let published_ns = wake_ns + 500;
            let miss = within(servo_gap, k) || within(plant_stall, k);
            truth.push(PlantTruth {
                seq: k,
                t_s: k as f64 * 25e-6,
                deadline_ns,
                wake_ns,
                lateness_ns: (wake_ns - deadline_ns) as i64,
                published_ns,
                miss: u32::from(miss),
                ..Default::default()
            });
            if !miss {
                tele.push(ServoTelemetry {
                    seq: k,
                    sample_published_ns: published_ns,
                    sent_ns: published_ns + 1_500,
                    ..Default::default()
                });
            }
        }
        (truth, tele)
    }

    #[test]
    fn the_late_side_is_the_one_held_up_for_half_the_outage_or_more() {
        // The servo silent over ticks 100..160 (1.5 ms).
        let (truth, tele) = stamped((100, 60), (0, 0));
        let o = outages(&truth, &tele);
        assert_eq!(o.len(), 1);
        assert_eq!(
            (o[0].from_seq, o[0].ticks, o[0].late_side),
            (100, 60, LateSide::Servo)
        );
        // From sample 100's publication to the answer of sample 160.
        assert_eq!(o[0].servo_silent_us, Some(60.0 * 25.0 + 1.5));
        assert_eq!((o[0].plant_late_max_us, o[0].host), (0.0, None));

        // The plant held up over ticks 200..240 (1 ms), then catching up.
        let (truth, tele) = stamped((0, 0), (200, 40));
        let o = outages(&truth, &tele);
        assert_eq!((o[0].from_seq, o[0].late_side), (200, LateSide::Plant));
        assert_eq!(o[0].plant_late_max_us, 40.0 * 25.0);
        // The servo answered sample 240 within µs of the burst.
        let silent = o[0].servo_silent_us.unwrap();
        assert!(silent < 10.0, "{silent}");
    }

    /// Host samples every 5 ms from T0 over the 400 ticks (10 ms): the servo on its CPU
    /// all along but in the window [5 ms, 10 ms), where `run_delay_ms`, `lost_ms` and
    /// `voluntary` say where its time went instead.
    fn host(run_delay_ms: f64, lost_ms: f64, voluntary: u64) -> Vec<HostSample> {
        let ms = |v: f64| (v * 1e6) as u64;
        let at = |t_ms: f64, late: bool| HostSample {
            t_ns: T0_NS + ms(t_ms),
            steal_ns: 0,
            plant_on_cpu_ns: ms(t_ms + 100.0),
            servo_on_cpu_ns: ms(t_ms + 100.0) - if late { ms(run_delay_ms + lost_ms) } else { 0 },
            servo_run_delay_ns: if late { ms(run_delay_ms) } else { 0 },
            servo_voluntary: if late { voluntary } else { 0 },
            servo_involuntary: u64::from(late && run_delay_ms > 0.0),
            ..Default::default()
        };
        vec![
            at(0.0, false),
            at(4.0, false),
            at(10.5, true),
            at(15.0, true),
        ]
    }

    #[test]
    fn the_host_samples_around_an_outage_say_where_the_late_nodes_time_went() {
        // 1.5 ms of servo silence from 5 ms on (ticks 200..260), inside [4, 10.5] ms.
        let (truth, tele) = stamped((200, 60), (0, 0));
        let cause = |rd, lost, vol| {
            let o = explain_outages(&truth, &tele, &host(rd, lost, vol));
            assert_eq!(o.len(), 1);
            o[0].host.expect("sampled")
        };
        let h = cause(1.5, 0.0, 0);
        assert_eq!((h.node, h.cause), (NodeSide::Servo, OutageCause::Preempted));
        assert!((h.window_ms - 6.5).abs() < 1e-9 && (h.run_delay_ms - 1.5).abs() < 1e-9);
        assert_eq!(h.involuntary, 1);
        assert_eq!(cause(0.0, 1.5, 3).cause, OutageCause::Slept);
        // Not this kernel's doing: stolen, or less than half of it waiting.
        assert_eq!(cause(0.0, 1.5, 0).cause, OutageCause::NotScheduled);
        assert_eq!(cause(0.5, 1.0, 0).cause, OutageCause::NotScheduled);
        // Over the run: 1.5 ms waiting and 1.0 ms lost of the servo's 15 ms.
        let run = HostRun::of(&host(1.5, 1.0, 0)).unwrap();
        assert_eq!((run.samples, run.wall_ms), (4, 15.0));
        assert!((run.servo.lost_ms - 1.0).abs() < 1e-9, "{run:?}");
        assert!((run.servo.run_delay_ms - 1.5).abs() < 1e-9 && run.plant.lost_ms == 0.0);
        // No sample after the outage: not attributed.
        let few = &host(1.5, 0.0, 0)[..2];
        assert_eq!(explain_outages(&truth, &tele, few)[0].host, None);
    }
}
