//! The loop allocates nothing of its own: `plant_node::node::run` in this process,
//! against the fake servo, with an allocator that counts the allocations of the plant's
//! thread. Setup and teardown do not depend on the run length, so a run of 20300 ticks
//! may make more allocations than a run of 300 only by what the transport itself makes per
//! tick: iceoryx2 0.10 allocates one small shared state (an `Rc`) per loaned sample, and
//! the plant loans two per tick (the sample and the truth). The test measures that
//! per-loan cost in this process and allows it; a single allocation of our own per tick
//! would add 20000. Setup varies by a little (creating a node lists every node of the
//! machine, and other tests run beside this one): [`SETUP_SLACK`] covers that. In
//! lockstep and realtime, spinning and waiting on events.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use plant_node::node::{run, ClockMode, RunLength, RunOptions, WaitMode};
use wire::services::{create_node, instance_services_exist, open_pubsub};
use wire::PositionSample;

mod common;

use common::{serial, unique, Answer, FakeServo};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn counted() {
    if COUNTING.with(|c| c.get()) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: forwards to the system allocator; counting touches no allocation.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        counted();
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        counted();
        System.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        counted();
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by this thread during one plant run of `samples` ticks.
fn allocations_of_a_run(clock: ClockMode, wait: WaitMode, samples: u64) -> u64 {
    let inst = unique("noalloc");
    // Every 10th sample unanswered in realtime: the miss path runs too.
    let servo = FakeServo::start(&inst, move |s| {
        if clock == ClockMode::Realtime && s.seq % 10 == 3 {
            Answer::Skip
        } else {
            Answer::Send(0.001 * (s.seq % 17) as f64, 0.0)
        }
    });
    let mut opts = RunOptions::new(inst.clone());
    opts.clock = clock;
    opts.wait = wait;
    opts.length = RunLength::Samples(samples);
    let stop = AtomicBool::new(false);
    ALLOCATIONS.store(0, Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    let summary = run(&opts, &stop);
    COUNTING.with(|c| c.set(false));
    let n = ALLOCATIONS.load(Ordering::Relaxed);
    let summary = summary.unwrap();
    servo.join();
    assert_eq!(summary.ticks, samples);
    assert_eq!(summary.ticks, summary.answered + summary.missed);
    if clock == ClockMode::Lockstep {
        assert_eq!(summary.answered, samples);
    } else {
        assert!(summary.missed >= samples / 10, "{summary:?}");
    }
    assert!(!instance_services_exist(&inst));
    n
}

/// Allocations iceoryx2 makes for one loan + send, measured on a private service.
fn allocations_per_send() -> u64 {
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
        while sub.receive().unwrap().is_some() {}
    };
    for _ in 0..10 {
        send();
    }
    COUNTING.with(|c| c.set(true));
    ALLOCATIONS.store(0, Ordering::Relaxed);
    for _ in 0..100 {
        publ.loan_uninit()
            .unwrap()
            .write_payload(PositionSample::default())
            .send()
            .unwrap();
        COUNTING.with(|c| c.set(false));
        while sub.receive().unwrap().is_some() {}
        COUNTING.with(|c| c.set(true));
    }
    COUNTING.with(|c| c.set(false));
    let n = ALLOCATIONS.load(Ordering::Relaxed);
    drop((publ, sub, service, node));
    assert_eq!(n % 100, 0, "{n} allocations in 100 sends");
    n / 100
}

/// Extra ticks of the long run.
const EXTRA_TICKS: u64 = 20_000;
/// How much setup and teardown may vary between two runs, allocations.
const SETUP_SLACK: u64 = 1_000;

#[test]
fn no_tick_allocates_more_than_the_transport_does() {
    let _serial = serial();
    let per_send = allocations_per_send();
    assert!(
        per_send <= 1,
        "iceoryx2 now allocates {per_send} times per loan"
    );
    for (clock, wait) in [
        (ClockMode::Lockstep, WaitMode::Spin),
        (ClockMode::Lockstep, WaitMode::Event),
        (ClockMode::Realtime, WaitMode::Spin),
        (ClockMode::Realtime, WaitMode::Event),
    ] {
        // A first run warms what iceoryx2 sets up once per process.
        allocations_of_a_run(clock, wait, 100);
        let short = allocations_of_a_run(clock, wait, 300);
        let long = allocations_of_a_run(clock, wait, 300 + EXTRA_TICKS);
        assert!(short > 0, "the counter counts nothing");
        let transport = 2 * EXTRA_TICKS * per_send;
        assert!(
            long.abs_diff(short + transport) <= SETUP_SLACK,
            "{clock:?}/{wait:?}: 300 ticks made {short} allocations, {} made {long}; \
             the transport accounts for {transport} ({per_send} per sent message, two per tick)",
            300 + EXTRA_TICKS
        );
        eprintln!("{clock:?}/{wait:?}: {short} vs {long} allocations, transport {transport}");
    }
}
