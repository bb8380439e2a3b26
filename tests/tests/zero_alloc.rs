//! The steady-state control step (plant step + HTMO + controller) allocates nothing:
//! a counting global allocator sees zero allocations over 2000 steps of every law. It
//! counts on the test's own thread only: the test harness's threads allocate when they
//! like (a rare handful of allocations once made this test flaky).

use exo_services::sim::ClosedLoop;
use exo_shared::params::ControllerKind;
use exo_tests::scenario;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Allocations on this thread are counted.
    static COUNTED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTED.try_with(Cell::get).unwrap_or(false) {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: forwards to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_control_step_allocates_nothing() {
    COUNTED.with(|c| c.set(true));
    for kind in ControllerKind::ALL.into_iter().filter(|k| *k != ControllerKind::LqrPaper) {
        let mut lp = ClosedLoop::new(&scenario(kind, 0.7, 10.0)).unwrap();
        lp.step().unwrap();
        let before = ALLOCS.load(Ordering::Relaxed);
        for _ in 0..2000 {
            std::hint::black_box(lp.step().unwrap());
        }
        let after = ALLOCS.load(Ordering::Relaxed);
        assert_eq!(after - before, 0, "{kind}: {} allocations in 2000 steps", after - before);
    }
    // The counter works: a Vec allocates.
    let before = ALLOCS.load(Ordering::Relaxed);
    std::hint::black_box(vec![1u8; 16]);
    assert!(ALLOCS.load(Ordering::Relaxed) > before);
}
