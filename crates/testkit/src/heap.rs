//! Peak heap of a closure, for the tests that bound what a reader allocates.
//!
//! A test binary installs the counting allocator itself (a `#[global_allocator]` is
//! per binary):
//!
//! ```text
//! #[global_allocator]
//! static ALLOC: sibap_testkit::heap::Counting = sibap_testkit::heap::Counting;
//! ```
//!
//! then measures with [`peak_of`], one measurement at a time ([`SERIAL`]): the
//! counters are global. `realloc` counts as the growth it asks for (the allocator may
//! move the block, but only the larger of the two sizes is live once it returns).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

/// Lock it around a measurement: tests run on several threads.
pub static SERIAL: Mutex<()> = Mutex::new(());

fn grow(by: usize) {
    let now = CURRENT.fetch_add(by, Ordering::Relaxed) + by;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

/// The system allocator, counting the bytes live and their peak.
pub struct Counting;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        grow(l.size());
        System.alloc(l)
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        grow(l.size());
        System.alloc_zeroed(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        CURRENT.fetch_sub(l.size(), Ordering::Relaxed);
        System.dealloc(p, l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        if new > l.size() {
            grow(new - l.size());
        } else {
            CURRENT.fetch_sub(l.size() - new, Ordering::Relaxed);
        }
        System.realloc(p, l, new)
    }
}

/// Peak heap `f` adds above what was live when it started (its result included).
/// Meaningful only in a binary whose global allocator is [`Counting`].
pub fn peak_of<T>(f: impl FnOnce() -> T) -> (usize, T) {
    let base = CURRENT.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let out = f();
    (PEAK.load(Ordering::Relaxed) - base, out)
}
