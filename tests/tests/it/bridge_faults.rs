//! The DSP bridge under faults, end to end: `servo-node` ⇄ iceoryx2 ⇄ `bridge-node` ⇄
//! UDP ⇄ the seeded fault shim (`bridge_link::shim`, in this test process) ⇄ UDP ⇄
//! `board-emu`. Every node is a real process of the multicall executable; the shim sits
//! between the bridge (its `--board` is the shim's listening address) and the board.
//!
//! Lockstep runs (the board's `virtual` clock, the bridge's `--clock lockstep`) are exact:
//! the board ends tick k only once the host answered sample k (a command for k or a later
//! one) or the loss timeout passed, and every datagram is in flight alone, so what the
//! shim did to which datagram decides, to the tick, what the board does.
//!
//! About 850 lines, one binary: six fault cases that share one harness (the processes,
//! their Drop guard, the shim, the board's files), each case's oracle beside its setup.

use std::net::{SocketAddr, UdpSocket};
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::ExitStatus;
use std::time::Duration;

use crate::common::*;
use bridge_link::shim::{
    Action, Direction, Shim, ShimConfig, ShimHandle, ShimReport, WrongVersion,
};
use dsa_protocol::{encode, Frame, Kind, Message, MAX_FRAME_LEN};
use node_runtime::clock::monotonic_ns;
use node_runtime::procs::Child;
use wire::{PlantTruth, ServoTelemetry, EVENT_WATCHDOG_TRIPPED, SAFE_COAST, SAFE_NONE};

/// A watchdog against a hang of one process, not a speed limit.
const HANG: Duration = Duration::from_secs(180);
/// The board's virtual-clock loss timeout, ms: far above a datagram's latency on
/// loopback through the shim (tens of µs; a few ms when this 2-core machine is busy),
/// short enough that a few dozen lost commands cost seconds.
const LOSS_TIMEOUT_MS: u64 = 100;
/// M, the board's amplifier watchdog.
const M: u64 = 4;

/// Every child a test started ([`node_runtime::procs::Child`]: killed and reaped on drop,
/// whatever path the test took); then the stale iceoryx2 resources of the instance's
/// dead nodes removed, so that a failed test leaves nothing in /dev/shm or /tmp/iceoryx2
/// either.
struct Procs {
    list: Vec<Child>,
    instance: String,
}

impl Procs {
    fn new(instance: &str) -> Procs {
        Procs {
            list: Vec::new(),
            instance: instance.to_string(),
        }
    }

    /// Starts `exe() args…`, stdout and stderr into `<name>.out` / `<name>.err`.
    fn spawn(&mut self, name: &str, dir: &Scratch, args: &[String]) -> usize {
        self.list.push(spawn(dir, name, args));
        self.list.len() - 1
    }

    fn signal(&self, i: usize, sig: i32) {
        let p = &self.list[i];
        assert!(p.status().is_none(), "{} was reaped already", p.what());
        p.signal(sig);
    }

    fn running(&mut self, i: usize) -> bool {
        self.list[i].poll().is_none()
    }

    /// Waits for child `i` to end (a watchdog of [`HANG`] against a hang: past it, the
    /// child is killed and the test fails).
    fn wait(&mut self, i: usize) -> ExitStatus {
        match self.list[i].wait(HANG) {
            Ok(st) => st,
            Err(e) => panic!("{e}: {}", self.text(i)),
        }
    }

    fn stdout(&self, i: usize) -> String {
        self.list[i].stdout()
    }

    fn stderr(&self, i: usize) -> String {
        self.list[i].stderr()
    }

    /// What child `i` said, for a failure message.
    fn text(&self, i: usize) -> String {
        format!(
            "{} (status {:?})\nstdout:\n{}\nstderr:\n{}",
            self.list[i].what(),
            self.list[i].status(),
            self.stdout(i),
            self.stderr(i)
        )
    }

    /// Everything every child said.
    fn all(&self) -> String {
        (0..self.list.len())
            .map(|i| self.text(i))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

impl Drop for Procs {
    fn drop(&mut self) {
        let mut killed = false;
        for p in &mut self.list {
            killed |= p.poll().is_none();
            p.kill();
        }
        if killed {
            if let Ok(i) = wire::Instance::new(&self.instance) {
                let _ = loop_ipc::guard::clean_dead_nodes(&i);
            }
        }
    }
}

fn s(v: impl ToString) -> String {
    v.to_string()
}

/// Writes `board.toml` (results into `<dir>/board`) and starts board-emu; returns its
/// index and the address it printed.
fn start_board(procs: &mut Procs, dir: &Scratch, toml: &str) -> (usize, SocketAddr) {
    let out_dir = dir.path("board");
    let text = format!(
        "trip_after_misses = {M}\nsafe_output = \"coast\"\nout_dir = \"{}\"\n{toml}",
        out_dir.display()
    );
    let cfg = dir.path("board.toml");
    std::fs::write(&cfg, text).unwrap();
    let i = procs.spawn(
        "board-emu",
        dir,
        &[s("board-emu"), s("--config"), s(cfg.display())],
    );
    let mut addr = None;
    let up = wait_until(Duration::from_secs(30), || {
        addr = procs
            .stdout(i)
            .lines()
            .find_map(|l| l.strip_prefix("board-emu: listening on "))
            .and_then(|a| a.trim().parse().ok());
        addr.is_some() || !procs.running(i)
    });
    let addr = addr.unwrap_or_else(|| panic!("no address (up: {up}): {}", procs.text(i)));
    (i, addr)
}

fn bridge_args(
    inst: &str,
    board: SocketAddr,
    d: u32,
    dir: &Scratch,
    extra: &[String],
) -> Vec<String> {
    let mut a = vec![
        s("bridge-node"),
        s("--instance"),
        s(inst),
        s("--board"),
        s(board),
        s("--delay-periods"),
        s(d),
        s("--summary"),
        s(dir.path("bridge.json").display()),
    ];
    a.extend_from_slice(extra);
    a
}

fn servo_args(inst: &str, d: u32, dir: &Scratch, extra: &[String]) -> Vec<String> {
    let mut a = vec![
        s("servo-node"),
        s("run"),
        s("--instance"),
        s(inst),
        s("--delay-periods"),
        s(d),
        s("--summary"),
        s(dir.path("servo.json").display()),
        s("--trace"),
        s(dir.path("telemetry.csv").display()),
    ];
    a.extend_from_slice(extra);
    a
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

/// What a lockstep run left.
struct Run {
    _dir: Scratch,
    shim: ShimReport,
    board: serde_json::Value,
    truth: Vec<PlantTruth>,
    telemetry: Vec<ServoTelemetry>,
    bridge_status: ExitStatus,
    bridge_stderr: String,
    bridge: serde_json::Value,
    servo_status: ExitStatus,
    servo: serde_json::Value,
}

/// One lockstep run of `n` samples with link delay `d` and `pings` link-test pings: the
/// board on its virtual clock, the shim configured by `faults`, the bridge, the servo;
/// `during` runs while they do (given the shim and the board's address and whether the
/// board still runs). Every process is waited for; nothing of the instance is left.
fn lockstep(
    tag: &str,
    d: u32,
    n: u64,
    pings: u32,
    faults: impl FnOnce(&mut ShimConfig),
    during: impl FnOnce(&ShimHandle, SocketAddr, &mut dyn FnMut() -> bool),
) -> Run {
    let dir = Scratch::new(tag);
    let inst = unique(tag);
    let mut procs = Procs::new(&inst);
    let (board, addr) = start_board(
        &mut procs,
        &dir,
        &format!("clock = \"virtual\"\nloss_timeout_ms = {LOSS_TIMEOUT_MS}\nsamples = {n}\n"),
    );
    let mut cfg = ShimConfig::new(addr);
    faults(&mut cfg);
    let shim = Shim::spawn(cfg).unwrap();
    let extra = [
        s("--clock"),
        s("lockstep"),
        s("--samples"),
        s(n),
        s("--link-test-pings"),
        s(pings),
    ];
    let bridge = procs.spawn(
        "bridge-node",
        &dir,
        &bridge_args(&inst, shim.listen_addr(), d, &dir, &extra),
    );
    // The servo outlives a silent plant for as long as the board may wait in a row.
    let servo = procs.spawn(
        "servo-node",
        &dir,
        &servo_args(&inst, d, &dir, &[s("--plant-timeout-ms"), s(5000)]),
    );
    during(&shim, addr, &mut || procs.running(board));
    let bridge_status = procs.wait(bridge);
    let servo_status = procs.wait(servo);
    let board_status = procs.wait(board);
    let report = shim.stop();
    assert!(board_status.success(), "{}", procs.all());
    let out = dir.path("board");
    let run = Run {
        shim: report,
        board: json(&out.join("summary.json")),
        truth: wire::trace::read_csv(&out.join("truth.csv")).unwrap(),
        telemetry: wire::trace::read_csv(&dir.path("telemetry.csv")).unwrap(),
        bridge_status,
        bridge_stderr: procs.stderr(bridge),
        bridge: json(&dir.path("bridge.json")),
        servo_status,
        servo: json(&dir.path("servo.json")),
        _dir: dir,
    };
    drop(procs);
    assert!(
        !services_exist(&inst),
        "shared memory of {inst} left behind"
    );
    run
}

/// The frame ticks of the Command datagrams from host to board the shim did `what` to.
fn command_ticks(report: &ShimReport, what: impl Fn(&Action) -> bool + 'static) -> Vec<u32> {
    report
        .entries(Direction::HostToBoard, what)
        .filter(|e| e.kind == Some(Kind::Command))
        .map(|e| e.frame_tick.expect("a command has a tick"))
        .collect()
}

#[test]
fn each_command_the_shim_drops_is_exactly_one_board_miss_d_ticks_after_its_own_tick() {
    let _serial = serial();
    const D: u32 = 2;
    const N: u64 = 4000;
    let r = lockstep(
        "loss",
        D,
        N,
        20,
        |c| {
            c.seed = 11;
            c.host_to_board.drop = 0.01;
        },
        |_, _, _| {},
    );
    assert!(r.bridge_status.success(), "{}", r.bridge_stderr);
    assert!(r.servo_status.success());
    assert_eq!(r.board["outcome"], "completed", "{}", r.board);
    assert_eq!(u(&r.board["ticks"]), N);
    assert_eq!(r.bridge["outcome"], "completed");
    assert_eq!(r.servo["ended_by"], "last_sample");
    // The shim also saw the link test's Hellos and the Arm (the run started, so the Arm
    // went through): only its Command drops are the board's business.
    let dropped = command_ticks(&r.shim, |a| *a == Action::Dropped);
    let c = &r.shim.counts.host_to_board;
    assert_eq!(r.shim.counts.log_overflow, 0);
    assert!(c.dropped >= dropped.len() as u64);
    assert!(dropped.len() >= 20, "1 % of {N} commands: {dropped:?}");
    // Why this is exact: in lockstep the board ends tick k only once the host answered
    // sample k, or after the loss timeout (100 ms, thousands of times a datagram's
    // latency). Each command that reached the board therefore came within its own tick
    // and acts D ticks later; each dropped one leaves its tick to the timeout and its
    // due tick k + D without a command: one miss, the held voltage. A drop whose due
    // tick is past the run's end misses nothing.
    let due: Vec<u64> = dropped
        .iter()
        .map(|&k| u64::from(k) + u64::from(D))
        .filter(|&k| k < N)
        .collect();
    let missed: Vec<u64> = r
        .truth
        .iter()
        .filter(|t| t.miss == 1)
        .map(|t| t.seq)
        .collect();
    assert_eq!(missed, due, "missed ticks vs dropped commands + D");
    assert_eq!(u(&r.board["missed"]), due.len() as u64);
    assert_eq!(u(&r.board["priming"]), u64::from(D));
    assert_eq!(u(&r.board["answered"]), N - u64::from(D) - due.len() as u64);
    assert_eq!(u(&r.board["late"]), 0, "nothing came after its tick");
    assert_eq!(r.truth.len() as u64, N);
    // Each miss is a held tick: the previous tick's voltages.
    for &k in &due {
        let (a, b) = (&r.truth[k as usize - 1], &r.truth[k as usize]);
        assert_eq!(
            (b.u_vcm_applied_v, b.u_pzt_applied_v),
            (a.u_vcm_applied_v, a.u_pzt_applied_v),
            "tick {k} holds"
        );
    }
    // The bridge saw each held tick in the next sample (the last tick has none).
    let seen_held = due.iter().filter(|&&k| k < N - 1).count() as u64;
    assert_eq!(
        u(&r.bridge["counts"]["board_held"]),
        seen_held,
        "{}",
        r.bridge
    );
    assert_eq!(u(&r.bridge["counts"]["lost_samples"]), 0);
}

/// The delay run's knobs: D, the link test's pings, and the seed (see [`delay_run`]).
const DELAY_D: u32 = 2;
const DELAY_SEED: u64 = 152_262;
/// The first command the seed delays.
const DELAY_T: u64 = 8;

/// A lockstep run whose commands T..=T+4 the shim delays by D + 1 ticks.
///
/// The shim has no "from tick T on" for delays: its delay draw applies to every
/// datagram, and a Hello or the Arm delayed before the board's first Sample is held
/// until a Sample that never comes. So the seed is chosen (by searching the shim's
/// documented ChaCha8 draws, stream 0, the 4th of the 7 values per datagram) such that,
/// at a delay rate of 1/4, neither the 4 Hellos nor the Arm nor commands 0..T are
/// delayed, commands T..=T+4 are, commands T+5 and T+6 are not, nor the two frames the
/// bridge sends when it faults. The test checks the shim's log says so.
fn delay_run() -> Run {
    lockstep(
        "delay",
        DELAY_D,
        400,
        4,
        |c| {
            c.seed = DELAY_SEED;
            c.host_to_board.delay = 0.25;
            c.host_to_board.delay_ticks = DELAY_D + 1;
        },
        |_, _, _| {},
    )
}

#[test]
fn a_delay_beyond_d_holds_then_coasts_at_the_m_th_miss_in_a_row_and_the_bridge_faults_the_link() {
    let _serial = serial();
    const D: u32 = DELAY_D;
    const SEED: u64 = DELAY_SEED;
    const T: u64 = DELAY_T;
    let r = delay_run();
    let d = u64::from(D);
    let delayed = command_ticks(&r.shim, |a| matches!(a, Action::Delayed { .. }));
    assert_eq!(
        delayed,
        (T as u32..T as u32 + 5).collect::<Vec<_>>(),
        "seed {SEED} no longer delays exactly commands {T}..{}: pick another",
        T + 5
    );
    assert_eq!(
        r.shim.counts.host_to_board.delayed, 5,
        "only commands were delayed"
    );
    // The misses: ticks T + D .. T + D + 5, their commands delayed past them.
    let first_miss = T + d;
    let trip = first_miss + M - 1;
    let faulted = first_miss + 5; // the sample whose HELD bit is the 5th error
    let t = &r.truth;
    assert_eq!(
        t.len() as u64,
        faulted + 1,
        "the board stops at the tick it is disarmed"
    );
    for row in &t[..first_miss as usize] {
        assert_eq!(
            (row.miss, row.safe_state),
            (0, SAFE_NONE),
            "tick {}",
            row.seq
        );
    }
    // M − 1 misses hold the voltages applied last, a real command's.
    let held = &t[first_miss as usize - 1];
    assert!(
        held.u_vcm_applied_v != 0.0,
        "a command was applied at {}",
        held.seq
    );
    for row in &t[first_miss as usize..trip as usize] {
        assert_eq!(
            (row.miss, row.safe_state),
            (1, SAFE_NONE),
            "tick {}",
            row.seq
        );
        assert_eq!(
            (row.u_vcm_applied_v, row.u_pzt_applied_v),
            (held.u_vcm_applied_v, held.u_pzt_applied_v),
            "tick {} holds",
            row.seq
        );
    }
    // The M-th miss in a row coasts (0 V), exactly then.
    let row = &t[trip as usize];
    assert_eq!(
        (row.miss, row.safe_state),
        (1, SAFE_COAST),
        "tick {}",
        row.seq
    );
    assert_ne!(row.events & EVENT_WATCHDOG_TRIPPED, 0);
    assert_eq!((row.u_vcm_applied_v, row.u_pzt_applied_v), (0.0, 0.0));
    assert_eq!(row.watchdog_trips_total, 1);
    let row = &t[trip as usize + 1];
    assert_eq!(
        (row.miss, row.safe_state),
        (1, SAFE_COAST),
        "tick {}",
        row.seq
    );
    // Each delayed command came D + 1 ticks after its own: late, dropped.
    assert_eq!(u(&r.board["late"]), 5);
    let faults = r.board["faults"].as_array().unwrap();
    assert_eq!(faults[0]["name"], "command-misses", "{}", r.board);
    assert_eq!((u(&faults[0]["k"]), u(&faults[0]["tick"])), (trip, trip));
    // The bridge: HELD in samples T+D+1.. is +2 each on its leaky counter (limit 10),
    // so the 5th trips it at sample T+D+5: it asks the board for its safe state, disarms
    // it and exits 1 (a link fault is no peer's nor the contract's: `Failure`).
    assert_eq!(r.bridge_status.code(), Some(1), "{}", r.bridge_stderr);
    assert!(
        r.bridge_stderr.contains(&format!(
            "link error counter passed its limit 10 at sample {faulted}"
        )),
        "{}",
        r.bridge_stderr
    );
    assert_eq!(r.bridge["outcome"], "link-faulted");
    assert_eq!(u(&r.bridge["counts"]["board_held"]), 5);
    assert_eq!(u(&r.bridge["counts"]["leaky_errors"]), 5);
    assert_eq!(faults[1]["name"], "host-request", "{}", r.board);
    assert_eq!(u(&faults[1]["k"]), faulted);
    assert_eq!(faults.len(), 2);
    assert_eq!(r.board["outcome"], "disarmed");
    assert_eq!(u(&r.board["board"]["host_requests"]), 1);
    // The servo saw the safe state in the samples after the trip (T+D+4, T+D+5), then
    // lost its plant when the bridge ended.
    assert!(r.servo_status.success());
    assert_eq!(r.servo["ended_by"], "plant_gone");
    let safety = &r.servo["safety"];
    assert_eq!(u(&safety["safe_state_samples"]), 2, "{safety}");
    assert!(u(&safety["resyncs"]) >= 1, "{safety}");
    let seen: Vec<u64> = r.telemetry.iter().map(|t| t.seq).collect();
    assert_eq!(seen, (0..=faulted).collect::<Vec<_>>());
}

#[test]
fn after_the_hosts_safe_state_request_the_board_applies_no_command_it_already_held() {
    let _serial = serial();
    let r = delay_run();
    // The run of the test above: the bridge's leaky counter trips at sample T+D+5 and it
    // sends a Command with SAFE_STATE_REQUEST, then Disarm; both reach the board in that
    // tick, before its end. After the host's request the outputs stay safe until Reset
    // (PROTOCOL.md, "Sessions": "after WATCHDOG and HOST_REQUEST the outputs stay in the
    // safe state and commands are not applied until Reset"). The command due at that
    // tick (command T+5, not delayed) had come two ticks before the request: it must not
    // be applied either.
    let faulted = DELAY_T + u64::from(DELAY_D) + 5;
    let faults = r.board["faults"].as_array().unwrap();
    assert_eq!(faults[1]["name"], "host-request", "{}", r.board);
    assert_eq!(u(&faults[1]["k"]), faulted);
    assert_eq!(r.truth.len() as u64, faulted + 1);
    let last = &r.truth[faulted as usize];
    assert_eq!(
        (last.safe_state, last.u_vcm_applied_v, last.u_pzt_applied_v),
        (SAFE_COAST, 0.0, 0.0),
        "tick {faulted}, the host's request: {last:?}"
    );
    assert_eq!(r.board["final_safe_state"], "coast", "{}", r.board);
}

#[test]
fn killing_the_bridge_in_a_real_time_run_trips_the_boards_link_watchdog_w_ticks_after_the_last_datagram(
) {
    // Over 120 lines on purpose: one real-time scenario from start to kill to the board's
    // record, with the case of a host stall that trips the watchdog first; its checks
    // share the run's records, and split they would each need the whole run again.
    let _serial = serial();
    const D: u32 = 2;
    // W: 200 ms at 40 kHz, so that a scheduling stall of a loaded 2-core machine before
    // the kill seldom trips it (a CI host stalled the bridge past 50 ms). When one does,
    // the board's own record shows it, and the test checks what holds either way (below).
    const W: u64 = 8000;
    let dir = Scratch::new("kill");
    let inst = unique("kill");
    let mut procs = Procs::new(&inst);
    let (board, addr) = start_board(
        &mut procs,
        &dir,
        &format!("clock = \"realtime\"\nwatchdog_ticks = {W}\n"),
    );
    let shim = Shim::spawn(ShimConfig::new(addr)).unwrap();
    let extra = [
        s("--clock"),
        s("realtime"),
        s("--arm-anyway"),
        s("--error-limit"),
        s(1_000_000_000),
        s("--link-test-pings"),
        s(20),
    ];
    let bridge = procs.spawn(
        "bridge-node",
        &dir,
        &bridge_args(&inst, shim.listen_addr(), D, &dir, &extra),
    );
    let servo = procs.spawn("servo-node", &dir, &servo_args(&inst, D, &dir, &[]));
    // A second of board ticks (40 000 samples through the shim), then the kill.
    let ticking = wait_until(Duration::from_secs(60), || {
        shim.counts().board_to_host.forwarded >= 40_000 || !procs.running(bridge)
    });
    assert!(ticking && procs.running(bridge), "{}", procs.all());
    let kill_ns = monotonic_ns();
    procs.signal(bridge, libc::SIGKILL);
    assert_eq!(procs.wait(bridge).signal(), Some(libc::SIGKILL));
    // The servo loses its plant and ends; the board ticks on, alone, until SIGINT.
    assert!(procs.wait(servo).success(), "{}", procs.text(servo));
    // At least W ticks of silence after the kill, and 200 ms to spare.
    std::thread::sleep(Duration::from_millis(200) + Duration::from_micros(25 * W));
    assert!(procs.running(board), "{}", procs.text(board));
    procs.signal(board, libc::SIGINT);
    assert!(procs.wait(board).success(), "{}", procs.text(board));
    let _ = shim.stop();
    let out = dir.path("board");
    let summary = json(&out.join("summary.json"));
    let truth: Vec<PlantTruth> = wire::trace::read_csv(&out.join("truth.csv")).unwrap();
    assert_eq!(summary["outcome"], "stopped-by-signal");
    assert_eq!(u(&summary["trace_dropped"]), 0);
    assert_eq!(u(&summary["unexpected"]), 0, "{summary}");
    assert_eq!(u(&summary["board"]["stale"]), 0, "{summary}");
    assert_eq!(u(&summary["board"]["link_watchdog_trips"]), 1, "{summary}");
    let wd: Vec<&serde_json::Value> = summary["faults"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["name"] == "watchdog")
        .collect();
    assert_eq!(wd.len(), 1, "{summary}");
    let k_f = u(&wd[0]["k"]);
    assert_eq!(u(&wd[0]["tick"]), k_f, "first_tick 0");
    for (i, t) in truth.iter().enumerate() {
        assert_eq!(t.seq, i as u64);
    }
    // What made the link silent: the kill, or (on a loaded host) a stall of the bridge
    // of more than W ticks before it, which the board must treat the same way. The
    // board's record says which; the checks below hold for both, and the kill's own
    // (the last datagram is the dead bridge's) for the kill.
    let tripped_by_the_kill = truth[k_f as usize].wake_ns > kill_ns;
    if !tripped_by_the_kill {
        eprintln!(
            "note: the link watchdog tripped at tick {k_f}, {:.1} ms before the kill: the \
             bridge stalled for more than {W} ticks on this host; checking that trip",
            (kill_ns - truth[k_f as usize].wake_ns) as f64 / 1e6
        );
    }
    // The last tick the board accepted a datagram (h): the bridge sends nothing but
    // commands once armed, and each accepted command is either applied D ticks after its
    // own (miss = 0, its arrival stamp in the applied tick's row), or late (the tick's
    // late count grows). A datagram drained in tick j arrived after tick j's wake-up and
    // before tick j + 1's (the board drains only inside a tick's window).
    let tick_at = |ns: u64| truth.partition_point(|t| t.wake_ns <= ns) as u64 - 1;
    let before = &truth[..k_f as usize];
    let applied = before
        .iter()
        .filter(|t| t.miss == 0 && t.command_arrival_ns != 0)
        .map(|t| tick_at(t.command_arrival_ns))
        .max();
    let late = before
        .windows(2)
        .filter(|w| w[1].late_commands_total > w[0].late_commands_total)
        .map(|w| w[1].seq)
        .max();
    let h = applied.max(late).expect("the board heard the host");
    // What the bridge sent just before it died may still be in the shim's thread or in
    // the board's socket buffer, and a loaded 2-core machine can take a few ms to
    // deliver it (a run here heard one after the kill): the last datagram is the dead
    // bridge's if it came within 100 ms of the kill.
    assert!(
        !tripped_by_the_kill || truth[h as usize].wake_ns <= kill_ns + 100_000_000,
        "tick {h} heard {} ms after the kill",
        (truth[h as usize].wake_ns.saturating_sub(kill_ns)) as f64 / 1e6
    );
    // The link watchdog: W silent ticks in a row after h, judged at each tick's end.
    assert_eq!(k_f, h + W, "watchdog at {k_f}, last datagram at tick {h}");
    // From that tick on the outputs are safe: coast, 0 V, until the end.
    for t in &truth[k_f as usize..] {
        assert_eq!(
            (t.safe_state, t.u_vcm_applied_v, t.u_pzt_applied_v),
            (SAFE_COAST, 0.0, 0.0),
            "tick {}",
            t.seq
        );
    }
    assert!(truth.len() as u64 > k_f + 1000, "the board ticked on");
    assert_eq!(summary["final_safe_state"], "coast");
    // The killed bridge left its iceoryx2 resources; the launcher would clean them.
    drop(procs);
    loop_ipc::guard::clean_dead_nodes(&wire::Instance::new(&inst).unwrap()).unwrap();
    assert!(
        !services_exist(&inst),
        "shared memory of {inst} left behind"
    );
}

#[test]
fn a_hello_of_another_version_is_refused_and_the_bridge_exits_4_naming_both_versions() {
    let _serial = serial();
    for (version, ours, theirs, reason) in [
        (WrongVersion::Major(2), "1.0", "2.0", "major-mismatch"),
        (
            WrongVersion::SchemaHash(0xDEAD_BEEF),
            "0xf3948762",
            "0xdeadbeef",
            "schema-mismatch",
        ),
    ] {
        let dir = Scratch::new("hello");
        let inst = unique("hello");
        let mut procs = Procs::new(&inst);
        let (board, addr) = start_board(&mut procs, &dir, "clock = \"virtual\"\nsamples = 100\n");
        let mut cfg = ShimConfig::new(addr);
        cfg.host_to_board.wrong_hello = 1.0;
        cfg.host_to_board.wrong_hello_as = version;
        let shim = Shim::spawn(cfg).unwrap();
        let extra = [
            s("--clock"),
            s("lockstep"),
            s("--samples"),
            s(100),
            s("--link-test-pings"),
            s(20),
        ];
        let servo = procs.spawn("servo-node", &dir, &servo_args(&inst, 2, &dir, &[]));
        let bridge = procs.spawn(
            "bridge-node",
            &dir,
            &bridge_args(&inst, shim.listen_addr(), 2, &dir, &extra),
        );
        let status = procs.wait(bridge);
        let err = procs.stderr(bridge);
        assert_eq!(
            status.code(),
            Some(4),
            "{version:?}: {}",
            procs.text(bridge)
        );
        assert!(
            err.contains(ours) && err.contains(theirs),
            "{version:?}: {err}"
        );
        // Nothing ticked: the servo waited for a sample that never came, the board was
        // never armed. Both are stopped by SIGINT.
        procs.signal(servo, libc::SIGINT);
        procs.signal(board, libc::SIGINT);
        let servo_status = procs.wait(servo);
        assert!(procs.wait(board).success(), "{}", procs.text(board));
        let report = shim.stop();
        let b = json(&dir.path("board").join("summary.json"));
        assert_eq!((u(&b["ticks"]), u(&b["board"]["arms"])), (0, 0), "{b}");
        assert_eq!(u(&b["board"]["rejects"]), 1, "{b}");
        assert_eq!(b["refusals"][0]["reason"], reason, "{b}");
        assert_eq!(b["session_id"], serde_json::Value::Null);
        // One Hello, rewritten; one Reject back; no Sample, no Arm.
        let (h2b, b2h) = (&report.counts.host_to_board, &report.counts.board_to_host);
        assert_eq!(
            (h2b.received, h2b.wrong_hello, b2h.received),
            (1, 1, 1),
            "{}",
            report.counts
        );
        // A refused link test is no run: the bridge writes no summary.
        assert!(!dir.path("bridge.json").exists());
        assert!(servo_status.success(), "{}", procs.text(servo));
        let v = json(&dir.path("servo.json"));
        assert_eq!(v["ended_by"], "signal", "{v}");
        assert_eq!(
            (u(&v["answered"]), u(&v["safety"]["samples_seen"])),
            (0, 0),
            "{v}"
        );
        drop(procs);
        assert!(
            !services_exist(&inst),
            "shared memory of {inst} left behind"
        );
    }
}

#[test]
fn a_third_socket_sending_valid_commands_to_the_board_changes_nothing_and_is_counted_as_foreign() {
    let _serial = serial();
    const D: u32 = 2;
    // 6000 ticks: the third socket's 200 datagrams take about 50 ms from the 100th tick,
    // a few hundred ticks of a lockstep run through the bridge (about 1500 ticks/s on the
    // 2-core VM); `sent_while_running` below says so if a run ever ends first.
    const N: u64 = 6_000;
    const SENT: u64 = 200;
    let clean = lockstep("quiet", D, N, 20, |_| {}, |_, _, _| {});
    let mut sent_while_running = false;
    let noisy = lockstep(
        "noisy",
        D,
        N,
        20,
        |_| {},
        |shim, board, running| {
            // Once the board ticks: valid Commands of our protocol for the ticks about to
            // come, from a socket the board never heard a Hello from.
            let ticking = wait_until(Duration::from_secs(60), || {
                shim.counts().board_to_host.forwarded >= 100 || !running()
            });
            assert!(ticking);
            let third = UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut buf = [0u8; MAX_FRAME_LEN];
            for i in 0..SENT {
                let tick = shim.counts().board_to_host.forwarded as u32 + 1;
                let c = dsa_protocol::Command {
                    answers_tick: tick,
                    for_tick: tick,
                    u_vcm_v: 0.3,
                    u_pzt_v: -1.0,
                    host_rx_ns: i,
                    host_tx_ns: i,
                    flags: 0,
                };
                let bytes = encode(&Frame::new(Message::Command(c)), &mut buf).unwrap();
                third.send_to(bytes, board).unwrap();
                std::thread::sleep(Duration::from_micros(200));
            }
            // Every one is counted only if the board was still there to read it.
            sent_while_running = running();
        },
    );
    assert!(
        sent_while_running,
        "the run ended before the third socket was done: raise N"
    );
    for r in [&clean, &noisy] {
        assert!(
            r.bridge_status.success() && r.servo_status.success(),
            "{}",
            r.bridge_stderr
        );
        assert_eq!(r.board["outcome"], "completed");
        assert_eq!(u(&r.board["missed"]), 0);
    }
    // Bit-identical physics and control: every truth column but the wall-clock stamps
    // (positions, runout, the applied voltages, every counter), and the servo's
    // telemetry likewise.
    assert_eq!(clean.truth.len() as u64, N);
    assert_same_run(
        &(clean.truth.clone(), clean.telemetry.clone()),
        &(noisy.truth.clone(), noisy.telemetry.clone()),
    );
    assert_eq!(u(&clean.board["pin"]["foreign_peer"]), 0);
    assert_eq!(
        u(&noisy.board["pin"]["foreign_peer"]),
        SENT,
        "{}",
        noisy.board
    );
    assert_eq!(
        noisy.board["pin"]["accepted"],
        clean.board["pin"]["accepted"]
    );
    assert_eq!(u(&noisy.board["unexpected"]) + u(&noisy.board["late"]), 0);
    // The shim never saw them: they did not come through it.
    assert_eq!(
        noisy.shim.counts.host_to_board.received,
        clean.shim.counts.host_to_board.received
    );
}
