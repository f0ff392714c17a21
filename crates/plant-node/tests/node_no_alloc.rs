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

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;

use plant_node::node::{run, ClockMode, RunArgs, WaitMode};
use wire::services::{create_node, instance_services_exist, open_pubsub};
use wire::PositionSample;

mod common;

use common::{serial, unique, Answer, FakeServo};

struct Counting;

/// Allocations with the layout of the transport's per-loan state.
static LOAN_SIZED: AtomicU64 = AtomicU64::new(0);
/// Every other allocation.
static OTHER: AtomicU64 = AtomicU64::new(0);
/// Size and alignment of the last allocation counted (the probe reads it).
static LAST_SIZE: AtomicUsize = AtomicUsize::new(0);
static LAST_ALIGN: AtomicUsize = AtomicUsize::new(0);
/// The transport's per-loan layout, once measured (0: unknown).
static LOAN_SIZE: AtomicUsize = AtomicUsize::new(0);
static LOAN_ALIGN: AtomicUsize = AtomicUsize::new(0);
/// Raised by the fake servo between samples 100 and N/2.
static WINDOW: AtomicBool = AtomicBool::new(false);

thread_local! {
    /// Set on the thread whose allocations count.
    static COUNTED_THREAD: Cell<bool> = const { Cell::new(false) };
}

fn counted(layout: Layout) {
    if WINDOW.load(Ordering::Relaxed) && COUNTED_THREAD.with(|c| c.get()) {
        LAST_SIZE.store(layout.size(), Ordering::Relaxed);
        LAST_ALIGN.store(layout.align(), Ordering::Relaxed);
        if layout.size() == LOAN_SIZE.load(Ordering::Relaxed)
            && layout.align() == LOAN_ALIGN.load(Ordering::Relaxed)
        {
            LOAN_SIZED.fetch_add(1, Ordering::Relaxed);
        } else {
            OTHER.fetch_add(1, Ordering::Relaxed);
        }
    }
}

// SAFETY: forwards to the system allocator; counting touches no allocation.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        counted(layout);
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        counted(layout);
        System.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        counted(Layout::from_size_align_unchecked(new_size, layout.align()));
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn reset_counts() {
    LOAN_SIZED.store(0, Ordering::Relaxed);
    OTHER.store(0, Ordering::Relaxed);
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
    LOAN_SIZE.store(usize::MAX, Ordering::Relaxed);
    reset_counts();
    COUNTED_THREAD.with(|c| c.set(true));
    for _ in 0..100 {
        WINDOW.store(true, Ordering::Relaxed);
        send();
        WINDOW.store(false, Ordering::Relaxed);
        while sub.receive().unwrap().is_some() {}
    }
    COUNTED_THREAD.with(|c| c.set(false));
    let n = OTHER.load(Ordering::Relaxed);
    drop((publ, sub, service, node));
    assert!(!instance_services_exist(&inst));
    assert!(n == 0 || n == 100, "{n} allocations in 100 sends");
    LOAN_SIZE.store(LAST_SIZE.load(Ordering::Relaxed), Ordering::Relaxed);
    LOAN_ALIGN.store(LAST_ALIGN.load(Ordering::Relaxed), Ordering::Relaxed);
    reset_counts();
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
            WINDOW.store(true, Ordering::Relaxed);
        }
        if s.seq >= samples / 2 && c.load(Ordering::Relaxed) == 0 {
            c.store(s.seq, Ordering::Relaxed);
            WINDOW.store(false, Ordering::Relaxed);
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
    reset_counts();
    COUNTED_THREAD.with(|c| c.set(true));
    let summary = run(&opts, &stop);
    COUNTED_THREAD.with(|c| c.set(false));
    WINDOW.store(false, Ordering::Relaxed);
    let (loan_sized, other) = (
        LOAN_SIZED.load(Ordering::Relaxed),
        OTHER.load(Ordering::Relaxed),
    );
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
