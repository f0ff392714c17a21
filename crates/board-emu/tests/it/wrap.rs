//! Ticks wrap at u32::MAX: the board's ticks and the commands' ticks cross it and the
//! commands still act at their ticks.

use crate::rig::{answer_all, in_process, physics, virtual_config, Rig};
use dsa_protocol::messages::STATUS_APPLIED_VALID;

#[test]
fn commands_across_the_tick_wrap_still_act_at_their_ticks() {
    const N: u64 = 20;
    const D: u16 = 3;
    let mut config = virtual_config(N);
    config.first_tick = u32::MAX - 5;
    let mut rig = Rig::start("wrap", config);
    rig.hello_arm(D);
    let samples = answer_all(&mut rig);
    let (summary, rows) = rig.finish();
    let ticks: Vec<u32> = samples.iter().map(|s| s.tick).collect();
    let want: Vec<u32> = (0..N as u32)
        .map(|k| (u32::MAX - 5).wrapping_add(k))
        .collect();
    assert_eq!(ticks, want);
    assert!(ticks.contains(&u32::MAX) && ticks.contains(&0));
    // Sample k names the command applied at tick k − 1, the one for tick k − 1 − D.
    for (k, s) in samples.iter().enumerate().skip(usize::from(D) + 1) {
        assert_ne!(s.status & STATUS_APPLIED_VALID, 0, "sample {k}");
        assert_eq!(
            s.last_tick_applied,
            want[k - 1 - usize::from(D)],
            "sample {k}"
        );
    }
    let oracle = in_process(D.into(), N);
    for (k, (got, w)) in rows.iter().zip(&oracle).enumerate() {
        assert_eq!(physics(got), physics(w), "tick {k} differs");
    }
    assert_eq!(
        (summary.answered, summary.late, summary.unexpected),
        (N - 3, 0, 0)
    );
    assert_eq!(summary.first_tick, u32::MAX - 5);
}
