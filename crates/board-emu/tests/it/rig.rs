//! What the tests share: a board running in a thread of the test (the library's own
//! UDP adapter and clock loop), a host socket, a scratch folder under the target
//! directory (removed on drop), the in-process oracle and a fixed control law.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use board_emu::{BoardClock, BoardConfig, BoardSummary, BoundBoard, RunError};
use bridge_link::{decode_received, Endpoint, EndpointConfig};
use dsa_protocol::{Arm, Command, Frame, Hello, Message, Sample, SoftwareVersion, MAX_FRAME_LEN};
use plant_node::task::{PlantTask, TickStamps};
use plant_node::{Drive, DriveConfig};
use wire::PlantTruth;

/// A watchdog against hangs, never a bound on how fast anything is.
pub const WATCHDOG: Duration = Duration::from_secs(60);

pub const SESSION: u64 = 0x5EED_0001;

/// A scratch folder under the target directory, removed on drop.
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(name: &str) -> Scratch {
        static N: AtomicU64 = AtomicU64::new(0);
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!(
            "board-emu-{name}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A virtual-clock board configuration of `samples` ticks (seed 7).
pub fn virtual_config(samples: u64) -> BoardConfig {
    BoardConfig {
        clock: BoardClock::Virtual,
        samples: Some(samples),
        seed: 7,
        ..BoardConfig::default()
    }
}

/// The board in a thread and the host's socket.
pub struct Rig {
    pub board: SocketAddr,
    pub host: Endpoint,
    pub scratch: Scratch,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<BoardSummary, RunError>>>,
    buf: [u8; MAX_FRAME_LEN],
    out: [u8; MAX_FRAME_LEN],
}

impl Rig {
    /// Starts a board of `config` (its `out_dir` set to a fresh scratch folder).
    pub fn start(name: &str, mut config: BoardConfig) -> Rig {
        let scratch = Scratch::new(name);
        config.out_dir = Some(scratch.0.clone());
        let bound = BoundBoard::bind(&config).expect("board binds");
        let board = bound.local_addr();
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let thread = std::thread::spawn(move || bound.run(&s));
        Rig {
            board,
            host: Endpoint::bind(&EndpointConfig::default()).unwrap(),
            scratch,
            stop,
            thread: Some(thread),
            buf: [0; MAX_FRAME_LEN],
            out: [0; MAX_FRAME_LEN],
        }
    }

    pub fn send(&mut self, m: Message) {
        self.host
            .send_frame(&Frame::new(m), &mut self.out, self.board)
            .expect("send");
    }

    /// The next datagram within `wait`, decoded (a refused one panics).
    pub fn recv_within(&mut self, wait: Duration) -> Option<Message> {
        let start = Instant::now();
        loop {
            if let Some((len, from)) = self.host.recv(&mut self.buf).unwrap() {
                assert_eq!(from, self.board);
                return Some(decode_received(&self.buf, len).expect("decodes").message);
            }
            let left = wait.saturating_sub(start.elapsed());
            if left.is_zero() {
                return None;
            }
            self.host
                .wait_readable(left.min(Duration::from_millis(5)))
                .unwrap();
        }
    }

    /// The next datagram, within the watchdog.
    pub fn recv(&mut self) -> Message {
        self.recv_within(WATCHDOG)
            .expect("watchdog: no datagram from the board")
    }

    /// `Hello` (Ts 25 µs, Td 10 µs, D) and `Arm`.
    pub fn hello_arm(&mut self, d: u16) {
        self.send(hello(SESSION, 25_000, 10_000, d));
        match self.recv() {
            Message::HelloAck(a) => assert_eq!((a.session_id, a.delay_periods), (SESSION, d)),
            m => panic!("expected HelloAck, got {m:?}"),
        }
        self.send(Message::Arm(Arm {
            session_id: SESSION,
        }));
    }

    pub fn finished(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }

    /// Raises the stop flag (SIGINT's effect).
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }

    /// Waits for the board's end (watchdog), its summary and truth rows.
    pub fn finish(mut self) -> (BoardSummary, Vec<PlantTruth>) {
        let start = Instant::now();
        while !self.finished() {
            assert!(
                start.elapsed() < WATCHDOG,
                "watchdog: the board did not end"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
        let summary = self
            .thread
            .take()
            .unwrap()
            .join()
            .unwrap()
            .expect("board run");
        let rows = wire::trace::read_csv(&self.scratch.0.join("truth.csv")).expect("truth.csv");
        let json = std::fs::read_to_string(self.scratch.0.join("summary.json")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["ticks"], summary.ticks, "summary.json agrees");
        (summary, rows)
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        self.stop();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

pub fn hello(session_id: u64, ts_ns: u32, td_ns: u32, d: u16) -> Message {
    Message::Hello(Hello {
        session_id,
        ts_ns,
        td_ns,
        delay_periods: d,
        software: SoftwareVersion::default(),
    })
}

/// The fixed law of the scripted host: a gentle proportional VCM command on the
/// measured position and a fixed PZT sequence in the host's own sample count.
pub fn law(n: u64, y_meas_um: f64) -> (f64, f64) {
    let u_vcm = (-0.02 * y_meas_um).clamp(-1.0, 1.0);
    let u_pzt = 0.1 * ((n % 17) as f64 / 17.0 - 0.5);
    (u_vcm, u_pzt)
}

pub fn command_for(s: &Sample, n: u64) -> Message {
    let (u_vcm_v, u_pzt_v) = law(n, s.y_meas_um);
    command(s.tick, u_vcm_v, u_pzt_v, 0)
}

pub fn command(tick: u32, u_vcm_v: f64, u_pzt_v: f64, flags: u32) -> Message {
    Message::Command(Command {
        answers_tick: tick,
        for_tick: tick,
        u_vcm_v,
        u_pzt_v,
        host_rx_ns: 0,
        host_tx_ns: 0,
        flags,
    })
}

/// The same thing done in process: the drive of the default board (seed 7) as a task of
/// delay D, each sample answered by [`law`] at once.
pub fn in_process(d: u32, ticks: u64) -> Vec<PlantTruth> {
    let drive = Drive::new(&DriveConfig::default(), 7).unwrap();
    let mut task = PlantTask::new(drive, true).with_delay_periods(d).unwrap();
    task.set_disturbances_from(0);
    (0..ticks)
        .map(|k| {
            let s = task.begin_tick(false);
            let (u_vcm_v, u_pzt_v) = law(k, s.y_meas_um);
            let c = wire::Command {
                seq: k,
                u_vcm_v,
                u_pzt_v,
                ..Default::default()
            };
            assert!(task.offer(&c, 0));
            task.end_tick(TickStamps::default())
        })
        .collect()
}

/// Every column of the truth but the wall-clock stamps, floats as bits.
pub fn physics(t: &PlantTruth) -> [u64; 17] {
    [
        t.seq,
        t.t_s.to_bits(),
        t.y_um.to_bits(),
        t.yv_um.to_bits(),
        t.yp_um.to_bits(),
        t.d_um.to_bits(),
        t.y_meas_um.to_bits(),
        t.u_vcm_applied_v.to_bits(),
        t.u_pzt_applied_v.to_bits(),
        t.misses_total,
        t.late_commands_total,
        u64::from(t.miss),
        u64::from(t.clock),
        t.crash_stops_total,
        t.watchdog_trips_total,
        u64::from(t.safe_state),
        u64::from(t.events),
    ]
}

/// Answers every sample with [`law`] until the board ends; returns the samples seen.
pub fn answer_all(rig: &mut Rig) -> Vec<Sample> {
    let mut seen = Vec::new();
    while !rig.finished() {
        if let Some(Message::Sample(s)) = rig.recv_within(Duration::from_millis(20)) {
            let c = command_for(&s, seen.len() as u64);
            rig.send(c);
            seen.push(s);
        }
    }
    seen
}
