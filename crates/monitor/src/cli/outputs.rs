//! What `monitor record` sends out while it records, besides the run directory: the MCAP
//! file (`--mcap`, `src/cli/mcap_log.rs`), the live stream to PlotJuggler
//! (`--plotjuggler`, `src/cli/udp.rs`) and the view service for another desk
//! (`--view-service`, `loop_ipc::ViewPublisher`). The last two, and MCAP's `/view`
//! channel, carry the one decimated view ([`crate::view`], `--view-every`).
//!
//! In the receive loop an output only copies each message into a preallocated tape
//! (MCAP's full-rate channels); everything else happens after the drain, from the tape
//! and from the rows the recorder joined, so the drain takes as long as without outputs.
//! A monitor that takes turns with the plant (`--yield-every`, real time) yields after
//! every frame, datagram and view frame it sends.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;

use loop_ipc::services::RECORDER_BUFFER;
use loop_ipc::ViewPublisher;
use node_runtime::clock::monotonic_ns;
use wire::{
    Command, Instance, PlantTruth, PositionSample, SeekRequest, ServoTelemetry, Topic, ViewFrame,
    ViewSample, VIEW_FRAME_SAMPLES,
};

use super::mcap_log::{McapLog, Tape, MCAP_FILE};
use super::udp::UdpStream;
use super::CliError;
use crate::recorder::{Recorder, Recording};
use crate::report::{McapOutput, MonitorOutputs, PlotJugglerOutput, ViewServiceOutput};
use crate::view::ViewCursor;

/// The outputs asked for.
#[derive(Debug, Clone)]
pub(super) struct OutputConfig {
    /// The MCAP file, if any, and its chunks' compression.
    pub mcap: Option<(PathBuf, Option<mcap::Compression>)>,
    /// PlotJuggler's UDP server, if any.
    pub plotjuggler: Option<SocketAddr>,
    /// The view's decimation.
    pub view_every: u64,
}

/// The open outputs of one recording.
pub(super) struct Outputs {
    tape: Option<Tape>,
    mcap: Option<McapLog>,
    udp: Option<(UdpStream, SocketAddr)>,
    view_pub: Option<ViewPublisher>,
    frame: ViewFrame,
    frames_published: u64,
    cursor: ViewCursor,
    scratch: Vec<ViewSample>,
    view_samples: u64,
    service: String,
}

impl Outputs {
    /// Opens what `cfg` asks for, with the view's publisher of `inst` if it is to be
    /// published.
    pub(super) fn open(
        cfg: &OutputConfig,
        view_pub: Option<ViewPublisher>,
        inst: &Instance,
    ) -> Result<Self, CliError> {
        let mcap = match &cfg.mcap {
            Some((path, compression)) => Some(
                McapLog::create(path, *compression).map_err(|e| CliError::Other(e.to_string()))?,
            ),
            None => None,
        };
        let udp = match cfg.plotjuggler {
            Some(addr) => Some((
                UdpStream::open(addr).map_err(|e| {
                    CliError::Other(format!(
                        "--plotjuggler {addr}: cannot open a UDP socket: {e}"
                    ))
                })?,
                addr,
            )),
            None => None,
        };
        Ok(Self {
            // A drain takes at most twice the buffer of a topic (`Drain`'s cap).
            tape: mcap.is_some().then(|| Tape::new(2 * RECORDER_BUFFER)),
            mcap,
            udp,
            view_pub,
            frame: ViewFrame {
                every: cfg.view_every as u32,
                ..ViewFrame::default()
            },
            frames_published: 0,
            cursor: ViewCursor::new(cfg.view_every),
            scratch: Vec::with_capacity(2 * RECORDER_BUFFER),
            view_samples: 0,
            service: inst.service_name(Topic::View),
        })
    }

    /// Whether anything reads the view (the cursor's work is skipped otherwise).
    fn wants_view(&self) -> bool {
        self.mcap.is_some() || self.udp.is_some() || self.view_pub.is_some()
    }

    /// The receive loop's part: a copy onto the tape.
    #[inline]
    pub(super) fn on_sample(&mut self, m: &PositionSample) {
        if let Some(t) = &mut self.tape {
            super::mcap_log::tape(&mut t.sample, m);
        }
    }

    /// See [`Outputs::on_sample`].
    #[inline]
    pub(super) fn on_command(&mut self, m: &Command) {
        if let Some(t) = &mut self.tape {
            super::mcap_log::tape(&mut t.command, m);
        }
    }

    /// See [`Outputs::on_sample`].
    #[inline]
    pub(super) fn on_telemetry(&mut self, m: &ServoTelemetry) {
        if let Some(t) = &mut self.tape {
            super::mcap_log::tape(&mut t.telemetry, m);
        }
    }

    /// See [`Outputs::on_sample`].
    #[inline]
    pub(super) fn on_truth(&mut self, m: &PlantTruth) {
        if let Some(t) = &mut self.tape {
            super::mcap_log::tape(&mut t.truth, m);
        }
    }

    /// Seek requests reach MCAP from the recorder's list ([`Recorder::seeks`]).
    #[inline]
    pub(super) fn on_seek(&mut self, _: &SeekRequest) {}

    /// After a drain (`polite`: yield after every piece sent): the tape's complete
    /// frames and the new seeks to MCAP, the new view samples to every output.
    pub(super) fn after_drain(&mut self, rec: &Recorder, polite: bool) -> Result<(), CliError> {
        if !self.wants_view() {
            return Ok(());
        }
        let period_ns = period_ns(rec.ts_s());
        self.scratch.clear();
        self.cursor.take(rec.rows(), &mut self.scratch);
        self.send(period_ns, polite, false, |m| {
            m.write_seeks(rec.seeks(), period_ns)
        })
    }

    /// The end: what is left of the tape and the view (from the finished `recording`),
    /// the last partial view frame, and the MCAP file closed with its `run` metadata.
    pub(super) fn finish(
        mut self,
        recording: &Recording,
        meta: BTreeMap<String, String>,
    ) -> Result<Option<MonitorOutputs>, CliError> {
        if !self.wants_view() {
            return Ok(None);
        }
        let period_ns = period_ns(recording.ts_s);
        self.scratch.clear();
        self.cursor.take(&recording.rows, &mut self.scratch);
        self.send(period_ns, false, true, |m| {
            m.write_seeks(&recording.seeks, period_ns)
        })?;
        if self.frame.count > 0 {
            self.publish_frame()?;
        }
        let loop_s = recording.counts.ticks as f64 * recording.ts_s;
        let mcap = match self.mcap.take() {
            Some(m) => {
                let messages = m.messages;
                let bytes = m.finish(meta).map_err(|e| CliError::Other(e.to_string()))?;
                Some(McapOutput {
                    file: MCAP_FILE.to_string(),
                    bytes,
                    messages,
                    bytes_per_loop_s: (loop_s > 0.0).then(|| bytes as f64 / loop_s),
                })
            }
            None => None,
        };
        let plotjuggler = self.udp.as_ref().map(|(u, addr)| PlotJugglerOutput {
            addr: addr.to_string(),
            samples: u.stats.samples,
            datagrams: u.stats.datagrams,
            bytes: u.stats.bytes,
            send_errors: u.stats.send_errors,
        });
        let view_service = self.view_pub.as_ref().map(|_| ViewServiceOutput {
            service: self.service.clone(),
            frames: self.frames_published,
        });
        Ok(Some(MonitorOutputs {
            view_every: self.cursor.every(),
            view_samples: self.view_samples,
            mcap,
            plotjuggler,
            view_service,
        }))
    }

    /// Sends the view samples in `self.scratch` and the tape's frames (all of them with
    /// `all`); `seeks` writes the seek requests to MCAP.
    fn send(
        &mut self,
        period_ns: u64,
        polite: bool,
        all: bool,
        seeks: impl FnOnce(&mut McapLog) -> Result<(), super::mcap_log::McapError>,
    ) -> Result<(), CliError> {
        let mut pause = || {
            if polite {
                std::thread::yield_now();
            }
        };
        let other = |e: super::mcap_log::McapError| CliError::Other(e.to_string());
        self.view_samples += self.scratch.len() as u64;
        if let Some(m) = &mut self.mcap {
            if let Some(t) = &mut self.tape {
                m.write_tape(t, period_ns, all, &mut pause).map_err(other)?;
            }
            seeks(m).map_err(other)?;
            m.write_view(&self.scratch, period_ns).map_err(other)?;
            pause();
        }
        if let Some((u, _)) = &mut self.udp {
            u.send(&self.scratch, &mut pause);
        }
        if self.view_pub.is_some() {
            for i in 0..self.scratch.len() {
                let n = self.frame.count as usize;
                self.frame.samples[n] = self.scratch[i];
                self.frame.count += 1;
                if self.frame.count as usize == VIEW_FRAME_SAMPLES {
                    self.publish_frame()?;
                    pause();
                }
            }
        }
        Ok(())
    }

    fn publish_frame(&mut self) -> Result<(), CliError> {
        let p = self.view_pub.as_ref().expect("a view publisher");
        self.frame.frame_seq = self.frames_published;
        self.frame.published_ns = monotonic_ns();
        p.publish(&self.frame)
            .map_err(|e| CliError::Other(e.to_string()))?;
        self.frames_published += 1;
        self.frame.count = 0;
        Ok(())
    }
}

/// The period in ns of `ts_s`.
fn period_ns(ts_s: f64) -> u64 {
    (ts_s * 1e9).round() as u64
}
