//! The real-time clock over loopback with a busy-polling host: the run completes and
//! every tick is accounted for (no bound on the misses: the machine decides those).

use crate::rig::{command_for, Rig};
use board_emu::{BoardClock, BoardConfig, Outcome};
use dsa_protocol::Message;

#[test]
fn a_short_realtime_run_completes_with_every_tick_answered_missed_or_priming() {
    const N: u64 = 8_000; // 0.2 s at 40 kHz
    let config = BoardConfig {
        clock: BoardClock::Realtime,
        samples: Some(N),
        ..BoardConfig::default()
    };
    let mut rig = Rig::start("realtime", config);
    rig.hello_arm(3);
    let mut n = 0u64;
    let mut buf = [0u8; dsa_protocol::MAX_FRAME_LEN];
    let mut out = [0u8; dsa_protocol::MAX_FRAME_LEN];
    while !rig.finished() {
        // Busy-poll, as a real-time host does.
        let Some((len, _)) = rig.host.recv(&mut buf).unwrap() else {
            std::hint::spin_loop();
            continue;
        };
        if let Ok(Message::Sample(s)) = dsa_protocol::decode(&buf[..len]).map(|f| f.message) {
            let c = command_for(&s, n);
            rig.host
                .send_frame(&dsa_protocol::Frame::new(c), &mut out, rig.board)
                .unwrap();
            n += 1;
        }
    }
    let (summary, rows) = rig.finish();
    assert_eq!(summary.outcome, Outcome::Completed);
    assert_eq!(summary.ticks, N);
    assert_eq!(
        summary.ticks,
        summary.answered + summary.missed + summary.priming
    );
    assert_eq!(summary.priming, 3);
    assert_eq!(rows.len() as u64, N);
    assert_eq!(
        rows.iter().map(|r| u64::from(r.miss)).sum::<u64>(),
        summary.missed
    );
    assert_eq!(rows.last().unwrap().misses_total, summary.missed);
    println!(
        "realtime: {} ticks, {} answered, {} missed, {} late, {} unexpected, {} withheld, faults {:?}",
        summary.ticks, summary.answered, summary.missed, summary.late, summary.unexpected, summary.board.withheld, summary.faults
    );
}
