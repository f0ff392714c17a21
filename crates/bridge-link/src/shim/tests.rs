//! The engine's decisions without sockets: datagrams in, datagrams out, in order.

use dsa_protocol::{
    decode, encode, Command, DecodeError, Frame, Hello, Message, ProtocolId, Sample,
    SoftwareVersion, MAX_FRAME_LEN, SCHEMA_HASH,
};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::engine::{Engine, SendFailure, Sink};
use super::*;

use Direction::{BoardToHost as B2H, HostToBoard as H2B};

/// Every datagram sent, in order; the host is known unless told otherwise.
#[derive(Default)]
struct Wire {
    out: Vec<(Direction, Vec<u8>)>,
    no_host: bool,
}

impl Sink for Wire {
    fn send(&mut self, direction: Direction, datagram: &[u8]) -> Result<(), SendFailure> {
        if direction == B2H && self.no_host {
            return Err(SendFailure::NoHost);
        }
        self.out.push((direction, datagram.to_vec()));
        Ok(())
    }
}

impl Wire {
    /// What went out, decoded, as (direction, kind name, frame tick).
    fn ticks(&self) -> Vec<(Direction, &'static str, u32)> {
        self.out
            .iter()
            .map(|(d, bytes)| {
                let m = decode(bytes).expect("decodes").message;
                (
                    *d,
                    m.kind().name(),
                    super::log::frame_tick(&m).unwrap_or(u32::MAX),
                )
            })
            .collect()
    }
}

fn bytes(message: Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    encode(&Frame::new(message), &mut buf).unwrap().to_vec()
}

fn sample(tick: u32) -> Vec<u8> {
    bytes(Message::Sample(Sample {
        tick,
        latch_time_ns: u64::from(tick) * 25_000,
        y_meas_um: 0.5,
        status: 0,
        last_tick_applied: 0,
        miss_count: 0,
        error_count: 0,
    }))
}

fn command(tick: u32) -> Vec<u8> {
    bytes(Message::Command(Command {
        answers_tick: tick,
        for_tick: tick,
        u_vcm_v: 0.1,
        u_pzt_v: -0.2,
        host_rx_ns: 1,
        host_tx_ns: 2,
        flags: 0,
    }))
}

fn hello() -> Vec<u8> {
    bytes(Message::Hello(Hello {
        session_id: 0xABCD,
        ts_ns: 25_000,
        td_ns: 10_000,
        delay_periods: 3,
        software: SoftwareVersion::default(),
    }))
}

fn config(seed: u64, h2b: Faults, b2h: Faults) -> ShimConfig {
    let mut c = ShimConfig::new("127.0.0.1:9".parse().unwrap());
    c.seed = seed;
    c.host_to_board = h2b;
    c.board_to_host = b2h;
    c.validate().unwrap();
    c
}

fn feed(engine: &mut Engine, wire: &mut Wire, direction: Direction, datagram: &[u8]) {
    engine.on_datagram(direction, datagram, datagram.len(), wire);
}

/// Lockstep: sample k from the board, then command k from the host, for k in `ticks`.
fn lockstep(engine: &mut Engine, wire: &mut Wire, ticks: std::ops::Range<u32>) {
    for k in ticks {
        feed(engine, wire, B2H, &sample(k));
        feed(engine, wire, H2B, &command(k));
    }
}

/// The seqs a direction's stream drops: the first of the seven draws of each datagram
/// below `rate` (the documented draw order, computed here independently of the engine).
fn oracle_drops(seed: u64, stream: u64, rate: f64, n: u64) -> Vec<u64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    (0..n)
        .filter(|_| {
            let draws: [f64; 6] = std::array::from_fn(|_| rng.gen::<f64>());
            rng.next_u32();
            draws[0] < rate
        })
        .collect()
}

fn drop_only(rate: f64) -> Faults {
    Faults {
        drop: rate,
        ..Faults::NONE
    }
}

#[test]
fn the_drops_of_a_seed_are_exactly_the_documented_draws_and_another_seed_differs() {
    let run = |seed| {
        let mut e = Engine::new(&config(seed, drop_only(0.1), Faults::NONE));
        let mut wire = Wire::default();
        for k in 0..1000 {
            feed(&mut e, &mut wire, H2B, &command(k));
        }
        let (counts, log) = e.finish();
        let dropped: Vec<u64> = log
            .iter()
            .filter(|l| l.action == Action::Dropped)
            .map(|l| l.seq)
            .collect();
        (counts.host_to_board, dropped)
    };
    let (counts, dropped) = run(1);
    assert_eq!(dropped, oracle_drops(1, 0, 0.1, 1000));
    assert_eq!(counts.dropped, dropped.len() as u64);
    assert_eq!(counts.forwarded, 1000 - counts.dropped);
    // Pinned (golden, read from a run), so that a change of the draws shows; about 100
    // of 1000 are expected.
    assert_eq!(counts.dropped, 87);
    let (other, other_dropped) = run(2);
    assert_eq!(other_dropped, oracle_drops(2, 0, 0.1, 1000));
    assert_ne!(other_dropped, dropped);
    assert_eq!(other.dropped, 99);
}

#[test]
fn the_two_directions_draw_from_their_own_streams() {
    let mut e = Engine::new(&config(5, drop_only(0.3), drop_only(0.3)));
    let mut wire = Wire::default();
    lockstep(&mut e, &mut wire, 0..500);
    let (_, log) = e.finish();
    for (d, stream) in [(H2B, 0), (B2H, 1)] {
        let dropped: Vec<u64> = log
            .iter()
            .filter(|l| l.direction == d && l.action == Action::Dropped)
            .map(|l| l.seq)
            .collect();
        assert_eq!(dropped, oracle_drops(5, stream, 0.3, 500), "{}", d.name());
    }
}

fn every_fault() -> Faults {
    Faults {
        drop: 0.1,
        corrupt: 0.1,
        wrong_hello: 0.5,
        wrong_hello_as: WrongVersion::Major(2),
        delay: 0.1,
        delay_ticks: 2,
        reorder: 0.1,
        duplicate: 0.1,
        blackout: Some(Blackout {
            start_tick: 50,
            ticks: 5,
        }),
    }
}

/// What went out, the counts and the log of one run.
type Run = (Vec<(Direction, Vec<u8>)>, ShimCounts, Vec<LogEntry>);

fn mixed_run(seed: u64) -> Run {
    let mut e = Engine::new(&config(seed, every_fault(), every_fault()));
    let mut wire = Wire::default();
    for k in 0..300 {
        if k % 50 == 0 {
            feed(&mut e, &mut wire, H2B, &hello());
        }
        lockstep(&mut e, &mut wire, k..k + 1);
    }
    let (counts, log) = e.finish();
    (wire.out, counts, log)
}

#[test]
fn one_seed_gives_the_same_log_and_output_twice_and_another_seed_does_not() {
    let (out_a, counts_a, log_a) = mixed_run(42);
    let (out_b, counts_b, log_b) = mixed_run(42);
    assert_eq!(log_a, log_b);
    assert_eq!(out_a, out_b);
    assert_eq!(counts_a, counts_b);
    assert!(
        counts_a.host_to_board.balances() && counts_a.board_to_host.balances(),
        "{counts_a}"
    );
    // Every fault happened at least once in this mix, or the comparison says little.
    for c in [counts_a.host_to_board, counts_a.board_to_host] {
        assert!(
            c.dropped > 0 && c.corrupted > 0 && c.delayed > 0 && c.reordered > 0,
            "{counts_a}"
        );
        assert!(c.duplicated > 0 && c.blacked_out > 0, "{counts_a}");
    }
    assert!(counts_a.host_to_board.wrong_hello > 0, "{counts_a}");
    let (_, _, log_c) = mixed_run(43);
    assert_ne!(log_a, log_c);
}

#[test]
fn a_corrupted_frame_fails_decode_on_its_magic_and_nothing_else_changes() {
    let faults = Faults {
        corrupt: 1.0,
        ..Faults::NONE
    };
    let mut e = Engine::new(&config(3, faults, Faults::NONE));
    let mut wire = Wire::default();
    let original = command(7);
    feed(&mut e, &mut wire, H2B, &original);
    let (_, sent) = &wire.out[0];
    let diff: Vec<usize> = (0..original.len())
        .filter(|&i| sent[i] != original[i])
        .collect();
    assert_eq!(diff.len(), 1);
    let byte = diff[0];
    assert!(byte < 4, "a magic byte: {byte}");
    assert_eq!(sent[byte], !original[byte]);
    assert!(
        matches!(decode(sent), Err(DecodeError::BadMagic { .. })),
        "{:?}",
        decode(sent)
    );
    let (counts, log) = e.finish();
    assert_eq!(counts.host_to_board.corrupted, 1);
    assert_eq!(log[0].action, Action::Corrupted { byte: byte as u8 });
    assert_eq!(log[0].frame_tick, Some(7));
}

#[test]
fn a_delayed_command_reaches_the_board_right_after_the_sample_n_ticks_later() {
    let faults = Faults {
        delay: 1.0,
        delay_ticks: 3,
        ..Faults::NONE
    };
    let mut e = Engine::new(&config(0, faults, Faults::NONE));
    let mut wire = Wire::default();
    lockstep(&mut e, &mut wire, 0..8);
    let mut expected = Vec::new();
    for k in 0..8 {
        expected.push((B2H, "Sample", k));
        if k >= 3 {
            expected.push((H2B, "Command", k - 3));
        }
    }
    assert_eq!(wire.ticks(), expected);
    let (counts, log) = e.finish();
    assert_eq!(counts.host_to_board.delayed, 8);
    assert_eq!(counts.host_to_board.released, 5);
    assert_eq!(
        counts.host_to_board.stranded, 3,
        "commands 5, 6, 7 never came due"
    );
    assert!(counts.host_to_board.balances(), "{counts}");
    let released: Vec<(Option<u32>, Option<u32>)> = log
        .iter()
        .filter(|l| l.action == Action::Released)
        .map(|l| (l.tick, l.frame_tick))
        .collect();
    assert_eq!(
        released,
        (0..5).map(|k| (Some(k + 3), Some(k))).collect::<Vec<_>>()
    );
}

#[test]
fn a_delayed_sample_goes_after_the_sample_it_waited_for() {
    let faults = Faults {
        delay: 1.0,
        delay_ticks: 2,
        ..Faults::NONE
    };
    let mut e = Engine::new(&config(0, Faults::NONE, faults));
    let mut wire = Wire::default();
    for k in 0..6 {
        feed(&mut e, &mut wire, B2H, &sample(k));
    }
    // Every sample is delayed: sample k is released when sample k + 2 has been handled.
    let got: Vec<u32> = wire.ticks().iter().map(|t| t.2).collect();
    assert_eq!(got, vec![0, 1, 2, 3]);
}

#[test]
fn datagrams_delayed_before_the_first_sample_count_from_its_tick() {
    let faults = Faults {
        delay: 1.0,
        delay_ticks: 2,
        ..Faults::NONE
    };
    let mut e = Engine::new(&config(0, faults, Faults::NONE));
    let mut wire = Wire::default();
    feed(&mut e, &mut wire, H2B, &hello());
    for k in 100..103 {
        feed(&mut e, &mut wire, B2H, &sample(k));
    }
    let kinds: Vec<&str> = wire.ticks().iter().map(|t| t.1).collect();
    assert_eq!(kinds, vec!["Sample", "Sample", "Sample", "Hello"]);
}

#[test]
fn reorder_swaps_each_held_datagram_with_the_next() {
    let faults = Faults {
        reorder: 1.0,
        ..Faults::NONE
    };
    let mut e = Engine::new(&config(0, faults, Faults::NONE));
    let mut wire = Wire::default();
    for k in 0..5 {
        feed(&mut e, &mut wire, H2B, &command(k));
    }
    let got: Vec<u32> = wire.ticks().iter().map(|t| t.2).collect();
    assert_eq!(got, vec![1, 0, 3, 2]);
    let (counts, _) = e.finish();
    assert_eq!(counts.host_to_board.reordered, 3);
    assert_eq!(
        counts.host_to_board.stranded, 1,
        "command 4 waited for a fifth"
    );
}

#[test]
fn a_blackout_drops_exactly_its_span_in_its_direction() {
    let b2h = Faults {
        blackout: Some(Blackout {
            start_tick: 20,
            ticks: 10,
        }),
        ..Faults::NONE
    };
    let h2b = Faults {
        blackout: Some(Blackout {
            start_tick: 40,
            ticks: 3,
        }),
        ..Faults::NONE
    };
    let mut e = Engine::new(&config(0, h2b, b2h));
    let mut wire = Wire::default();
    lockstep(&mut e, &mut wire, 0..60);
    let ticks = wire.ticks();
    let samples: Vec<u32> = ticks.iter().filter(|t| t.0 == B2H).map(|t| t.2).collect();
    let commands: Vec<u32> = ticks.iter().filter(|t| t.0 == H2B).map(|t| t.2).collect();
    assert_eq!(
        samples,
        (0..60)
            .filter(|k| !(20..30).contains(k))
            .collect::<Vec<_>>()
    );
    assert_eq!(
        commands,
        (0..60)
            .filter(|k| !(40..43).contains(k))
            .collect::<Vec<_>>()
    );
    let (counts, _) = e.finish();
    assert_eq!(
        (
            counts.board_to_host.blacked_out,
            counts.host_to_board.blacked_out
        ),
        (10, 3)
    );
}

#[test]
fn a_wrong_hello_claims_the_configured_version_and_keeps_its_body() {
    let original = hello();
    for (version, changed) in [
        (WrongVersion::Major(2), 4..5),
        (WrongVersion::SchemaHash(0xDEAD_BEEF), 6..10),
    ] {
        let faults = Faults {
            wrong_hello: 1.0,
            wrong_hello_as: version,
            ..Faults::NONE
        };
        let mut e = Engine::new(&config(0, faults, Faults::NONE));
        let mut wire = Wire::default();
        feed(&mut e, &mut wire, H2B, &original);
        feed(&mut e, &mut wire, H2B, &command(1));
        let sent = &wire.out[0].1;
        for i in 0..original.len() {
            if !changed.contains(&i) {
                assert_eq!(sent[i], original[i], "byte {i} of {version:?}");
            }
        }
        let err = decode(sent).unwrap_err();
        let found = match version {
            WrongVersion::Major(m) => ProtocolId {
                major: m,
                ..ProtocolId::OURS
            },
            WrongVersion::SchemaHash(h) => ProtocolId {
                schema_hash: h,
                ..ProtocolId::OURS
            },
        };
        let expected = match version {
            WrongVersion::Major(_) => DecodeError::MajorMismatch {
                found,
                expected: ProtocolId::OURS,
            },
            WrongVersion::SchemaHash(_) => DecodeError::SchemaMismatch {
                found,
                expected: ProtocolId::OURS,
            },
        };
        assert_eq!(err, expected);
        // Both versions are named in what the board would report.
        let text = err.to_string();
        assert!(text.contains(&format!("{:#010x}", SCHEMA_HASH)), "{text}");
        // Only Hellos are rewritten.
        assert_eq!(wire.out[1].1, command(1));
        let (counts, _) = e.finish();
        assert_eq!(counts.host_to_board.wrong_hello, 1);
    }
}

#[test]
fn duplicates_go_out_back_to_back() {
    let faults = Faults {
        duplicate: 1.0,
        ..Faults::NONE
    };
    let mut e = Engine::new(&config(0, faults, Faults::NONE));
    let mut wire = Wire::default();
    for k in 0..3 {
        feed(&mut e, &mut wire, H2B, &command(k));
    }
    let got: Vec<u32> = wire.ticks().iter().map(|t| t.2).collect();
    assert_eq!(got, vec![0, 0, 1, 1, 2, 2]);
    let (counts, _) = e.finish();
    assert_eq!(
        (
            counts.host_to_board.forwarded,
            counts.host_to_board.duplicated
        ),
        (6, 3)
    );
}

#[test]
fn a_full_delay_queue_drops_and_counts_and_the_log_stays_bounded() {
    let faults = Faults {
        delay: 1.0,
        ..Faults::NONE
    };
    let mut c = config(0, faults, Faults::NONE);
    c.queue_capacity = 2;
    c.log_capacity = 3;
    let mut e = Engine::new(&c);
    let mut wire = Wire::default();
    for k in 0..5 {
        feed(&mut e, &mut wire, H2B, &command(k));
    }
    let (counts, log) = e.finish();
    assert_eq!(
        (
            counts.host_to_board.delayed,
            counts.host_to_board.queue_full
        ),
        (2, 3)
    );
    assert_eq!(counts.host_to_board.stranded, 2);
    assert_eq!(log.len(), 3);
    // 2 delayed, 3 queue full, 2 stranded: 7 actions, 3 logged.
    assert_eq!(counts.log_overflow, 4);
    assert!(counts.host_to_board.balances());
}

#[test]
fn board_datagrams_before_any_host_are_counted_as_no_host() {
    let mut e = Engine::new(&config(0, Faults::NONE, Faults::NONE));
    let mut wire = Wire {
        no_host: true,
        ..Wire::default()
    };
    feed(&mut e, &mut wire, B2H, &sample(1));
    let (counts, log) = e.finish();
    assert_eq!(counts.board_to_host.no_host, 1);
    assert_eq!(log[0].action, Action::NoHost);
    assert!(counts.board_to_host.balances());
}

#[test]
fn a_datagram_longer_than_a_slot_is_sent_on_cut_and_still_refused() {
    let mut e = Engine::new(&config(0, Faults::NONE, Faults::NONE));
    let mut wire = Wire::default();
    let mut long = command(1);
    long.resize(SLOT_LEN, 0);
    feed(&mut e, &mut wire, H2B, &long);
    e.on_datagram(H2B, &long, SLOT_LEN + 100, &mut wire);
    assert_eq!(wire.out[1].1.len(), SLOT_LEN);
    assert!(decode(&wire.out[1].1).is_err());
    let (counts, log) = e.finish();
    assert_eq!(counts.host_to_board.truncated, 1);
    assert!(log.is_empty(), "plain forwards are not logged by default");
}
