//! A counting global allocator: it forwards to the system allocator and counts the
//! allocations (and reallocations) made while counting is on, on the threads that
//! count: every thread ([`count_all_threads`]), or only those that said so
//! ([`count_this_thread`]). One layout can be watched ([`watch_layout`]), so that a test
//! can tell the transport's per-loan allocation from any other.
//!
//! Install it in a test binary (one per binary, as Rust allows one global allocator):
//!
//! ```ignore
//! test_support::count_allocations!();
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

static ENABLED: AtomicBool = AtomicBool::new(false);
static ALL_THREADS: AtomicBool = AtomicBool::new(false);
static TOTAL: AtomicU64 = AtomicU64::new(0);
static WATCHED: AtomicU64 = AtomicU64::new(0);
static WATCH_SIZE: AtomicUsize = AtomicUsize::new(usize::MAX);
static WATCH_ALIGN: AtomicUsize = AtomicUsize::new(0);
static LAST_SIZE: AtomicUsize = AtomicUsize::new(0);
static LAST_ALIGN: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static THIS_THREAD: Cell<bool> = const { Cell::new(false) };
    static THIS_THREAD_COUNT: Cell<u64> = const { Cell::new(0) };
}

/// The counting allocator (see the [module documentation](self)).
pub struct CountingAlloc;

#[inline]
fn count(layout: Layout) {
    if !ENABLED.load(Ordering::Relaxed) {
        return;
    }
    // `try_with`: a thread-local that is being destroyed counts as not marked.
    let here =
        ALL_THREADS.load(Ordering::Relaxed) || THIS_THREAD.try_with(|c| c.get()).unwrap_or(false);
    if !here {
        return;
    }
    TOTAL.fetch_add(1, Ordering::Relaxed);
    let _ = THIS_THREAD_COUNT.try_with(|c| c.set(c.get() + 1));
    LAST_SIZE.store(layout.size(), Ordering::Relaxed);
    LAST_ALIGN.store(layout.align(), Ordering::Relaxed);
    if layout.size() == WATCH_SIZE.load(Ordering::Relaxed)
        && layout.align() == WATCH_ALIGN.load(Ordering::Relaxed)
    {
        WATCHED.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator; counting touches
// only atomics and a const thread-local, never the heap.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count(layout);
        // SAFETY: forwarded unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count(layout);
        // SAFETY: forwarded unchanged.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: `new_size` is valid for `layout.align()`, as realloc's contract says.
        count(unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) });
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Installs [`CountingAlloc`] as the test binary's global allocator.
#[macro_export]
macro_rules! count_allocations {
    () => {
        #[global_allocator]
        static COUNTING_ALLOCATOR: $crate::alloc::CountingAlloc = $crate::alloc::CountingAlloc;
    };
}

/// Turns counting on or off (off by default), for the threads that count.
pub fn set_counting(on: bool) {
    ENABLED.store(on, Ordering::SeqCst);
}

/// Counts every thread's allocations (else only those of marked threads).
pub fn count_all_threads(on: bool) {
    ALL_THREADS.store(on, Ordering::SeqCst);
}

/// Marks (or unmarks) the calling thread as one whose allocations count.
pub fn count_this_thread(on: bool) {
    THIS_THREAD.with(|c| c.set(on));
}

/// Sets both counters to 0.
pub fn reset() {
    TOTAL.store(0, Ordering::SeqCst);
    WATCHED.store(0, Ordering::SeqCst);
}

/// Allocations counted on the calling thread since it started (never reset: take
/// differences). Tests of one binary run on threads of their own at the same time, so a
/// test that measures its own thread reads this, not the global [`allocations`].
pub fn thread_allocations() -> u64 {
    THIS_THREAD_COUNT.with(|c| c.get())
}

/// Allocations counted (on every counting thread) since the last [`reset`].
pub fn allocations() -> u64 {
    TOTAL.load(Ordering::SeqCst)
}

/// Watches allocations of exactly this size and alignment ([`watched`]).
pub fn watch_layout(size: usize, align: usize) {
    WATCH_SIZE.store(size, Ordering::SeqCst);
    WATCH_ALIGN.store(align, Ordering::SeqCst);
}

/// Counted allocations with the watched layout, since the last [`reset`].
pub fn watched() -> u64 {
    WATCHED.load(Ordering::SeqCst)
}

/// Size and alignment of the last allocation counted.
pub fn last_layout() -> (usize, usize) {
    (
        LAST_SIZE.load(Ordering::SeqCst),
        LAST_ALIGN.load(Ordering::SeqCst),
    )
}
