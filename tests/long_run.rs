//! A long run: 10^6 control steps of a small system with the dense QP back-end and
//! digital observers (certified zero-order hold), the plant integrated here by RK4. No
//! value becomes non-finite, nothing is allocated over the loop (a counting global
//! allocator in this test binary), and the step time `t0 + k T` taken from the index is
//! the controller's `last().t` exactly at `k = 10^6`.

use std::alloc::{GlobalAlloc, Layout, System as SystemAlloc};
use std::sync::atomic::{AtomicUsize, Ordering};

use drcbf::decide::qp::QpBackend;
use drcbf::estimate::sampled::Intersample;
use drcbf::prelude::*;

/// Counts allocations (and reallocations) of this test binary.
struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { SystemAlloc.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { SystemAlloc.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { SystemAlloc.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

mod cart;
use cart::Cart;

#[test]
fn a_million_steps_without_nan_allocation_or_time_drift() {
    const STEPS: u64 = 1_000_000;
    let (t0, sample_time) = (0.25, 1e-3);
    // |nu_p| = |v| <= 2 (the input bound keeps it there), |nu_p'| = |a| <= 4.
    let wind = ChannelSpec::bounds(&[0.1, 0.2, 0.4])
        .poles(&[-20.0, -30.0])
        .intersample(Intersample::zero_order_hold(2.0, 4.0).expect("valid"));
    let mut ctl = Controller::builder(Cart)
        .barrier(Cart::WALL, &[3.0, 3.0])
        .observers(ObserverUpdate::ZeroOrderHold)
        .disturbance(Cart::W, wind)
        .input_bounds(Cart::A, -4.0, 4.0)
        .qp_backend(QpBackend::Dense)
        .sample_time(sample_time)
        .build()
        .expect("builds");
    let mut x = [0.0, 0.0];
    ctl.start(t0, &x).expect("starts");
    let d = |t: f64| 0.1 * (0.7 * t).sin();
    // A reference that pushes to the wall and back, so the barrier row switches on and off.
    let mut u_ref = [0.0];
    let rate = |t: f64, x: &[f64; 2], u: f64| [x[1] + d(t), u];
    let h = sample_time;
    let mut min_barrier = f64::INFINITY;
    let mut fallbacks = 0u64;
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for k in 0..=STEPS {
        let t = t0 + k as f64 * sample_time;
        u_ref[0] = if (k / 5000) % 2 == 0 { 2.0 } else { -2.0 } - x[1];
        let result = ctl.step_with_reference(t, &x, &u_ref).expect("steps");
        let u = result.u[0];
        assert!(u.is_finite() && result.slack.is_finite(), "k = {k}");
        if !result.status.is_solved() {
            fallbacks += 1;
        }
        min_barrier = min_barrier.min(1.0 - x[0]);
        // RK4 of the plant over the sample, the input held.
        let k1 = rate(t, &x, u);
        let y = [x[0] + 0.5 * h * k1[0], x[1] + 0.5 * h * k1[1]];
        let k2 = rate(t + 0.5 * h, &y, u);
        let y = [x[0] + 0.5 * h * k2[0], x[1] + 0.5 * h * k2[1]];
        let k3 = rate(t + 0.5 * h, &y, u);
        let y = [x[0] + h * k3[0], x[1] + h * k3[1]];
        let k4 = rate(t + h, &y, u);
        for i in 0..2 {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        assert!(x.iter().all(|v| v.is_finite()), "k = {k}: {x:?}");
    }
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert_eq!(allocations, 0, "allocations over {STEPS} steps");
    // The last step's time is the one computed from the index, to the bit.
    assert_eq!(ctl.last().t, t0 + STEPS as f64 * sample_time);
    assert_eq!(ctl.counts().steps, STEPS + 1);
    assert_eq!(fallbacks, 0);
    assert!(!ctl.estimator().assumption_violated());
    assert!(
        min_barrier > 0.0,
        "the wall is never reached: {min_barrier}"
    );
    // The observer still estimates the disturbance after 1000 s.
    let est = ctl.estimator().estimates();
    let t_end = ctl.last().t;
    assert!((est.estimate(0, 0) - d(t_end)).abs() <= est.bound(0, 0));
}
