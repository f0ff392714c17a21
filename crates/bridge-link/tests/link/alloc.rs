//! Nothing allocates per datagram: a counting global allocator for this test binary,
//! counting only on threads that ask for it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::Duration;

use bridge_link::{PinFilter, Verdict};
use dsa_protocol::{Frame, MAX_FRAME_LEN};

use crate::rig::{loopback, sample, WATCHDOG};

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards every call unchanged to the system allocator; counting touches only
// const thread-locals, never the heap.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.try_with(Cell::get).unwrap_or(false) {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.try_with(Cell::get).unwrap_or(false) {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn sending_receiving_decoding_and_classifying_allocate_nothing() {
    let a = loopback();
    let b = loopback();
    let mut filter = PinFilter::new();
    filter.arm(a.local_addr(), 9);
    let frames: Vec<Frame> = (0..200).map(|k| Frame::new(sample(k))).collect();
    let mut out = [0u8; MAX_FRAME_LEN];
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut accepted = 0u32;
    COUNTING.with(|c| c.set(true));
    for frame in &frames {
        a.send_frame(frame, &mut out, b.local_addr()).unwrap();
        // Loopback delivers at once in practice; poll for it rather than assume.
        let start = std::time::Instant::now();
        loop {
            assert!(
                start.elapsed() < WATCHDOG,
                "watchdog: a datagram never came"
            );
            if let Some((len, from)) = b.recv(&mut buf).unwrap() {
                if let Verdict::Accepted(_) = filter.classify_received(&buf, len, from) {
                    accepted += 1;
                }
                break;
            }
            b.wait_readable(Duration::from_millis(50)).unwrap();
        }
    }
    COUNTING.with(|c| c.set(false));
    assert_eq!(accepted, 200);
    assert_eq!(
        COUNT.with(Cell::get),
        0,
        "allocations while moving 200 datagrams"
    );
}
