//! `monitor view`: the reader of the view service at another desk. It subscribes to
//! `hdd-servo/INSTANCE/view` (here, or on the far side of iceoryx2's link tunnel, where
//! the tunnel mirrors it), counts the frames and the ones lost (gaps in `frame_seq`),
//! measures each frame's age on arrival (valid when both ends share a clock: on one
//! machine), optionally hands the samples on to a PlotJuggler on this desk
//! (`--plotjuggler`), and says what it got.
//!
//! It polls every millisecond (it is no part of the loop and shares no CPU with it
//! at another desk). It ends after `--frames` frames, after `--seconds`, once the
//! publisher it saw is gone and nothing came for a second, or on SIGINT/SIGTERM; with no
//! publisher within `--peer-timeout-s` it exits 3.

use std::net::SocketAddr;
use std::sync::atomic::Ordering;

use loop_ipc::open_view_reader;
use loop_ipc::services::create_node;
use node_runtime::clock::{monotonic_ns, sleep_until_ns};
use serde::Serialize;
use wire::Topic;

use super::record::MonitorNodeArgs;
use super::udp::{UdpStream, DEFAULT_PLOTJUGGLER_ADDR};
use super::CliError;
use crate::recorder::new_timing_histogram;

/// The flags of `monitor view`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct ViewArgs {
    /// The node flags (`--instance`: whose view; `--peer-timeout-s`: exit 3 when no
    /// monitor publishes it within this; `--quiet`).
    #[command(flatten)]
    pub node: MonitorNodeArgs,
    /// Stop after this many frames.
    #[arg(long, value_name = "N")]
    pub frames: Option<u64>,
    /// Stop after this long, s.
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
    /// Hand the samples on to PlotJuggler's UDP server at ADDR (default
    /// 127.0.0.1:9870), as `monitor record --plotjuggler` does.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = DEFAULT_PLOTJUGGLER_ADDR)]
    pub plotjuggler: Option<SocketAddr>,
    /// Print the result as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// What `monitor view` got.
#[derive(Debug, Clone, Serialize)]
struct ViewReport {
    service: String,
    frames: u64,
    samples: u64,
    /// Frames the reader never got (gaps in `frame_seq`).
    lost_frames: u64,
    /// From the first frame to the last, s.
    span_s: f64,
    frames_per_s: Option<f64>,
    samples_per_s: Option<f64>,
    /// Arrival minus publication, µs (one machine only: the two ends' clocks).
    age_p50_us: Option<f64>,
    age_p99_us: Option<f64>,
    age_max_us: Option<f64>,
    end_reason: &'static str,
}

pub(super) fn view(a: ViewArgs) -> Result<(), CliError> {
    a.node
        .validate()
        .map_err(|e| CliError::Usage(e.to_string()))?;
    if let Some(s) = a.seconds {
        if !(s.is_finite() && s > 0.0 && s <= 86_400.0) {
            return Err(CliError::Usage(format!(
                "--seconds {s} is outside (0, 86400] (s)"
            )));
        }
    }
    let inst = a.node.instance.clone();
    let stop = node_shell::stop_flag().map_err(|e| CliError::Other(e.to_string()))?;
    let node = create_node("view", &inst)?;
    let reader = open_view_reader(&node, &inst)?;
    let mut udp = match a.plotjuggler {
        Some(addr) => Some(UdpStream::open(addr).map_err(|e| {
            CliError::Other(format!(
                "--plotjuggler {addr}: cannot open a UDP socket: {e}"
            ))
        })?),
        None => None,
    };
    let mut ages = new_timing_histogram();
    let started = monotonic_ns();
    let deadline = a.seconds.map(|s| started + (s * 1e9) as u64);
    let (mut frames, mut samples, mut lost) = (0_u64, 0_u64, 0_u64);
    let mut next_frame_seq: Option<u64> = None;
    let (mut first_ns, mut last_ns) = (None, 0_u64);
    let mut publisher_seen = false;
    let end_reason = loop {
        let mut got = 0;
        while let Some(f) = reader
            .receive()
            .map_err(|e| CliError::Other(format!("receiving on the view: {e:?}")))?
        {
            let now = monotonic_ns();
            got += 1;
            frames += 1;
            samples += f.samples().len() as u64;
            if let Some(expected) = next_frame_seq {
                lost += f.frame_seq.saturating_sub(expected);
            }
            next_frame_seq = Some(f.frame_seq + 1);
            ages.saturating_record(now.saturating_sub(f.published_ns).max(1));
            first_ns.get_or_insert(now);
            last_ns = now;
            if let Some(u) = &mut udp {
                u.send(f.samples(), &mut || {});
            }
            if a.frames.is_some_and(|n| frames >= n) {
                break;
            }
        }
        let now = monotonic_ns();
        if a.frames.is_some_and(|n| frames >= n) {
            break "--frames reached";
        }
        if stop.load(Ordering::Relaxed) {
            break "SIGINT/SIGTERM";
        }
        if deadline.is_some_and(|d| now >= d) {
            break "--seconds reached";
        }
        if reader.publishers() > 0 {
            publisher_seen = true;
        } else if publisher_seen && got == 0 && now - last_ns.max(started) > 1_000_000_000 {
            break "the view's publisher is gone";
        } else if !publisher_seen
            && frames == 0
            && (now - started) as f64 * 1e-9 > a.node.peer_timeout_s
        {
            return Err(CliError::NoPeer(format!(
                "no monitor published {} within --peer-timeout-s {} s",
                inst.service_name(Topic::View),
                a.node.peer_timeout_s
            )));
        }
        sleep_until_ns(now + 1_000_000);
    };
    let span_s = first_ns.map_or(0.0, |f| (last_ns - f) as f64 * 1e-9);
    let rate = |n: u64| (span_s > 0.0 && n > 1).then(|| (n - 1) as f64 / span_s);
    let q = |p: f64| (!ages.is_empty()).then(|| ages.value_at_quantile(p) as f64 / 1e3);
    let r = ViewReport {
        service: inst.service_name(Topic::View),
        frames,
        samples,
        lost_frames: lost,
        span_s,
        frames_per_s: rate(frames),
        samples_per_s: rate(frames).map(|f| f * samples as f64 / frames as f64),
        age_p50_us: q(0.5),
        age_p99_us: q(0.99),
        age_max_us: (!ages.is_empty()).then(|| ages.max() as f64 / 1e3),
        end_reason,
    };
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&r).expect("the report serializes")
        );
    } else if !a.node.quiet {
        let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
        println!(
            "view {}: {} frames ({} samples), {} lost, {} frames/s over {:.2} s; age p50 {} p99 {} max {} us; {}",
            r.service,
            r.frames,
            r.samples,
            r.lost_frames,
            f(r.frames_per_s),
            r.span_s,
            f(r.age_p50_us),
            f(r.age_p99_us),
            f(r.age_max_us),
            r.end_reason
        );
    }
    drop((reader, node));
    Ok(())
}
