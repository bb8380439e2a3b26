//! A counting global allocator: the proof that a hot loop allocates nothing.
//!
//! Each binary installs it once:
//! ```no_run
//! #[global_allocator]
//! static ALLOC: exo_shared::alloc::CountingAllocator = exo_shared::alloc::CountingAllocator;
//! # fn main() {}
//! ```
//! and its loop thread brackets the steady-state step with [`set_thread_hot`]`(true)` …
//! `(false)`. [`hot_allocations`] then counts every allocation and reallocation made inside
//! such a section, on any thread, since process start; the loop reports it at a low rate and a
//! test asserts it stays 0 over N steps. Deallocations are not counted (freeing what start-up
//! allocated is no allocation), nor is anything on threads that are not marked hot.
//!
//! The cost per allocation is one relaxed atomic increment, one thread-local read and, when
//! hot, a second increment; it forwards everything to [`std::alloc::System`].

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

/// Allocator that forwards to [`System`] and counts allocations, in total and in hot sections.
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAllocator;

static TOTAL: AtomicU64 = AtomicU64::new(0);
static HOT: AtomicU64 = AtomicU64::new(0);
static IPC: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // Set while the thread is inside an iceoryx2 call (see `ipc_section`).
    static IN_IPC: Cell<bool> = const { Cell::new(false) };
    // Const-initialised and without Drop: a plain `#[thread_local]` slot, so reading it from
    // inside the allocator neither allocates nor registers a destructor, and it stays readable
    // while the thread is torn down.
    static THREAD_HOT: Cell<bool> = const { Cell::new(false) };
}

/// Marks (`true`) or unmarks (`false`) the calling thread as being in its hot section; every
/// allocation it makes while marked counts in [`hot_allocations`]. Allocates nothing.
#[inline]
pub fn set_thread_hot(on: bool) {
    THREAD_HOT.with(|h| h.set(on));
}

/// Whether the calling thread is marked hot.
#[inline]
pub fn thread_is_hot() -> bool {
    THREAD_HOT.try_with(Cell::get).unwrap_or(false)
}

/// Allocations and reallocations made by threads while marked hot, since process start.
/// 0 unless [`CountingAllocator`] is the global allocator.
pub fn hot_allocations() -> u64 {
    HOT.load(Ordering::Relaxed)
}

/// All allocations and reallocations since process start, on every thread.
/// 0 unless [`CountingAllocator`] is the global allocator.
pub fn total_allocations() -> u64 {
    TOTAL.load(Ordering::Relaxed)
}

/// Allocations made inside iceoryx2 calls ([`ipc_section`]) by hot threads.
///
/// iceoryx2 0.10.0 allocates one small `Rc` per loaned sample
/// (`SampleMutUninit::new` → `ChunkMutSharedState::new` → `SingleThreaded::new` →
/// `Rc::new`, from its allocator integration, PR #1833) and frees it when the sample
/// is sent: exactly one allocation per publication, served by the C library's
/// per-thread cache. It is counted here, apart from the project's own code.
pub fn ipc_allocations() -> u64 {
    IPC.load(Ordering::Relaxed)
}

/// Runs `f` (an iceoryx2 call) with its allocations attributed to
/// [`ipc_allocations`] instead of [`hot_allocations`].
#[inline]
pub fn ipc_section<R>(f: impl FnOnce() -> R) -> R {
    let _ = IN_IPC.try_with(|c| c.set(true));
    let r = f();
    let _ = IN_IPC.try_with(|c| c.set(false));
    r
}

#[inline]
fn count() {
    TOTAL.fetch_add(1, Ordering::Relaxed);
    if thread_is_hot() {
        if IN_IPC.try_with(Cell::get).unwrap_or(false) {
            IPC.fetch_add(1, Ordering::Relaxed);
        } else {
            HOT.fetch_add(1, Ordering::Relaxed);
        }
    }
}

// SAFETY: every method forwards to `System` with the caller's arguments unchanged, so the
// GlobalAlloc contract holds as it does for `System`; the counting touches only atomics and a
// const thread-local, neither of which allocates or unwinds.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller upholds `alloc`'s contract (non-zero size), passed on unchanged.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: as for `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: the caller guarantees `ptr` came from this allocator (hence from `System`)
        // with `layout`, and that `new_size` is valid; passed on unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller guarantees `ptr` came from this allocator (hence from `System`)
        // with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hot_mark_is_per_thread() {
        set_thread_hot(true);
        assert!(thread_is_hot());
        assert!(!std::thread::spawn(thread_is_hot).join().unwrap());
        set_thread_hot(false);
        assert!(!thread_is_hot());
    }
}
