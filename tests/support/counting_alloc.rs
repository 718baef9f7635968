//! A counting global allocator for the allocation tests (each its own test binary, so
//! no other test shares it): counts allocations, reallocations and frees made on the
//! watching thread while it watches.

// Each test binary includes this file and uses part of it.
#![allow(dead_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static WATCH: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // try_with: the allocator may run during thread teardown.
    let _ = WATCH.try_with(|w| {
        if w.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

/// Forwards to the system allocator and counts.
pub struct Counting;

// SAFETY: forwards to the system allocator; only counts (thread-local, no allocation).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note();
        // SAFETY: same layout contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        note();
        // SAFETY: `p` came from `System.alloc` with `l`.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        note();
        // SAFETY: as for `GlobalAlloc::realloc`.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Start or stop counting on this thread.
pub fn watch(on: bool) {
    WATCH.with(|w| w.set(on));
}

/// Allocator calls counted on this thread so far, and reset the count.
pub fn take_count() -> u64 {
    COUNT.with(|c| c.replace(0))
}

/// Run `f` watched: its result and the allocator calls it made on this thread.
pub fn watched<T>(f: impl FnOnce() -> T) -> (T, u64) {
    take_count();
    watch(true);
    let r = f();
    watch(false);
    (r, take_count())
}

/// The counter counts: one watched allocation (and its free) is seen.
pub fn self_check() {
    let ((), n) = watched(|| drop(std::hint::black_box(Vec::<u8>::with_capacity(16))));
    assert_eq!(
        n, 2,
        "the counting allocator saw {n} calls for one allocation and free"
    );
}
