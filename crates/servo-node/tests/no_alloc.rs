//! A step allocates nothing: a counting global allocator around seeks and steps.
//! (Its own test binary, so no other test allocates concurrently.)

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use servo_node::{Controller, ControllerConfig, Mode};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steps_seeks_and_resets_allocate_nothing() {
    for mode in [Mode::Proposed, Mode::Conventional, Mode::VcmOnly] {
        let cfg = ControllerConfig {
            mode,
            ..ControllerConfig::default()
        };
        let mut ctl = Controller::new(&cfg).unwrap();
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        let mut acc = 0.0;
        for k in 0..2000 {
            if k % 400 == 10 {
                ctl.seek((k / 400) as f64 * 3.0 - 4.0).unwrap();
            }
            let y = 0.001 * (k % 97) as f64;
            let out = ctl.step(y);
            acc += out.u_vcm_v + out.u_pzt_v;
        }
        ctl.reset();
        ctl.set_gamma_override(Some(1.0));
        acc += ctl.step(0.1).u_pzt_v;
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        assert!(acc.is_finite());
        // The counter works: a heap allocation right after is seen.
        let v = std::hint::black_box(vec![acc; 4]);
        assert!(ALLOCATIONS.load(Ordering::SeqCst) > after && v.len() == 4);
        assert_eq!(
            after - before,
            0,
            "{mode:?}: {} allocations",
            after - before
        );
    }
}
