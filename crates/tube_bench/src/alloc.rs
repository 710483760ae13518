//! A global allocator that counts live heap bytes, so the memory column is
//! measured from the real allocations, not estimated.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Wraps the system allocator and tracks live and peak bytes.
pub struct CountingAllocator;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static COUNT: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // (Const-initialised, no destructor: safe to touch from the allocator.)
    static THREAD_COUNT: Cell<usize> = const { Cell::new(0) };
}

fn count_one() {
    COUNT.fetch_add(1, Ordering::Relaxed);
    // (During a thread's teardown the slot may be gone: not counted there.)
    let _ = THREAD_COUNT.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            LIVE.fetch_add(layout.size(), Ordering::Relaxed);
            count_one();
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            LIVE.fetch_add(layout.size(), Ordering::Relaxed);
            count_one();
        }
        p
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
            LIVE.fetch_add(new_size, Ordering::Relaxed);
            count_one();
        }
        p
    }
}

/// Live heap bytes right now (0 unless [`CountingAllocator`] is the global allocator).
pub fn live_bytes() -> usize {
    LIVE.load(Ordering::Relaxed)
}

/// Allocations (and reallocations) made so far.
pub fn allocations() -> usize {
    COUNT.load(Ordering::Relaxed)
}

/// Allocations (and reallocations) made so far by this thread (what a
/// test of one thread's code counts: the test harness's own threads
/// allocate too, when the machine is loaded).
pub fn thread_allocations() -> usize {
    THREAD_COUNT.try_with(Cell::get).unwrap_or(0)
}

/// Bytes that `build` leaves allocated in what it returns (counted while the
/// result is alive), and the result.
pub fn measure_held<T>(build: impl FnOnce() -> T) -> (usize, T) {
    let before = live_bytes();
    let value = build();
    let after = live_bytes();
    (after.saturating_sub(before), value)
}
