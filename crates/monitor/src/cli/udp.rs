//! `monitor record --plotjuggler ADDR`: the decimated view, live, to PlotJuggler's UDP
//! server (its "UDP Server" streaming plugin, JSON protocol; default port 9870).
//!
//! Each datagram is a top-level JSON array of at most [`SAMPLES_PER_DATAGRAM`] samples
//! ([`crate::view::write_batch_json`]), each an object with its own `t_s` (PlotJuggler
//! ≥ 3.16 reads an array as a batch: pick `t_s` as the timestamp field, "use field as
//! timestamp"). The datagrams go out after each drain, so the plot lags the loop by
//! about a drain interval (10 ms).
//!
//! UDP never waits for the reader: with nobody listening on a loopback address the
//! kernel answers "connection refused", which is counted and otherwise ignored, as is
//! any other send error; the recording goes on.

use std::net::{SocketAddr, UdpSocket};

use wire::ViewSample;

use crate::view::write_batch_json;

/// The most samples in one datagram: 40 samples are about 14 KB of JSON, within one
/// 64 KB UDP datagram with room to spare.
pub const SAMPLES_PER_DATAGRAM: usize = 40;

/// PlotJuggler's UDP server's default address.
pub const DEFAULT_PLOTJUGGLER_ADDR: &str = "127.0.0.1:9870";

/// What the stream sent.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct UdpStats {
    pub datagrams: u64,
    pub bytes: u64,
    pub send_errors: u64,
    pub samples: u64,
}

/// The open stream.
pub(super) struct UdpStream {
    socket: UdpSocket,
    buf: Vec<u8>,
    pub stats: UdpStats,
}

impl UdpStream {
    /// A socket on an ephemeral local port, connected to `to`.
    pub(super) fn open(to: SocketAddr) -> std::io::Result<Self> {
        let local: SocketAddr = if to.is_ipv4() {
            "0.0.0.0:0".parse().expect("an address")
        } else {
            "[::]:0".parse().expect("an address")
        };
        let socket = UdpSocket::bind(local)?;
        socket.connect(to)?;
        socket.set_nonblocking(true)?;
        Ok(Self {
            socket,
            buf: Vec::with_capacity(64 * 1024),
            stats: UdpStats::default(),
        })
    }

    /// Sends `samples` in datagrams of at most [`SAMPLES_PER_DATAGRAM`]; `pause` runs
    /// after each.
    pub(super) fn send(&mut self, samples: &[ViewSample], pause: &mut dyn FnMut()) {
        for batch in samples.chunks(SAMPLES_PER_DATAGRAM) {
            self.buf.clear();
            write_batch_json(batch, &mut self.buf);
            match self.socket.send(&self.buf) {
                Ok(n) => {
                    self.stats.datagrams += 1;
                    self.stats.bytes += n as u64;
                    self.stats.samples += batch.len() as u64;
                }
                Err(_) => self.stats.send_errors += 1,
            }
            pause();
        }
    }
}
