//! `monitor record`'s drain loop: when it wakes ([`Drain::wait`]), one drain of every
//! subscriber ([`Drain::turn`]), and when the recording ends ([`EndWatch`]). The monitor
//! must never slow the loop: nothing here waits on a message or on a publisher.
//!
//! # How it wakes
//!
//! On a 2-core machine where the plant and the servo each spin on a core, every
//! wake-up of a third process preempts one of them. The monitor therefore never waits on
//! a message: it sleeps (`clock_nanosleep`, absolute) for `--drain-interval-ms`, then
//! drains every subscriber in one go and sleeps again. Each subscriber holds
//! [`RECORDER_BUFFER`] (4096) messages, about 100 ms at 40 kHz; the interval may be at
//! most half of that, so that a monitor delayed by the scheduler for as long again still
//! loses nothing. The default, 10 ms (400 ticks, a tenth of the buffer), makes 100
//! wake-ups a second and leaves 90 ms of slack. It is short for another reason: every
//! message the monitor drops returns a chunk to its publisher, and iceoryx2 reclaims
//! all returned chunks in that publisher's next loan or send. After a 20 ms drain
//! (800 per topic) the servo's next command took 12 µs instead of 0.3 µs to send, more
//! than Td, and missed; after a 10 ms drain the reclaim is about 6 µs, inside Td. Shorter
//! is not better: at 5 ms the reclaims touch twice as many ticks and the round-trip p99
//! rose 1.6× (`launch bench`); 10 ms kept both it and the misses within 1.05×.
//!
//! A drain that finds a buffer more than a quarter full (a monitor held up by the
//! scheduler) brings the next wake-up forward in proportion, down to 0.5 ms, so that the
//! buffers do not fill; at 40 kHz with the default interval a drain takes 400 of each.
//!
//! In a lockstep run (the samples say so) there is no deadline to protect and the loop
//! runs many times faster than 40 kHz, faster than any sleep could follow: the monitor
//! drains without sleeping, and yields the CPU (`sched_yield`) after a drain that found
//! nothing. It then takes its share of the CPU from the nodes, which slows the
//! simulation but changes nothing in it.

use loop_ipc::services::{port_error, RECORDER_BUFFER};
use loop_ipc::RecorderPorts;
use node_runtime::clock::{monotonic_ns, sleep_until_ns};
use wire::{Instance, Topic};

use super::outputs::Outputs;
use super::CliError;
use crate::recorder::Recorder;

/// How long the truth and telemetry of the plant's last tick may take after its sample,
/// ns.
const LAST_GRACE_NS: u64 = 200_000_000;

/// The shortest sleep between two drains when the buffers fill fast, ns.
const MIN_WAKE_NS: u64 = 500_000;

/// Receives everything waiting on `$sub` (at most `$cap` messages) into `$rec.$on` and
/// `$out.$on`, giving the CPU up after every `$yield_every` messages (0: never).
macro_rules! drain {
    ($sub:expr, $rec:expr, $out:expr, $on:ident, $cap:expr, $topic:expr, $inst:expr, $yield_every:expr) => {{
        let mut n = 0_u64;
        while n < $cap {
            match $sub.receive() {
                Ok(Some(sample)) => {
                    $rec.$on(&*sample);
                    $out.$on(&*sample);
                    n += 1;
                    if $yield_every != 0 && n % $yield_every == 0 {
                        std::thread::yield_now();
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    return Err(CliError::Other(
                        port_error($inst, $topic, "subscriber", e).to_string(),
                    ))
                }
            }
        }
        n
    }};
}

/// What the drains cost, for the summary's `monitor` section.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct DrainStats {
    /// Wake-ups (one drain each).
    pub wakeups: u64,
    /// Wake-ups brought forward by a buffer found more than a quarter full.
    pub short_wakes: u64,
    /// The most messages one drain received, all topics together.
    pub max_batch: u64,
    /// The longest drain, ns.
    pub max_drain_ns: u64,
}

/// The drain loop's pacing and its subscribers: sleep to the next wake-up, drain every
/// subscriber, and again.
pub(super) struct Drain<'a> {
    ports: &'a RecorderPorts,
    inst: &'a Instance,
    /// `--drain-interval-ms`, ns.
    interval_ns: u64,
    /// `--yield-every` (real time only).
    yield_every: u64,
    /// The most messages one drain takes of a topic.
    cap: u64,
    /// The next wake-up, monotonic ns.
    next_wake: u64,
    /// Messages the last drain received.
    last_n: u64,
    stats: DrainStats,
}

impl<'a> Drain<'a> {
    /// The drain of `ports`, waking every `drain_interval_ms` from now.
    pub(super) fn new(
        ports: &'a RecorderPorts,
        inst: &'a Instance,
        drain_interval_ms: u64,
        yield_every: u64,
    ) -> Self {
        let interval_ns = drain_interval_ms * 1_000_000;
        Self {
            ports,
            inst,
            interval_ns,
            yield_every,
            // Twice the buffer per topic and wake: more than arrives in a drain
            // interval, and a bound on the trace rows a batch can add (reserved by
            // end_batch).
            cap: 2 * RECORDER_BUFFER as u64,
            next_wake: monotonic_ns() + interval_ns,
            last_n: 0,
            stats: DrainStats::default(),
        }
    }

    /// What the drains so far cost.
    pub(super) fn stats(&self) -> DrainStats {
        self.stats
    }

    /// Sleeps until the next drain is due (lockstep: yields only after a drain that found
    /// nothing; no sample yet: 0.5 ms) and sets the one after it; returns the time of
    /// waking, monotonic ns.
    pub(super) fn wait(&mut self, rec: &Recorder) -> u64 {
        if rec.lockstep() == Some(true) && !rec.saw_last_sample() {
            // Lockstep: no deadline to protect, and the loop runs many times faster than
            // 40 kHz; drain without sleeping, giving way to the nodes only when the last
            // drain found nothing.
            if self.last_n == 0 {
                std::thread::yield_now();
            }
            self.next_wake = monotonic_ns();
        } else if rec.counts().sample.received == 0 {
            // No sample yet: no loop to disturb, and the first ones may be a lockstep
            // run's, thousands a millisecond. Look often.
            sleep_until_ns(monotonic_ns() + MIN_WAKE_NS);
            self.next_wake = monotonic_ns();
        } else {
            sleep_until_ns(self.next_wake);
        }
        let now = monotonic_ns();
        self.next_wake += self.interval_ns;
        if self.next_wake <= now {
            // Late by more than an interval (suspended, starved): resume the grid from now.
            self.next_wake = now + self.interval_ns;
        }
        self.stats.wakeups += 1;
        now
    }

    /// One drain: receives everything waiting on every subscriber into `rec` and `out`
    /// (seek requests first), brings the next wake-up forward when a buffer was more
    /// than a quarter full, ends the batch and lets `out` send what it has; returns the
    /// messages received.
    pub(super) fn turn(&mut self, rec: &mut Recorder, out: &mut Outputs) -> Result<u64, CliError> {
        let (ports, inst, cap) = (self.ports, self.inst, self.cap);
        let t0 = monotonic_ns();
        // Known to be real time (the samples say): yield; lockstep, or not known yet: not.
        let y = if rec.lockstep() == Some(false) {
            self.yield_every
        } else {
            0
        };
        let mut n = drain!(
            ports.reference,
            rec,
            out,
            on_seek,
            cap,
            Topic::Reference,
            inst,
            y
        );
        let per_topic = [
            drain!(
                ports.sample,
                rec,
                out,
                on_sample,
                cap,
                Topic::Sample,
                inst,
                y
            ),
            drain!(
                ports.telemetry,
                rec,
                out,
                on_telemetry,
                cap,
                Topic::Telemetry,
                inst,
                y
            ),
            drain!(ports.truth, rec, out, on_truth, cap, Topic::Truth, inst, y),
            drain!(
                ports.command,
                rec,
                out,
                on_command,
                cap,
                Topic::Command,
                inst,
                y
            ),
        ];
        n += per_topic.iter().sum::<u64>();
        self.last_n = n;
        // A buffer found more than a quarter full (a lockstep run, much faster than real
        // time, or a monitor that was held up): wake again sooner, in proportion, so
        // that it never fills; at 40 kHz with 10 ms a drain takes 400.
        let fullest = per_topic.into_iter().max().unwrap_or(0);
        let quarter = RECORDER_BUFFER as u64 / 4;
        if fullest > quarter {
            let soon = (self.interval_ns as u128 * quarter as u128 / fullest as u128) as u64;
            self.next_wake = self.next_wake.min(monotonic_ns() + soon.max(MIN_WAKE_NS));
            self.stats.short_wakes += 1;
        }
        self.stats.max_drain_ns = self.stats.max_drain_ns.max(monotonic_ns() - t0);
        self.stats.max_batch = self.stats.max_batch.max(n);
        rec.end_batch();
        // The outputs' work, after the receive loop (from the tape and the joined rows).
        out.after_drain(rec, y != 0)?;
        Ok(n)
    }
}

/// When the recording ends: SIGINT/SIGTERM, the plant's last sample (with its truth and
/// telemetry, or 200 ms after it), the plant's sample publisher gone, or no plant within
/// `--peer-timeout-s` (an error).
pub(super) struct EndWatch<'a> {
    inst: &'a Instance,
    /// When the recording started, monotonic ns.
    started_ns: u64,
    peer_timeout_s: f64,
    /// A plant published, or we received one of its samples.
    plant_seen: bool,
    /// The first wake-up after the last sample, monotonic ns.
    last_seen_at: Option<u64>,
}

impl<'a> EndWatch<'a> {
    /// The watch of a recording of `inst` started at `started_ns`.
    pub(super) fn new(inst: &'a Instance, started_ns: u64, peer_timeout_s: f64) -> Self {
        Self {
            inst,
            started_ns,
            peer_timeout_s,
            plant_seen: false,
            last_seen_at: None,
        }
    }

    /// After a drain that received `n` messages at `now` (`publishers`: the sample
    /// service's; `stopped`: SIGINT/SIGTERM came): why the recording ends, if it does.
    pub(super) fn check(
        &mut self,
        rec: &Recorder,
        publishers: usize,
        n: u64,
        now: u64,
        stopped: bool,
    ) -> Result<Option<&'static str>, CliError> {
        if publishers > 0 || rec.counts().sample.received > 0 {
            self.plant_seen = true;
        }
        if stopped {
            return Ok(Some("SIGINT/SIGTERM"));
        }
        if rec.saw_last_sample() {
            let c = rec.counts();
            let last = c.sample.last_seq;
            let truth_done = c.truth.last_seq >= last;
            let telemetry_done = c.telemetry.last_seq >= last || c.telemetry.received == 0;
            let since = *self.last_seen_at.get_or_insert(now);
            // The truth and telemetry of the last tick come just after its sample; give
            // them 200 ms at most.
            if (truth_done && telemetry_done && n == 0) || now - since > LAST_GRACE_NS {
                return Ok(Some("the plant sent its last sample"));
            }
        } else if self.plant_seen && publishers == 0 && n == 0 {
            return Ok(Some("the plant's sample publisher is gone"));
        }
        if !self.plant_seen && (now - self.started_ns) as f64 * 1e-9 > self.peer_timeout_s {
            return Err(CliError::NoPeer(format!(
                "no plant published samples on {} within --peer-timeout-s {} s",
                self.inst.service_name(Topic::Sample),
                self.peer_timeout_s
            )));
        }
        Ok(None)
    }
}
