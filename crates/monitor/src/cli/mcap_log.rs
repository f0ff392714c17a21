//! `monitor record --mcap`: the run as an MCAP file (`run.mcap` in the run directory),
//! the robotics log that PlotJuggler, Foxglove, Rerun and Python's `mcap` read.
//!
//! # Channels
//!
//! | topic | message encoding | schema (encoding) | one message is |
//! |---|---|---|---|
//! | `/loop/sample`, `/loop/command`, `/loop/telemetry`, `/loop/truth` | `hdd-packed-le` | the wire type name (`hdd-packed-le-layout`: JSON) | a frame: up to [`FRAME_SAMPLES`] messages of the topic, every one the monitor received |
//! | `/loop/reference` | `json` | `hdd-dual-stage/SeekRecord` (`jsonschema`) | a seek request as the monitor saw it (`seeks.csv`'s row) |
//! | `/view` | `json` | `hdd-dual-stage/ViewSample` (`jsonschema`) | one sample of the decimated view ([`crate::view`]) |
//!
//! A frame holds the messages of ticks `40·f … 40·f + 39` that arrived, in arrival order,
//! packed as [`wire::packed`] says (little-endian, the message's fields in layout order,
//! no padding, no header): its length is a multiple of the record size, and each record
//! carries its own `seq`. The schema is the record layout as JSON (names, NumPy dtypes,
//! offsets), from which `numpy.frombuffer` reads a frame. Every message's `log_time` and
//! `publish_time` are the simulated time of its (first) tick, k·Ts in ns from tick 0, so
//! a lockstep run and a real-time run of the same scenario share one time axis; the wall
//! clock of the start is in the `run` metadata record.
//!
//! # What it costs
//!
//! Writing is done between drains, never in the receive loop (which only copies each
//! message into a preallocated tape), in chunks of [`CHUNK_BYTES`]; a monitor that takes
//! turns with the plant (`--yield-every`) yields after every frame too.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};
use wire::packed::{layout_json, PackedRecord};
use wire::{Command, Message, PlantTruth, PositionSample, ServoTelemetry, ViewSample};

use crate::trace::SeekRecord;
use crate::view::{view_json_schema, write_sample_json};

/// Messages of a topic in one frame: 1 ms at 40 kHz.
pub const FRAME_SAMPLES: u64 = 40;

/// The uncompressed size of a chunk, bytes.
pub const CHUNK_BYTES: u64 = 256 * 1024;

/// The message encoding of the frames.
pub const PACKED_ENCODING: &str = "hdd-packed-le";
/// The schema encoding of the frames' layouts.
pub const LAYOUT_ENCODING: &str = "hdd-packed-le-layout";

/// The file's name in the run directory.
pub const MCAP_FILE: &str = "run.mcap";

/// The messages received since the last write, one preallocated tape per topic, filled
/// in the receive loop (a copy, no allocation: each holds what a drain can take).
pub(super) struct Tape {
    pub sample: Vec<PositionSample>,
    pub command: Vec<Command>,
    pub telemetry: Vec<ServoTelemetry>,
    pub truth: Vec<PlantTruth>,
}

impl Tape {
    /// Tapes for drains of at most `per_drain` messages per topic.
    pub(super) fn new(per_drain: usize) -> Self {
        let n = per_drain + FRAME_SAMPLES as usize;
        Self {
            sample: Vec::with_capacity(n),
            command: Vec::with_capacity(n),
            telemetry: Vec::with_capacity(n),
            truth: Vec::with_capacity(n),
        }
    }
}

/// Appends `m` if the tape has room (it always has: the drain takes at most what it was
/// sized for).
#[inline]
pub(super) fn tape<T: Copy>(v: &mut Vec<T>, m: &T) {
    if v.len() < v.capacity() {
        v.push(*m);
    }
}

/// Why the MCAP file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {reason}")]
pub(super) struct McapError {
    path: PathBuf,
    reason: String,
}

/// One channel of frames.
struct FrameChannel {
    id: u16,
    scratch: Vec<u8>,
}

/// The open MCAP file.
pub(super) struct McapLog {
    path: PathBuf,
    w: Writer<BufWriter<File>>,
    sample: FrameChannel,
    command: FrameChannel,
    telemetry: FrameChannel,
    truth: FrameChannel,
    reference: u16,
    view: u16,
    view_seq: u32,
    seeks_written: usize,
    json: Vec<u8>,
    /// Messages written.
    pub messages: u64,
}

impl McapLog {
    /// Creates `path` with every schema and channel.
    pub(super) fn create(
        path: &Path,
        compression: Option<mcap::Compression>,
    ) -> Result<Self, McapError> {
        let err = |e: &dyn std::fmt::Display| McapError {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let file = File::create(path).map_err(|e| err(&e))?;
        let opts = WriteOptions::new()
            .compression(compression)
            .chunk_size(Some(CHUNK_BYTES))
            .library(concat!(
                "hdd-dual-stage monitor ",
                env!("CARGO_PKG_VERSION")
            ));
        let mut w = opts
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|e| err(&e))?;
        let none = BTreeMap::new();
        let frames = |w: &mut Writer<_>, topic: &str, name: &str, layout: String| {
            let schema = w
                .add_schema(name, LAYOUT_ENCODING, layout.as_bytes())
                .map_err(|e| err(&e))?;
            let mut meta = BTreeMap::new();
            meta.insert("frame_samples".to_string(), FRAME_SAMPLES.to_string());
            let id = w
                .add_channel(schema, topic, PACKED_ENCODING, &meta)
                .map_err(|e| err(&e))?;
            Ok::<_, McapError>(FrameChannel {
                id,
                scratch: Vec::with_capacity(FRAME_SAMPLES as usize * 256),
            })
        };
        let sample = frames(
            &mut w,
            "/loop/sample",
            PositionSample::TYPE_NAME,
            layout_json::<PositionSample>(PositionSample::TYPE_NAME),
        )?;
        let command = frames(
            &mut w,
            "/loop/command",
            Command::TYPE_NAME,
            layout_json::<Command>(Command::TYPE_NAME),
        )?;
        let telemetry = frames(
            &mut w,
            "/loop/telemetry",
            ServoTelemetry::TYPE_NAME,
            layout_json::<ServoTelemetry>(ServoTelemetry::TYPE_NAME),
        )?;
        let truth = frames(
            &mut w,
            "/loop/truth",
            PlantTruth::TYPE_NAME,
            layout_json::<PlantTruth>(PlantTruth::TYPE_NAME),
        )?;
        let seek_schema = w
            .add_schema(
                "hdd-dual-stage/SeekRecord",
                "jsonschema",
                SEEK_SCHEMA.as_bytes(),
            )
            .map_err(|e| err(&e))?;
        let reference = w
            .add_channel(seek_schema, "/loop/reference", "json", &none)
            .map_err(|e| err(&e))?;
        let view_schema = w
            .add_schema(
                "hdd-dual-stage/ViewSample",
                "jsonschema",
                view_json_schema().as_bytes(),
            )
            .map_err(|e| err(&e))?;
        let view = w
            .add_channel(view_schema, "/view", "json", &none)
            .map_err(|e| err(&e))?;
        Ok(Self {
            path: path.to_path_buf(),
            w,
            sample,
            command,
            telemetry,
            truth,
            reference,
            view,
            view_seq: 0,
            seeks_written: 0,
            json: Vec::with_capacity(1024),
            messages: 0,
        })
    }

    fn err(&self, e: impl std::fmt::Display) -> McapError {
        McapError {
            path: self.path.clone(),
            reason: e.to_string(),
        }
    }

    /// Writes the complete frames of every tape (all of them with `all`, at the end) and
    /// keeps the frame still filling; `pause` runs after each frame.
    pub(super) fn write_tape(
        &mut self,
        tape: &mut Tape,
        period_ns: u64,
        all: bool,
        pause: &mut dyn FnMut(),
    ) -> Result<(), McapError> {
        let Self {
            w,
            sample,
            command,
            telemetry,
            truth,
            messages,
            ..
        } = self;
        let mut n = 0;
        let r = (|| {
            n += write_frames(
                w,
                sample,
                &mut tape.sample,
                |m| m.seq,
                period_ns,
                all,
                pause,
            )?;
            n += write_frames(
                w,
                command,
                &mut tape.command,
                |m| m.seq,
                period_ns,
                all,
                pause,
            )?;
            n += write_frames(
                w,
                telemetry,
                &mut tape.telemetry,
                |m| m.seq,
                period_ns,
                all,
                pause,
            )?;
            n += write_frames(w, truth, &mut tape.truth, |m| m.seq, period_ns, all, pause)?;
            Ok::<_, mcap::McapError>(())
        })();
        *messages += n;
        r.map_err(|e| self.err(e))
    }

    /// Writes the seek requests of `seeks` not written yet.
    pub(super) fn write_seeks(
        &mut self,
        seeks: &[SeekRecord],
        period_ns: u64,
    ) -> Result<(), McapError> {
        for (i, s) in seeks.iter().enumerate().skip(self.seeks_written) {
            self.json.clear();
            serde_json::to_writer(&mut self.json, s).expect("a seek record serializes");
            let t = u64::try_from(s.after_seq + 1).unwrap_or(0) * period_ns;
            let header = MessageHeader {
                channel_id: self.reference,
                sequence: i as u32,
                log_time: t,
                publish_time: t,
            };
            self.w
                .write_to_known_channel(&header, &self.json)
                .map_err(|e| McapError {
                    path: self.path.clone(),
                    reason: e.to_string(),
                })?;
            self.messages += 1;
        }
        self.seeks_written = seeks.len();
        Ok(())
    }

    /// Writes one message per view sample.
    pub(super) fn write_view(
        &mut self,
        samples: &[ViewSample],
        period_ns: u64,
    ) -> Result<(), McapError> {
        for s in samples {
            self.json.clear();
            write_sample_json(s, &mut self.json);
            let t = s.seq.saturating_mul(period_ns);
            let header = MessageHeader {
                channel_id: self.view,
                sequence: self.view_seq,
                log_time: t,
                publish_time: t,
            };
            self.view_seq = self.view_seq.wrapping_add(1);
            self.w
                .write_to_known_channel(&header, &self.json)
                .map_err(|e| McapError {
                    path: self.path.clone(),
                    reason: e.to_string(),
                })?;
            self.messages += 1;
        }
        Ok(())
    }

    /// Writes the `run` metadata record and the summary, and closes the file; returns
    /// its size, bytes.
    pub(super) fn finish(mut self, meta: BTreeMap<String, String>) -> Result<u64, McapError> {
        let m = Metadata {
            name: "run".into(),
            metadata: meta,
        };
        self.w.write_metadata(&m).map_err(|e| self.err(e))?;
        self.w.finish().map_err(|e| self.err(e))?;
        drop(self.w);
        std::fs::metadata(&self.path)
            .map(|m| m.len())
            .map_err(|e| McapError {
                path: self.path.clone(),
                reason: e.to_string(),
            })
    }
}

/// Writes the frames of `msgs` (grouped by `seq / FRAME_SAMPLES`, in arrival order),
/// all of them or all but the one still filling, and removes what it wrote; returns
/// the frames written.
fn write_frames<T: PackedRecord>(
    w: &mut Writer<BufWriter<File>>,
    ch: &mut FrameChannel,
    msgs: &mut Vec<T>,
    seq: impl Fn(&T) -> u64,
    period_ns: u64,
    all: bool,
    pause: &mut dyn FnMut(),
) -> Result<u64, mcap::McapError> {
    let mut start = 0;
    let mut frames = 0;
    while start < msgs.len() {
        let frame = seq(&msgs[start]) / FRAME_SAMPLES;
        let len = msgs[start..]
            .iter()
            .take_while(|m| seq(m) / FRAME_SAMPLES == frame)
            .count();
        let end = start + len;
        // The last frame of the tape is complete once its last tick arrived.
        let filling = seq(&msgs[end - 1]) % FRAME_SAMPLES != FRAME_SAMPLES - 1;
        if end == msgs.len() && !all && filling {
            break;
        }
        ch.scratch.clear();
        for m in &msgs[start..end] {
            m.put_packed(&mut ch.scratch);
        }
        let t = seq(&msgs[start]).saturating_mul(period_ns);
        let header = MessageHeader {
            channel_id: ch.id,
            sequence: frame as u32,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&header, &ch.scratch)?;
        frames += 1;
        pause();
        start = end;
    }
    msgs.drain(..start);
    Ok(frames)
}

/// The JSON Schema of a `/loop/reference` message ([`SeekRecord`]).
const SEEK_SCHEMA: &str = concat!(
    r#"{"$schema":"https://json-schema.org/draft/2020-12/schema","#,
    r#""title":"hdd-dual-stage seek request","type":"object","#,
    r#""properties":{"request_id":{"type":"integer"},"yr_um":{"type":["number","null"]},"#,
    r#""at_seq":{"type":"integer"},"after_seq":{"type":"integer"}},"#,
    r#""required":["request_id","yr_um","at_seq","after_seq"]}"#
);
