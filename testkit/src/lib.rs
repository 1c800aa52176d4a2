//! Test support shared by the workspace's crates (a dev-dependency only).
//!
//! [`CountingAllocator`] backs the "hot paths never allocate" tests. It counts only on the
//! thread that asked ([`count_allocations`]): the test harness's own threads allocate while a
//! test runs (bookkeeping, output capture), and counting them made those tests fail at random
//! on a loaded machine.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    // `None`: this thread is not counting.
    static COUNT: Cell<Option<u64>> = const { Cell::new(None) };
}

/// A global allocator that forwards to [`System`] and counts the allocations (alloc,
/// alloc_zeroed, realloc) made by a thread inside [`count_allocations`].
///
/// ```ignore
/// #[global_allocator]
/// static ALLOCATOR: arm_testkit::CountingAllocator = arm_testkit::CountingAllocator;
/// ```
pub struct CountingAllocator;

fn tally() {
    // `try_with`: the allocator may run while this thread's locals are being torn down.
    let _ = COUNT.try_with(|c| {
        if let Some(n) = c.get() {
            c.set(Some(n + 1));
        }
    });
}

// SAFETY: every call is forwarded unchanged to the system allocator; counting touches only
// a const-initialised thread-local `Cell`, which never allocates.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        tally();
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        tally();
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        tally();
        // SAFETY: `ptr` came from `System` with this layout.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` and returns its result with the number of heap allocations this thread made
/// meanwhile (0 unless [`CountingAllocator`] is the binary's global allocator). Nested calls
/// count into the innermost one.
pub fn count_allocations<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let outer = COUNT.with(|c| c.replace(Some(0)));
    let r = f();
    let n = COUNT.with(|c| c.replace(outer)).unwrap_or(0);
    (r, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static ALLOCATOR: CountingAllocator = CountingAllocator;

    #[test]
    fn counts_this_threads_allocations_and_not_another_threads() {
        let ((), n) = count_allocations(|| {
            let v: Vec<u8> = Vec::with_capacity(16);
            std::hint::black_box(v);
        });
        assert_eq!(n, 1);
        let other = std::thread::spawn(|| {
            for _ in 0..100 {
                std::hint::black_box(Box::new(1u64));
            }
        });
        let (_, n) = count_allocations(|| {
            std::thread::sleep(std::time::Duration::from_millis(20));
        });
        other.join().unwrap();
        assert_eq!(n, 0);
        let (_, n) = count_allocations(|| std::hint::black_box(1 + 1));
        assert_eq!(n, 0);
    }
}
