//! The per-step path allocates nothing once the controller is built: counted with a
//! global allocator that tallies every allocation of this test binary.
//!
//! One allocation per QP solve remains, inside Clarabel 0.11: its solve timers rebuild a
//! nested `HashMap` of sub-timers on every call (`Timers::reset_timer` clears the map and
//! the first `start_subtimer` of the new child allocates). Everything of this crate on
//! the step path (observers, bounds, derivative split, rows, QP data) allocates nothing;
//! the test pins both facts.

mod common;

use common::{Cart, controller};
use drcbf_core::derive::Derivation;
use drcbf_core::estimate::Estimates;
use std::alloc::{GlobalAlloc, Layout, System as SystemAlloc};
use std::cell::Cell;

struct Counting;

thread_local! {
    /// Allocations made by this thread (tests run on several threads at once).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: the slot may be gone while the thread shuts down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { SystemAlloc.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { SystemAlloc.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { SystemAlloc.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_during(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

#[test]
fn derivative_split_allocates_nothing() {
    let mut d = Derivation::new(&Cart).unwrap();
    let mut est = Estimates::new(1, 2);
    est.set(0, 0, 0.2, 0.1);
    d.evaluate_all(&Cart, &[0.1, 0.2], &est).unwrap();
    let n = allocations_during(|| {
        for k in 0..100 {
            let x = [0.1 + 0.001 * k as f64, 0.2];
            d.evaluate_all(&Cart, &x, &est).unwrap();
        }
    });
    assert_eq!(n, 0);
}

#[test]
fn control_step_allocates_only_inside_the_qp_solver() {
    for kind in ["observer", "zoh", "foh", "worst", "nominal"] {
        let mut c = controller(kind);
        c.start(0.0, &[0.0, 0.0]).unwrap();
        c.step(0.0, &[0.0, 0.0]).unwrap();
        let n = allocations_during(|| {
            for k in 1..200 {
                let x = [0.004 * k as f64, 0.3];
                c.step(0.01 * k as f64, &x).unwrap();
            }
        });
        // Exactly the one allocation of Clarabel's timers per solve, nothing else.
        assert_eq!(n, 199, "{kind}: {n} allocations in 199 steps");
    }
}
