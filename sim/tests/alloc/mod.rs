//! A counting global allocator for the no-allocation tests of the simulator and the daemon.
//!
//! It counts per thread: only what the thread under test allocates is charged to it. A process-wide
//! counter also charges the test harness's own threads (output capture, the runner waiting on its
//! channel), which allocate at times of their own — on a loaded two-core CI machine such a counter
//! saw 4 allocations during 5000 physics steps that allocated nothing.
//!
//! Use it with `#[path]` from another crate's tests, and install it in the test binary:
//! `#[global_allocator] static GLOBAL: Counting = Counting;`.

#![allow(unsafe_code)] // a global allocator is unsafe by definition; it only counts and forwards
#![allow(dead_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    // const-initialised and without a destructor: safe to touch from inside the allocator.
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

/// Forwards every call to the system allocator and counts allocations and reallocations of the
/// calling thread.
pub struct Counting;

fn count() {
    // `try_with`: during thread teardown the slot may be gone; such an allocation is not counted.
    let _ = ALLOCS.try_with(|n| n.set(n.get() + 1));
}

// SAFETY: forwards every call unchanged to the system allocator.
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

/// Allocations (and reallocations) made so far by the calling thread.
pub fn allocations() -> usize {
    ALLOCS.with(Cell::get)
}

/// How many allocations `f` made on the calling thread, and its result.
pub fn counting<T>(f: impl FnOnce() -> T) -> (usize, T) {
    let before = allocations();
    let out = f();
    (allocations() - before, out)
}

/// Panics unless the counter sees an allocation: the allocator is installed.
pub fn assert_installed() {
    let (n, _) = counting(|| std::hint::black_box(vec![1u8; 16]));
    assert!(n > 0, "the counting allocator is in effect");
}
