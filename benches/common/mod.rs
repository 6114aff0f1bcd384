//! The thread-CPU-time measurement of the benches.
//!
//! [`ThreadCpuTime`] is a criterion [`Measurement`] read from `CLOCK_THREAD_CPUTIME_ID`:
//! the CPU time the benchmarking thread used, which leaves out the time it waited for a
//! core while other processes ran on a shared machine (wall-clock benches on a loaded
//! two-core machine come out several times slower and scattered). Values are nanoseconds,
//! formatted like criterion's wall times.

use criterion::measurement::{Measurement, ValueFormatter, WallTime};

/// The benchmarking thread's CPU time.
pub struct ThreadCpuTime;

/// Criterion's own duration formatter (values in nanoseconds).
static WALL: WallTime = WallTime;

/// The thread's CPU time in nanoseconds (0 if the clock is unavailable).
fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the call only writes it.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0;
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

impl Measurement for ThreadCpuTime {
    type Intermediate = u64;
    type Value = u64;

    fn start(&self) -> u64 {
        now_ns()
    }

    fn end(&self, start: u64) -> u64 {
        now_ns().saturating_sub(start)
    }

    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }

    fn zero(&self) -> u64 {
        0
    }

    fn to_f64(&self, value: &u64) -> f64 {
        *value as f64
    }

    fn formatter(&self) -> &dyn ValueFormatter {
        WALL.formatter()
    }
}

/// Criterion measuring by [`ThreadCpuTime`].
pub fn cpu_criterion() -> criterion::Criterion<ThreadCpuTime> {
    criterion::Criterion::default().with_measurement(ThreadCpuTime)
}
