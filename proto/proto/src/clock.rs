//! The one clock trait of the fleet: monotonic nanoseconds from an origin of the reader's own.
//! Algorithms take a `&dyn Clock` instead of reading time, so that tests and lockstep runs can
//! hand them a fake one.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// `wall_clock` in nanoseconds since the Unix epoch (truncated to 64 bits), or 1 on a clock
/// set before the epoch: the seq of an operator's goal, and what a seq is measured against.
pub fn unix_ns(wall_clock: SystemTime) -> u64 {
    wall_clock
        .duration_since(UNIX_EPOCH)
        .map_or(1, |since_epoch| since_epoch.as_nanos() as u64)
}

/// Monotonic nanoseconds from an origin of the clock's own.
pub trait Clock: Send + Sync {
    fn now_ns(&self) -> u64;
}

/// [`Clock`] on the standard library's monotonic clock.
#[derive(Clone, Copy, Debug)]
pub struct MonotonicClock {
    origin: Instant,
}

impl MonotonicClock {
    pub fn starting_now() -> Self {
        Self {
            origin: Instant::now(),
        }
    }

    /// The clock's reading at `instant` (0 before the origin).
    pub fn at(&self, instant: Instant) -> u64 {
        u64::try_from(instant.saturating_duration_since(self.origin).as_nanos()).unwrap_or(u64::MAX)
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::starting_now()
    }
}

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        self.at(Instant::now())
    }
}

/// A clock that always reads 0: for runs whose timings do not matter (lockstep simulations,
/// tests), so that their outputs are the same every time.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoClock;

impl Clock for NoClock {
    fn now_ns(&self) -> u64 {
        0
    }
}

/// A clock that advances by a fixed step at every reading: for tests that need durations
/// that are known in advance.
#[derive(Debug, Default)]
pub struct TickingClock {
    next_ns: AtomicU64,
    step_ns: u64,
}

impl TickingClock {
    pub fn new(step_ns: u64) -> Self {
        Self {
            next_ns: AtomicU64::new(0),
            step_ns,
        }
    }
}

impl Clock for TickingClock {
    fn now_ns(&self) -> u64 {
        self.next_ns.fetch_add(self.step_ns, Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clocks_read_as_documented() {
        assert_eq!(NoClock.now_ns(), 0);
        let t = TickingClock::new(1000);
        assert_eq!((t.now_ns(), t.now_ns(), t.now_ns()), (0, 1000, 2000));
        let m = MonotonicClock::starting_now();
        let (a, b) = (m.now_ns(), m.now_ns());
        assert!(b >= a);
    }
}
