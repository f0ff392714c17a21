//! The virtual clock in lockstep with a scripted host equals the drive run in process,
//! to the bit, in every physics column of truth.csv.

use crate::rig::{answer_all, in_process, physics, virtual_config, Rig};

fn bit_identical_for(d: u16) {
    const N: u64 = 600;
    let mut rig = Rig::start("lockstep", virtual_config(N));
    rig.hello_arm(d);
    let samples = answer_all(&mut rig);
    let (summary, rows) = rig.finish();
    assert_eq!(samples.len() as u64, N);
    let oracle = in_process(d.into(), N);
    assert_eq!(rows.len(), oracle.len());
    for (k, (got, want)) in rows.iter().zip(&oracle).enumerate() {
        assert_eq!(physics(got), physics(want), "D = {d}: tick {k} differs");
    }
    // What the host saw is what the drive measured.
    for (s, t) in samples.iter().zip(&rows) {
        assert_eq!(s.y_meas_um.to_bits(), t.y_meas_um.to_bits());
    }
    assert_eq!(
        (
            summary.ticks,
            summary.answered,
            summary.missed,
            summary.priming
        ),
        (N, N - u64::from(d), 0, u64::from(d))
    );
    assert!(summary.faults.is_empty(), "{:?}", summary.faults);
}

#[test]
fn lockstep_without_link_delay_is_bit_identical_to_the_in_process_drive() {
    bit_identical_for(0);
}

#[test]
fn lockstep_with_a_link_delay_of_three_is_bit_identical_to_the_in_process_drive() {
    bit_identical_for(3);
}
