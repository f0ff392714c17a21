//! The on-track (write-gate) flag of [`crate::WriteGateConfig`]: a run counter.

use crate::WriteGateConfig;

/// Counts the samples in a row whose |PES| was within the write window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct WriteGate {
    window_um: f64,
    need: u32,
    run: u32,
}

impl WriteGate {
    pub(crate) fn new(cfg: &WriteGateConfig) -> Self {
        Self {
            window_um: cfg.window_um(),
            need: cfg.on_track_samples,
            run: 0,
        }
    }

    /// One sample: `pes_um` = y_meas − yr, `trusted` = the measurement was accepted and
    /// the drive applied the servo's commands. Returns whether writes are allowed at it:
    /// this sample and the `need − 1` before it were all trusted and inside the window.
    #[inline]
    pub(crate) fn update(&mut self, pes_um: f64, trusted: bool) -> bool {
        // `<=` is false for NaN, so an untrusted value can never open the gate.
        if trusted && pes_um.abs() <= self.window_um {
            self.run = self.run.saturating_add(1);
        } else {
            self.run = 0;
        }
        self.run >= self.need
    }

    /// A sample that says nothing about the head (refused): writes inhibited, the run
    /// starts again.
    #[inline]
    pub(crate) fn break_run(&mut self) {
        self.run = 0;
    }
}
