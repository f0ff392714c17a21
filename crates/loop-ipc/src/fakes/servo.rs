//! A fake servo: the servo's ports ([`ServoPorts`]) on a thread of the test, for tests
//! of the plant that must not depend on the controller.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use node_runtime::clock::monotonic_ns;
use wire::{Command, Instance, PositionSample, FLAG_LAST};

use crate::services::create_node;
use crate::servo::ServoPorts;

/// What the fake servo does with one sample.
pub enum Answer {
    /// Send command `seq` with these voltages.
    Send(f64, f64),
    /// Send nothing.
    Skip,
    /// Drop every port and the node now, without answering.
    Vanish,
}

/// What the fake servo saw and sent.
#[derive(Default)]
pub struct ServoLog {
    /// Every sample received.
    pub samples: Vec<PositionSample>,
    /// Every command sent.
    pub sent: Vec<Command>,
}

/// A servo on a thread of the test: its own iceoryx2 node, answering each sample with
/// what the test's law says (or not at all), and logging what it saw and sent.
pub struct FakeServo {
    stop: Arc<AtomicBool>,
    /// Samples answered so far.
    pub answered: Arc<AtomicU64>,
    handle: Option<JoinHandle<ServoLog>>,
}

impl FakeServo {
    /// Starts the servo thread; returns once its command publisher exists.
    pub fn start(
        inst: &Instance,
        mut law: impl FnMut(&PositionSample) -> Answer + Send + 'static,
    ) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let answered = Arc::new(AtomicU64::new(0));
        let ready = Arc::new(AtomicBool::new(false));
        let (inst, stop2, answered2, ready2) =
            (inst.clone(), stop.clone(), answered.clone(), ready.clone());
        let handle = std::thread::spawn(move || {
            let mut log = ServoLog::default();
            let node = create_node("fakeservo", &inst).unwrap();
            let mut ports = ServoPorts::open(node, &inst, false).unwrap();
            ports.become_ready().unwrap();
            ready2.store(true, Ordering::Release);
            while !stop2.load(Ordering::Relaxed) {
                let Some(s) = ports.receive_sample().unwrap() else {
                    std::hint::spin_loop();
                    continue;
                };
                let received_ns = monotonic_ns();
                log.samples.push(s);
                match law(&s) {
                    Answer::Send(u_vcm_v, u_pzt_v) => {
                        let c = Command {
                            seq: s.seq,
                            u_vcm_v,
                            u_pzt_v,
                            received_ns,
                            sent_ns: monotonic_ns(),
                            skipped_total: 0,
                            ..Default::default()
                        };
                        ports.send_command(c).unwrap();
                        log.sent.push(c);
                        answered2.fetch_add(1, Ordering::Relaxed);
                    }
                    Answer::Skip => {}
                    Answer::Vanish => break,
                }
                if s.flags & FLAG_LAST != 0 {
                    break;
                }
            }
            drop(ports);
            log
        });
        let t = Instant::now();
        while !ready.load(Ordering::Acquire) {
            assert!(
                t.elapsed() < Duration::from_secs(10),
                "fake servo never got ready"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
        Self {
            stop,
            answered,
            handle: Some(handle),
        }
    }

    /// Waits for the servo thread to end on its own (FLAG_LAST or Vanish).
    pub fn join(mut self) -> ServoLog {
        let h = self.handle.take().unwrap();
        let t = Instant::now();
        while !h.is_finished() {
            if t.elapsed() > Duration::from_secs(10) {
                self.stop.store(true, Ordering::Relaxed);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        h.join().unwrap()
    }

    /// Stops the servo thread and waits for it.
    pub fn stop(mut self) -> ServoLog {
        self.stop.store(true, Ordering::Relaxed);
        self.handle.take().unwrap().join().unwrap()
    }
}

impl Drop for FakeServo {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
