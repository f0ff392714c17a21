//! What the tests share: frames, a watchdog wait, and a lockstep rig of host, shim and
//! board on loopback, in which every datagram the shim forwards is read before the next
//! is sent, so that the order of the two directions is fixed and a run is repeatable.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use bridge_link::shim::{ShimConfig, ShimCounts, ShimHandle, ShimReport};
use bridge_link::{Endpoint, EndpointConfig, Shim};
use dsa_protocol::{
    decode, Command, Frame, Hello, Message, Sample, SoftwareVersion, MAX_FRAME_LEN,
};

/// A watchdog against hangs, never a bound on how fast anything is.
pub const WATCHDOG: Duration = Duration::from_secs(30);

/// Waits until `done()`, failing after [`WATCHDOG`].
pub fn until(what: &str, mut done: impl FnMut() -> bool) {
    let start = Instant::now();
    while !done() {
        assert!(start.elapsed() < WATCHDOG, "watchdog: {what}");
        std::thread::sleep(Duration::from_micros(200));
    }
}

pub fn loopback() -> Endpoint {
    Endpoint::bind(&EndpointConfig::default()).expect("bind 127.0.0.1:0")
}

pub fn sample(tick: u32) -> Message {
    Message::Sample(Sample {
        tick,
        latch_time_ns: u64::from(tick) * 25_000,
        y_meas_um: 1.0,
        status: 0,
        last_tick_applied: 0,
        miss_count: 0,
        error_count: 0,
    })
}

pub fn command(tick: u32) -> Message {
    Message::Command(Command {
        answers_tick: tick,
        for_tick: tick,
        u_vcm_v: 0.5,
        u_pzt_v: -1.0,
        host_rx_ns: 10,
        host_tx_ns: 20,
        flags: 0,
    })
}

pub fn hello(session_id: u64) -> Message {
    Message::Hello(Hello {
        session_id,
        ts_ns: 25_000,
        td_ns: 10_000,
        delay_periods: 3,
        software: SoftwareVersion::default(),
    })
}

/// Reads everything waiting on `ep`, checking the sender.
pub fn drain(ep: &Endpoint, from: SocketAddr, into: &mut Vec<Vec<u8>>) {
    let mut buf = [0u8; MAX_FRAME_LEN];
    while let Some((len, sender)) = ep.recv(&mut buf).expect("recv") {
        assert_eq!(sender, from, "a datagram from a stranger");
        into.push(buf[..len.min(MAX_FRAME_LEN)].to_vec());
    }
}

/// Host, shim and board, in lockstep.
pub struct Rig {
    pub shim: ShimHandle,
    pub host: Endpoint,
    pub board: Endpoint,
    /// Every datagram the host received, in order.
    pub at_host: Vec<Vec<u8>>,
    /// Every datagram the board received, in order.
    pub at_board: Vec<Vec<u8>>,
    /// `at_board.len()` when the board sent each of its samples.
    pub board_seen_at_sample: Vec<usize>,
}

impl Rig {
    /// A rig whose shim `edit` configures; the host says `Hello` first so that the shim
    /// knows where the host is.
    pub fn new(edit: impl FnOnce(&mut ShimConfig)) -> Rig {
        let board = loopback();
        let mut config = ShimConfig::new(board.local_addr());
        edit(&mut config);
        let shim = Shim::spawn(config).expect("shim");
        let mut rig = Rig {
            shim,
            host: loopback(),
            board,
            at_host: Vec::new(),
            at_board: Vec::new(),
            board_seen_at_sample: Vec::new(),
        };
        rig.host_sends(hello(0x5E55));
        rig
    }

    fn counts(&self) -> ShimCounts {
        self.shim.counts()
    }

    /// Reads until the host and the board have every datagram the shim says it sent.
    fn settle(&mut self) {
        let (listen, board_side) = (self.shim.listen_addr(), self.shim.board_side_addr());
        let start = Instant::now();
        loop {
            drain(&self.host, listen, &mut self.at_host);
            drain(&self.board, board_side, &mut self.at_board);
            let c = self.counts();
            let (to_host, to_board) = (c.board_to_host.forwarded, c.host_to_board.forwarded);
            if self.at_host.len() as u64 == to_host && self.at_board.len() as u64 == to_board {
                return;
            }
            assert!(
                start.elapsed() < WATCHDOG,
                "watchdog: settle, shim says {c}"
            );
            let _ = self.host.wait_readable(Duration::from_millis(1));
        }
    }

    pub fn host_sends(&mut self, message: Message) {
        let before = self.counts().host_to_board.received;
        let mut buf = [0u8; MAX_FRAME_LEN];
        let to = self.shim.listen_addr();
        self.host
            .send_frame(&Frame::new(message), &mut buf, to)
            .expect("send");
        until("the shim takes the host's datagram", || {
            self.shim.counts().host_to_board.received > before
        });
        self.settle();
    }

    pub fn board_sends(&mut self, message: Message) {
        if let Message::Sample(_) = message {
            self.board_seen_at_sample.push(self.at_board.len());
        }
        let before = self.counts().board_to_host.received;
        let mut buf = [0u8; MAX_FRAME_LEN];
        let to = self.shim.board_side_addr();
        self.board
            .send_frame(&Frame::new(message), &mut buf, to)
            .expect("send");
        until("the shim takes the board's datagram", || {
            self.shim.counts().board_to_host.received > before
        });
        self.settle();
    }

    /// `ticks` of the loop: the board sends sample k; the host answers every sample it
    /// receives (decodable, not seen before) with the command for its tick.
    pub fn run(&mut self, ticks: std::ops::Range<u32>) {
        let mut answered = std::collections::HashSet::new();
        for k in ticks {
            let seen = self.at_host.len();
            self.board_sends(sample(k));
            let new: Vec<u32> = self.at_host[seen..]
                .iter()
                .filter_map(|d| match decode(d) {
                    Ok(Frame {
                        message: Message::Sample(s),
                        ..
                    }) => Some(s.tick),
                    _ => None,
                })
                .collect();
            for tick in new {
                if answered.insert(tick) {
                    self.host_sends(command(tick));
                }
            }
        }
    }

    pub fn stop(self) -> (ShimReport, Vec<Vec<u8>>, Vec<Vec<u8>>) {
        (self.shim.stop(), self.at_host, self.at_board)
    }
}

/// The `for_tick` of every decodable command in `datagrams`, in order.
pub fn command_ticks(datagrams: &[Vec<u8>]) -> Vec<u32> {
    datagrams
        .iter()
        .filter_map(|d| match decode(d) {
            Ok(Frame {
                message: Message::Command(c),
                ..
            }) => Some(c.for_tick),
            _ => None,
        })
        .collect()
}
