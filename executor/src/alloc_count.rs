//! A counting global allocator: the instrument behind the claim that no cycle allocates.
//!
//! A test or a benchmark installs it with
//! `#[global_allocator] static GLOBAL: executor::alloc_count::Counting = executor::alloc_count::Counting;`
//! and reads [`allocations`] around the code it measures while [`set_counting`] is on.
//! Counting is per thread: only the thread that turned it on is counted, so that the threads
//! beside the loop (the telemetry drain, a simulator or a planner in the same test process)
//! allocate freely. When counting is off it costs one thread-local read per allocation.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

thread_local! {
    // const-initialised and without a destructor: reading it never allocates, also while a
    // thread is being torn down
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}
static ALLOCS: AtomicU64 = AtomicU64::new(0);

fn counting() -> bool {
    COUNTING.try_with(Cell::get).unwrap_or(false)
}

/// The system allocator, counting allocations and reallocations while counting is on.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counting;

/// Counts one allocation if counting is on for the calling thread (also used by
/// [`crate::rt_alloc::RtPool`] for what it hands to the system allocator).
pub(crate) fn note() {
    if counting() {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
    }
}

/// Turns counting on or off for the calling thread.
pub fn set_counting(on: bool) {
    COUNTING.with(|c| c.set(on));
}

/// Allocations and reallocations counted so far (every thread's counted allocations).
pub fn allocations() -> u64 {
    ALLOCS.load(Ordering::SeqCst)
}

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: forwarded to the system allocator with the caller's layout.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded to the system allocator with the caller's pointer and layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: forwarded to the system allocator with the caller's arguments.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}
