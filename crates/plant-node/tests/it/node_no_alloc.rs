//! The loop allocates nothing of its own: `plant_node::node::run` in this process, against
//! the fake servo, with an allocator that counts the allocations of the plant's thread
//! while the servo has seen sample 100 and not yet sample N/2 (setup and teardown fall
//! outside that window: the run goes on for N/2 more samples, so even a servo that lags
//! far behind closes the window before the plant tears down).
//!
//! The transport is not free of allocations: iceoryx2 0.10 allocates one small shared
//! state (an `Rc`) per loaned sample, and the plant loans two per tick (the sample and the
//! truth). The test measures the layout of that allocation on a private service first,
//! then requires that every allocation of the window has that layout (none of ours), and
//! in lockstep, where the window is exact, that there are exactly two per tick (a tick at
//! either edge of the window may fall in or out). In lockstep and realtime, spinning and
//! waiting on events.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use test_support::alloc;

use loop_ipc::services::{create_node, instance_services_exist, open_pubsub};
use plant_node::node::{run, ClockMode, RunArgs, WaitMode};
use wire::PositionSample;

use crate::common::{serial, unique, Answer, FakeServo};

test_support::count_allocations!();

/// Allocations with the layout of the transport's per-loan state, and the others.
fn counts() -> (u64, u64) {
    let watched = alloc::watched();
    (watched, alloc::allocations() - watched)
}

/// Measures, on a private service, how many allocations one loan + send makes and their
/// layout; records the layout in `LOAN_SIZE`/`LOAN_ALIGN`. Returns the count per send.
fn measure_the_transport() -> u64 {
    let inst = unique("loan");
    let node = create_node("probe", &inst).unwrap();
    let service = open_pubsub::<PositionSample>(&node, &inst).unwrap();
    let sub = service
        .subscriber_builder()
        .buffer_size(16)
        .create()
        .unwrap();
    let publ = service.publisher_builder().create().unwrap();
    let send = || {
        publ.loan_uninit()
            .unwrap()
            .write_payload(PositionSample::default())
            .send()
            .unwrap();
    };
    for _ in 0..10 {
        send();
        while sub.receive().unwrap().is_some() {}
    }
    alloc::watch_layout(usize::MAX, 0);
    alloc::reset();
    alloc::count_this_thread(true);
    for _ in 0..100 {
        alloc::set_counting(true);
        send();
        alloc::set_counting(false);
        while sub.receive().unwrap().is_some() {}
    }
    alloc::count_this_thread(false);
    let n = alloc::allocations();
    drop((publ, sub, service, node));
    assert!(!instance_services_exist(&inst));
    assert!(n == 0 || n == 100, "{n} allocations in 100 sends");
    let (size, align) = alloc::last_layout();
    alloc::watch_layout(size, align);
    alloc::reset();
    n / 100
}

struct Window {
    /// Allocations with the transport's per-loan layout.
    loan_sized: u64,
    /// Every other allocation.
    other: u64,
    /// Samples from the servo's view of the window's start to its end.
    ticks: u64,
}

/// The plant's thread allocations over the window of one run.
fn allocations_in_the_loop(clock: ClockMode, wait: WaitMode, samples: u64) -> Window {
    let inst = unique("noalloc");
    // The window opens at the first sample the servo sees from 100 on and closes at the
    // first from N/2 on (in realtime a servo that fell behind may skip samples).
    let (opened, closed) = (Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)));
    let (o, c) = (opened.clone(), closed.clone());
    let servo = FakeServo::start(&inst, move |s| {
        if s.seq >= 100 && o.load(Ordering::Relaxed) == 0 {
            o.store(s.seq, Ordering::Relaxed);
            alloc::set_counting(true);
        }
        if s.seq >= samples / 2 && c.load(Ordering::Relaxed) == 0 {
            c.store(s.seq, Ordering::Relaxed);
            alloc::set_counting(false);
        }
        // Every 10th sample unanswered in realtime: the miss path runs too.
        if clock == ClockMode::Realtime && s.seq % 10 == 3 {
            Answer::Skip
        } else {
            Answer::Send(0.001 * (s.seq % 17) as f64, 0.0)
        }
    });
    let mut opts = RunArgs::new(inst.clone());
    opts.clock = clock;
    opts.wait = wait;
    opts.samples = Some(samples);
    let stop = AtomicBool::new(false);
    alloc::reset();
    alloc::count_this_thread(true);
    let summary = run(&opts, &stop);
    alloc::count_this_thread(false);
    alloc::set_counting(false);
    let (loan_sized, other) = counts();
    let summary = summary.unwrap();
    servo.join();
    assert_eq!(summary.ticks, samples);
    assert_eq!(summary.ticks, summary.answered + summary.missed);
    if clock == ClockMode::Lockstep {
        assert_eq!(summary.answered, samples);
    } else {
        assert!(summary.missed >= samples / 10, "{summary:?}");
    }
    let (opened, closed) = (
        opened.load(Ordering::Relaxed),
        closed.load(Ordering::Relaxed),
    );
    assert!(
        opened >= 100 && closed > opened,
        "window {opened}..{closed}"
    );
    assert!(!instance_services_exist(&inst));
    Window {
        loan_sized,
        other,
        ticks: closed - opened,
    }
}

#[test]
fn no_tick_allocates_more_than_the_transport_does() {
    let _serial = serial();
    let per_send = measure_the_transport();
    for (clock, wait) in [
        (ClockMode::Lockstep, WaitMode::Spin),
        (ClockMode::Lockstep, WaitMode::Event),
        (ClockMode::Realtime, WaitMode::Spin),
        (ClockMode::Realtime, WaitMode::Event),
    ] {
        let w = allocations_in_the_loop(clock, wait, 10_000);
        eprintln!(
            "{clock:?}/{wait:?}: {} transport-sized and {} other allocations in about {} ticks",
            w.loan_sized, w.other, w.ticks
        );
        assert_eq!(w.other, 0, "{clock:?}/{wait:?}: the loop allocated");
        if clock == ClockMode::Lockstep {
            // Exact window: two loans per tick, give or take the ticks at its edges.
            let transport = 2 * per_send * w.ticks;
            assert!(
                w.loan_sized.abs_diff(transport) <= 4 * per_send,
                "{clock:?}/{wait:?}: {} per-loan allocations in {} ticks, expected {transport}",
                w.loan_sized,
                w.ticks
            );
        } else {
            assert_eq!(w.loan_sized > 0, per_send > 0, "the window saw no send");
        }
    }
}
