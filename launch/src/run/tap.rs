//! The telemetry of an external servo, for the report: servo-node writes its own trace
//! (`telemetry.csv`), a servo of another language only publishes `ServoTelemetry`, so the
//! launcher records it, on a thread of its own with a node of its own, and writes the
//! same file after the run. The report then reads the same two traces for every servo.
//!
//! The tap is an observer (its node's role is [`TAP_ROLE`], never a loop role: it makes no
//! instance busy), subscribed with the recorder's buffer ([`wire::names::RECORDER_BUFFER`],
//! about 100 ms at 40 kHz) before the plant starts, and drained every
//! [`DRAIN_REALTIME`] in real time (out of the loop's way, as the launcher itself:
//! SCHED_BATCH on the monitor's CPU) or [`DRAIN_LOCKSTEP`] in lockstep (faster than
//! real time). A drain that finds the buffer full may have lost the oldest messages
//! (safe overflow never stalls the servo): the tap says so.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;

use loop_ipc::services::create_node;
use loop_ipc::Tap;
use wire::names::RECORDER_BUFFER;
use wire::{Instance, ServoTelemetry};

use super::RunError;
use crate::scenario::Scenario;

/// The node role of the launcher's telemetry tap (`launch-tap.{instance}`).
pub const TAP_ROLE: &str = "launch-tap";
/// How often the tap drains in real time.
pub const DRAIN_REALTIME: Duration = Duration::from_millis(5);
/// How often the tap drains in lockstep.
pub const DRAIN_LOCKSTEP: Duration = Duration::from_millis(1);

/// Rows reserved before the run at most (the vector grows past them).
const PREALLOCATED_ROWS: usize = 1 << 20;

/// What the tap recorded.
#[derive(Debug, Default)]
pub(super) struct Recorded {
    /// Every telemetry message received, in order.
    pub rows: Vec<ServoTelemetry>,
    /// Drains that found the buffer full (messages may have been lost before them).
    pub full_drains: u64,
}

/// The running tap: stopped and joined by [`TelemetryTap::finish`], or on drop.
pub(super) struct TelemetryTap {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<Result<Recorded, String>>>,
}

impl TelemetryTap {
    /// Starts the tap of `s`'s instance and returns once its subscriber exists (so that
    /// every telemetry of a plant started after this reaches it).
    pub(super) fn start(s: &Scenario) -> Result<Self, RunError> {
        let instance: Instance = s.instance.clone();
        let realtime = s.file.clock == node_runtime::ClockMode::Realtime;
        let capacity = usize::try_from(s.file.samples).unwrap_or(usize::MAX);
        let placement = s.clone();
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
        let stop_flag = Arc::clone(&stop);
        let handle = std::thread::Builder::new()
            .name("telemetry-tap".into())
            .spawn(move || {
                let setup = || -> Result<_, String> {
                    let node = create_node(TAP_ROLE, &instance).map_err(|e| e.to_string())?;
                    let tap = Tap::<ServoTelemetry>::open(&node, &instance, RECORDER_BUFFER)
                        .map_err(|e| e.to_string())?;
                    Ok((node, tap))
                };
                let (node, tap) = match setup() {
                    Ok(p) => p,
                    Err(e) => {
                        let _ = ready_tx.send(Err(e.clone()));
                        return Err(e);
                    }
                };
                let _ = ready_tx.send(Ok(()));
                if realtime {
                    // Out of the loop's way, as the launcher's own thread.
                    let _ = super::host::step_aside(&placement);
                }
                let every = if realtime {
                    DRAIN_REALTIME
                } else {
                    DRAIN_LOCKSTEP
                };
                let rec = drain_until(&tap, &stop_flag, every, capacity);
                drop(tap);
                drop(node);
                rec
            })
            .map_err(|e| RunError::Setup(format!("cannot start the telemetry tap: {e}")))?;
        let tap = TelemetryTap {
            stop,
            handle: Some(handle),
        };
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(tap),
            Ok(Err(e)) => Err(RunError::Setup(format!(
                "the launcher's telemetry tap of the external servo: {e}"
            ))),
            Err(_) => Err(RunError::Setup(
                "the launcher's telemetry tap ended before it subscribed".into(),
            )),
        }
    }

    /// Stops the tap after a last drain; what it recorded.
    pub(super) fn finish(mut self) -> Result<Recorded, String> {
        self.stop.store(true, Ordering::Relaxed);
        match self.handle.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err("the telemetry tap panicked".into()),
            None => Ok(Recorded::default()),
        }
    }
}

impl Drop for TelemetryTap {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// Drains `tap` every `every` until `stop`, then once more.
fn drain_until(
    tap: &Tap<ServoTelemetry>,
    stop: &AtomicBool,
    every: Duration,
    capacity: usize,
) -> Result<Recorded, String> {
    let mut rec = Recorded {
        rows: Vec::with_capacity(capacity.min(PREALLOCATED_ROWS)),
        full_drains: 0,
    };
    loop {
        let last = stop.load(Ordering::Relaxed);
        let mut n = 0usize;
        loop {
            match tap.receive() {
                Ok(Some(m)) => {
                    rec.rows.push(*m);
                    n += 1;
                }
                Ok(None) => break,
                Err(e) => return Err(format!("receiving the servo's telemetry: {e:?}")),
            }
        }
        if n >= RECORDER_BUFFER {
            rec.full_drains += 1;
        }
        if last {
            return Ok(rec);
        }
        std::thread::sleep(every);
    }
}
