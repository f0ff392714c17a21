//! The thin adapter around [`Board`]: one UDP [`Endpoint`], the clock loop (real time
//! through the shared `TickPacer`, or virtual), the truth trace and the summary.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bridge_link::{Endpoint, EndpointError};
use dsa_protocol::{Frame, MAX_FRAME_LEN};
use node_runtime::clock::monotonic_ns;
use node_runtime::pacer::{TickPacer, START_DELAY_NS};
use plant_node::task::TickStamps;
use plant_node::{Drive, DriveModelError};
use wire::trace::TraceBuffer;
use wire::PlantTruth;

use crate::board::{Board, BoardSetup, Outbox, Stopped};
use crate::config::{BoardClock, BoardConfig, ConfigError, Plan};
use crate::summary::{BoardSummary, Outcome};

/// Unarmed, and in the virtual clock's waits: the longest sleep in `poll` before the
/// stop flag is looked at again.
const POLL_SLICE: Duration = Duration::from_millis(5);

/// Real-time clock: between ticks the link is read until this long before the next
/// latch (one `recvfrom` and one datagram's handling fit in it), so that the latch is
/// not delayed by a read.
const DRAIN_GUARD_NS: u64 = 2_000;

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The configuration was refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The drive could not be built.
    #[error("board drive: {0}")]
    Drive(#[from] DriveModelError),
    /// The socket could not be bound.
    #[error("board listen: {0}")]
    Bind(#[from] EndpointError),
    /// `poll` failed.
    #[error("board socket: {0}")]
    Socket(std::io::Error),
    /// A result file could not be written.
    #[error("cannot write {path}: {reason}")]
    Output {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

/// A board with its socket bound, not yet running: its address is known (port 0 picks
/// one), so a test or a launcher can tell the host before [`BoundBoard::run`].
#[derive(Debug)]
pub struct BoundBoard {
    plan: Plan,
    endpoint: Endpoint,
    board: Board,
}

/// How the armed ticks ended.
enum TicksEnd {
    /// The host stopped the ticks (Disarm or Reset).
    Stopped(Stopped),
    /// The run is over.
    Over(Outcome),
}

/// The socket side of a run: sends what the board produced, counts failures.
struct Io<'a> {
    endpoint: &'a Endpoint,
    out: Outbox,
    buf: [u8; MAX_FRAME_LEN],
    send_buf: [u8; MAX_FRAME_LEN],
    send_errors: u64,
    recv_errors: u64,
}

impl Io<'_> {
    /// Sends every datagram the board left in the outbox.
    #[inline]
    fn flush(&mut self) {
        for (message, to) in self.out.drain() {
            if self
                .endpoint
                .send_frame(&Frame::new(message), &mut self.send_buf, to)
                .is_err()
            {
                self.send_errors += 1;
            }
        }
    }

    /// Hands every waiting datagram to the board, replies sent at once.
    #[inline]
    fn drain(&mut self, board: &mut Board) {
        loop {
            match self.endpoint.recv(&mut self.buf) {
                Ok(Some((len, from))) => {
                    board.on_datagram(&self.buf, len, from, monotonic_ns(), &mut self.out);
                    self.flush();
                }
                Ok(None) => return,
                Err(_) => {
                    self.recv_errors += 1;
                    return;
                }
            }
        }
    }
}

impl BoundBoard {
    /// Checks `config`, loads and builds the drive, binds the socket.
    pub fn bind(config: &BoardConfig) -> Result<BoundBoard, RunError> {
        let plan = config.plan()?;
        let drive = Drive::new(&plan.drive, config.seed)?;
        let endpoint = Endpoint::bind(&config.listen)?;
        let board = Board::new(BoardSetup {
            drive,
            disturbances_from_sample: config.disturbances_from_sample,
            board_id: plan.board_id,
            first_tick: config.first_tick,
            watchdog_ticks: config.watchdog_ticks,
            virtual_clock: config.clock == BoardClock::Virtual,
        });
        Ok(BoundBoard {
            plan,
            endpoint,
            board,
        })
    }

    /// The bound address (with the port the kernel picked).
    pub fn local_addr(&self) -> SocketAddr {
        self.endpoint.local_addr()
    }

    /// Runs until the run ends: `samples` ticks done, a `Disarm` of a bounded run, or
    /// `stop` raised (SIGINT/SIGTERM); writes `summary.json` and (unless `truth` is
    /// off) `truth.csv` into `out_dir` if one is configured; returns the summary.
    pub fn run(self, stop: &AtomicBool) -> Result<BoardSummary, RunError> {
        let BoundBoard {
            plan,
            endpoint,
            mut board,
        } = self;
        let config = &plan.config;
        let mut trace = TraceBuffer::<PlantTruth>::with_capacity(plan.trace_capacity);
        let mut io = Io {
            endpoint: &endpoint,
            out: Outbox::new(),
            buf: [0; MAX_FRAME_LEN],
            send_buf: [0; MAX_FRAME_LEN],
            send_errors: 0,
            recv_errors: 0,
        };
        let started_ns = monotonic_ns();
        let outcome = loop {
            if stop.load(Ordering::Relaxed) {
                break Outcome::StoppedBySignal;
            }
            if !board.armed() {
                // Realtime: a board answers at once, as a DSP's loop does; the host's link
                // test measures that, not this process's wake-up from poll(2).
                match config.clock {
                    BoardClock::Realtime => core::hint::spin_loop(),
                    BoardClock::Virtual => {
                        endpoint
                            .wait_readable(POLL_SLICE)
                            .map_err(RunError::Socket)?;
                    }
                }
                io.drain(&mut board);
                continue;
            }
            let end = match config.clock {
                BoardClock::Realtime => {
                    realtime_ticks(&plan, &mut board, &mut io, &mut trace, stop)
                }
                BoardClock::Virtual => virtual_ticks(&plan, &mut board, &mut io, &mut trace, stop)?,
            };
            match end {
                TicksEnd::Over(o) => break o,
                TicksEnd::Stopped(Stopped::Disarm) if config.samples.is_some() => {
                    break Outcome::Disarmed
                }
                TicksEnd::Stopped(_) => {}
            }
        };
        let wall_s = (monotonic_ns() - started_ns) as f64 * 1e-9;
        let summary = BoardSummary::of(
            &plan,
            &board,
            endpoint.local_addr(),
            outcome,
            &trace,
            (io.send_errors, io.recv_errors, io.out.overflow()),
            wall_s,
        );
        if let Some(dir) = &config.out_dir {
            write_outputs(dir, config.truth.then(|| trace.rows()), &summary)?;
        }
        Ok(summary)
    }
}

/// [`BoundBoard::bind`] then [`BoundBoard::run`].
pub fn run(config: &BoardConfig, stop: &AtomicBool) -> Result<BoardSummary, RunError> {
    BoundBoard::bind(config)?.run(stop)
}

/// `summary.json`, and `truth.csv` when the board writes its truth (`rows`).
fn write_outputs(
    dir: &std::path::Path,
    rows: Option<&[PlantTruth]>,
    summary: &BoardSummary,
) -> Result<(), RunError> {
    let failed = |path: PathBuf, reason: String| RunError::Output { path, reason };
    std::fs::create_dir_all(dir).map_err(|e| failed(dir.to_path_buf(), e.to_string()))?;
    if let Some(rows) = rows {
        let truth = dir.join("truth.csv");
        wire::trace::write_csv(&truth, rows).map_err(|e| failed(truth.clone(), e.to_string()))?;
    }
    let path = dir.join("summary.json");
    node_runtime::summary::write_json_atomic(&path, summary)
        .map_err(|e| failed(path.clone(), e.to_string()))
}

/// After tick k's end: the truth recorded, and whether the ticks go on.
#[inline]
fn after_tick(
    plan: &Plan,
    board: &mut Board,
    truth: Option<PlantTruth>,
    trace: &mut TraceBuffer<PlantTruth>,
    stop: &AtomicBool,
) -> Option<TicksEnd> {
    if let Some(t) = truth {
        if plan.config.truth {
            trace.push(t);
        }
        if plan.config.samples == Some(t.seq + 1) {
            return Some(TicksEnd::Over(Outcome::Completed));
        }
    }
    if let Some(why) = board.take_stopped() {
        return Some(TicksEnd::Stopped(why));
    }
    if stop.load(Ordering::Relaxed) {
        return Some(TicksEnd::Over(Outcome::StoppedBySignal));
    }
    None
}

/// Real time: tick k at t0 + k·Ts on the shared pacer (it never sleeps on a target
/// already past); the sample sent at once; datagrams polled (non-blocking, spinning)
/// until the command due now has come ([`Board::due_arrived`]) or t_k + Td passes (from
/// the sample's send, when the board itself woke late); then the task's end of tick;
/// then the link is read on until [`DRAIN_GUARD_NS`] before the next latch, so that
/// every command is stamped when it comes, not at the next tick. No allocation, print or
/// lock; system calls: the clock's, the pacer's sleep, `recvfrom` and `sendto`.
fn realtime_ticks(
    plan: &Plan,
    board: &mut Board,
    io: &mut Io<'_>,
    trace: &mut TraceBuffer<PlantTruth>,
    stop: &AtomicBool,
) -> TicksEnd {
    let td_ns = u64::from(plan.timing.td_ns);
    let mut pacer = TickPacer::starting_in(
        u64::from(plan.timing.ts_ns),
        plan.config.spin_margin_us * 1000,
        START_DELAY_NS,
    );
    let k0 = board.task().map_or(0, |t| t.tick());
    loop {
        let k = board.task().map_or(0, |t| t.tick());
        let t = pacer.wait(k - k0);
        board.begin_tick(t.wake_ns, &mut io.out);
        io.flush();
        let sent_ns = monotonic_ns();
        let window_end = t.deadline_ns.max(sent_ns) + td_ns;
        loop {
            io.drain(board);
            if board.due_arrived() || monotonic_ns() >= window_end {
                break;
            }
            core::hint::spin_loop();
        }
        let truth = board.end_tick(
            TickStamps {
                deadline_ns: t.deadline_ns,
                wake_ns: t.wake_ns,
                published_ns: sent_ns,
            },
            &mut io.out,
        );
        io.flush();
        if let Some(end) = after_tick(plan, board, truth, trace, stop) {
            return end;
        }
        let next_latch = pacer.deadline_ns(k + 1 - k0);
        while monotonic_ns().saturating_add(DRAIN_GUARD_NS) < next_latch {
            io.drain(board);
            core::hint::spin_loop();
        }
    }
}

/// Virtual: no wall pacing. Tick k's sample is sent, then the board waits (asleep in
/// `poll`) until its due command is settled ([`Board::due_settled`]) or the loss
/// timeout passes (a miss).
fn virtual_ticks(
    plan: &Plan,
    board: &mut Board,
    io: &mut Io<'_>,
    trace: &mut TraceBuffer<PlantTruth>,
    stop: &AtomicBool,
) -> Result<TicksEnd, RunError> {
    let timeout_ns = plan.config.loss_timeout_ms * 1_000_000;
    loop {
        let now = monotonic_ns();
        board.begin_tick(now, &mut io.out);
        io.flush();
        let sent_ns = monotonic_ns();
        let give_up = sent_ns + timeout_ns;
        loop {
            io.drain(board);
            if board.due_settled() {
                break;
            }
            if stop.load(Ordering::Relaxed) {
                // Tick k stays uncompleted, as a lockstep plant's does.
                return Ok(TicksEnd::Over(Outcome::StoppedBySignal));
            }
            let now = monotonic_ns();
            if now >= give_up {
                break;
            }
            let wait = Duration::from_nanos(give_up - now).min(POLL_SLICE);
            io.endpoint.wait_readable(wait).map_err(RunError::Socket)?;
        }
        let truth = board.end_tick(
            TickStamps {
                deadline_ns: now,
                wake_ns: now,
                published_ns: sent_ns,
            },
            &mut io.out,
        );
        io.flush();
        if let Some(end) = after_tick(plan, board, truth, trace, stop) {
            return Ok(end);
        }
    }
}
