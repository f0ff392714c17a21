//! A seeded UDP fault proxy between a host and a board, for tests and CI: the host
//! sends to the shim's listening address instead of the board's, and the shim forwards
//! each datagram, or drops, delays, duplicates, reorders, corrupts it, blacks out a
//! span of ticks, or rewrites a `Hello` to another protocol version, per direction.
//!
//! **Clock.** The shim's clock is the board's: it decodes every board-to-host `Sample`
//! on arrival and takes its tick (whatever then happens to the sample). A datagram
//! delayed by n ticks at clock k is released right after the shim has handled the
//! `Sample` of tick k + n (or the first later one); before the first `Sample` the clock
//! reads as the first `Sample`'s tick. A blackout span is judged on the same clock.
//!
//! **Decisions.** Each direction has its own ChaCha8 stream (the seed, stream 0 host to
//! board, 1 board to host). For every datagram, in arrival order in its direction, the
//! stream gives seven values whatever the rates: six `f64` in `[0, 1)` compared with
//! `drop`, `corrupt`, `wrong_hello`, `delay`, `reorder`, `duplicate` (a draw below the
//! rate is a yes), then a `u32` whose value mod 4 is the magic byte a corruption flips.
//! They apply in this order: blackout (dropped), drop, wrong `Hello` (only a `Hello`),
//! corrupt, then delay, else reorder (held until the next datagram of the direction has
//! been handled, whatever its fate; a datagram that arrives while one is held is never
//! held itself), else sent at once; `duplicate` sends it twice whenever it is sent.
//! The same seed and the same datagrams in the same order give the same log.
//!
//! **Threads.** [`Shim::spawn`] binds both sockets in the caller (so errors are
//! reported there), then runs the shim in its own thread, asleep in `poll` between
//! datagrams. [`ShimHandle::stop`] ends it and returns the counts and the log.

mod cli;
mod config;
mod engine;
mod log;

use std::io;
use std::net::SocketAddr;
use std::os::fd::AsFd;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

pub use cli::{main, ShimArgs};
pub use config::{
    Blackout, Faults, ShimConfig, ShimConfigError, WrongVersion, MAX_LOG_CAPACITY,
    MAX_QUEUE_CAPACITY,
};
pub use log::{Action, Direction, DirectionCounts, LogEntry, ShimCounts, ShimReport};

use crate::endpoint::{wait_any_readable, Endpoint, EndpointError};
use engine::{Engine, SendFailure, Sink};

/// The longest datagram the shim forwards whole, bytes; a longer one is sent on cut to
/// this length (still longer than any frame, so every receiver still refuses it).
pub const SLOT_LEN: usize = 512;

/// How long the shim's thread sleeps in `poll` before it looks at the stop flag.
const POLL_INTERVAL: Duration = Duration::from_millis(5);

/// Datagrams read from one socket before the other is looked at.
const BURST: usize = 64;

/// Why [`Shim::spawn`] failed.
#[derive(Debug, thiserror::Error)]
pub enum ShimError {
    /// The configuration was refused.
    #[error("shim configuration: {0}")]
    Config(#[from] ShimConfigError),
    /// A socket could not be bound.
    #[error("shim {field}: {source}")]
    Bind {
        /// `listen` or `board_side`.
        field: &'static str,
        /// The endpoint's error.
        source: EndpointError,
    },
    /// The thread could not be started.
    #[error("cannot start the shim's thread: {0}")]
    Thread(io::Error),
}

/// The fault proxy (see the [module documentation](self)).
pub struct Shim;

impl Shim {
    /// Checks `config`, binds its two sockets and starts the shim's thread.
    pub fn spawn(config: ShimConfig) -> Result<ShimHandle, ShimError> {
        config.validate()?;
        let listen = Endpoint::bind(&config.listen).map_err(|source| ShimError::Bind {
            field: "listen",
            source,
        })?;
        let board_side = Endpoint::bind(&config.board_side).map_err(|source| ShimError::Bind {
            field: "board_side",
            source,
        })?;
        let listen_addr = listen.local_addr();
        let board_side_addr = board_side.local_addr();
        let stop = Arc::new(AtomicBool::new(false));
        let live = Arc::new(Mutex::new(ShimCounts::default()));
        let engine = Engine::new(&config);
        let worker = Worker {
            listen,
            board_side,
            board: config.board,
            host: None,
            stop: stop.clone(),
            live: live.clone(),
        };
        let thread = std::thread::Builder::new()
            .name("dsa-shim".into())
            .spawn(move || worker.run(engine))
            .map_err(ShimError::Thread)?;
        Ok(ShimHandle {
            listen_addr,
            board_side_addr,
            stop,
            live,
            thread: Some(thread),
        })
    }
}

/// A running shim. Dropping it stops it too (the report is then lost).
pub struct ShimHandle {
    listen_addr: SocketAddr,
    board_side_addr: SocketAddr,
    stop: Arc<AtomicBool>,
    live: Arc<Mutex<ShimCounts>>,
    thread: Option<JoinHandle<ShimReport>>,
}

impl ShimHandle {
    /// Where the host sends: its "board address".
    pub fn listen_addr(&self) -> SocketAddr {
        self.listen_addr
    }

    /// The address the board sees the host's datagrams come from (and may send to).
    pub fn board_side_addr(&self) -> SocketAddr {
        self.board_side_addr
    }

    /// The counts so far, as of the last datagram the shim finished handling (all its
    /// sends done).
    pub fn counts(&self) -> ShimCounts {
        *self.live.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Stops the shim (within about 5 ms) and returns its final counts and log.
    /// Datagrams still held are counted as `stranded`. A panic of the shim's thread is
    /// passed on.
    pub fn stop(mut self) -> ShimReport {
        self.stop.store(true, Ordering::Relaxed);
        let thread = self
            .thread
            .take()
            .expect("the thread is joined only here or in drop");
        match thread.join() {
            Ok(report) => report,
            Err(panic) => std::panic::resume_unwind(panic),
        }
    }
}

impl Drop for ShimHandle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The shim's thread: its sockets, the learned host address, the stop flag.
struct Worker {
    listen: Endpoint,
    board_side: Endpoint,
    board: SocketAddr,
    host: Option<SocketAddr>,
    stop: Arc<AtomicBool>,
    live: Arc<Mutex<ShimCounts>>,
}

/// The sockets as the engine sees them.
struct Sockets<'a> {
    listen: &'a Endpoint,
    board_side: &'a Endpoint,
    board: SocketAddr,
    host: Option<SocketAddr>,
}

impl Sink for Sockets<'_> {
    fn send(&mut self, direction: Direction, datagram: &[u8]) -> Result<(), SendFailure> {
        let sent = match direction {
            Direction::HostToBoard => self.board_side.send_to(datagram, self.board),
            Direction::BoardToHost => {
                let host = self.host.ok_or(SendFailure::NoHost)?;
                self.listen.send_to(datagram, host)
            }
        };
        sent.map(|_| ()).map_err(|_| SendFailure::Failed)
    }
}

impl Worker {
    fn run(mut self, mut engine: Engine) -> ShimReport {
        let mut buf = [0u8; SLOT_LEN];
        let mut extra = ShimCounts::default();
        while !self.stop.load(Ordering::Relaxed) {
            let ready = wait_any_readable(
                [
                    self.listen.socket().as_fd(),
                    self.board_side.socket().as_fd(),
                ],
                POLL_INTERVAL,
            );
            let Ok([host_ready, board_ready]) = ready else {
                extra.recv_errors += 1;
                std::thread::sleep(POLL_INTERVAL);
                continue;
            };
            if host_ready {
                self.drain(Direction::HostToBoard, &mut buf, &mut engine, &mut extra);
            }
            if board_ready {
                self.drain(Direction::BoardToHost, &mut buf, &mut engine, &mut extra);
            }
        }
        let (mut counts, log) = engine.finish();
        counts.foreign = extra.foreign;
        counts.recv_errors = extra.recv_errors;
        *self.live.lock().unwrap_or_else(PoisonError::into_inner) = counts;
        ShimReport { counts, log }
    }

    /// Reads up to [`BURST`] datagrams from `direction`'s sender and hands them on.
    fn drain(
        &mut self,
        direction: Direction,
        buf: &mut [u8; SLOT_LEN],
        engine: &mut Engine,
        extra: &mut ShimCounts,
    ) {
        let socket = match direction {
            Direction::HostToBoard => &self.listen,
            Direction::BoardToHost => &self.board_side,
        };
        for _ in 0..BURST {
            let (len, from) = match socket.recv_into(buf) {
                Ok(Some(got)) => got,
                Ok(None) => return,
                Err(_) => {
                    extra.recv_errors += 1;
                    return;
                }
            };
            if direction == Direction::HostToBoard {
                self.host = Some(from);
            }
            if direction == Direction::BoardToHost && from != self.board {
                extra.foreign += 1;
            } else {
                let mut sink = Sockets {
                    listen: &self.listen,
                    board_side: &self.board_side,
                    board: self.board,
                    host: self.host,
                };
                engine.on_datagram(direction, &buf[..], len, &mut sink);
            }
            let mut live = *engine.counts();
            live.foreign = extra.foreign;
            live.recv_errors = extra.recv_errors;
            *self.live.lock().unwrap_or_else(PoisonError::into_inner) = live;
        }
    }
}

#[cfg(test)]
mod tests;
