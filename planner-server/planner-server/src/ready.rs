//! The planners' work queue: robots with a scan to plan, in the order their scans came
//! (their deadlines come in the same order), each robot at most once (the caller sees to
//! that: a robot's newer scan replaces its waiting one), so that the queue never holds more
//! than the fleet and memory stays flat under any load.
//!
//! A robot whose scan must wait a little (its odometry has not caught up yet) is deferred
//! to an instant; a planner that finds nothing ready sleeps until the next deferred instant
//! or the next push.
//!
//! Each entry carries when its robot was last served (a planning thread took its scan).
//! When the queue is full, a robot that has waited clearly longer may take the place of the
//! queued robot served most recently ([`ReadyQueue::rescue`]): past capacity the
//! answers go round the fleet instead of to whichever robots' scans happen to land while the
//! door is open, and the queue stays as long as it was.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::Instant;

/// How much longer ago than a queued robot a robot must have been served to take its place
/// in a full queue ([`ReadyQueue::rescue`]): half a scan period at 10 Hz. Each displacement
/// sheds a received scan, so robots served at about the same time do not displace each
/// other.
pub const FAIR_MARGIN_NS: u64 = 50_000_000;

#[derive(Debug)]
struct Inner<T> {
    /// Items with their `served_ns`, in the order they came.
    ready: VecDeque<(T, u64)>,
    deferred: Vec<(Instant, T)>,
    closed: bool,
}

/// A blocking multi-consumer queue with deferral.
#[derive(Debug)]
pub struct ReadyQueue<T> {
    inner: Mutex<Inner<T>>,
    wake: Condvar,
}

impl<T> Default for ReadyQueue<T> {
    fn default() -> Self {
        Self {
            inner: Mutex::new(Inner {
                ready: VecDeque::new(),
                deferred: Vec::new(),
                closed: false,
            }),
            wake: Condvar::new(),
        }
    }
}

impl<T> ReadyQueue<T> {
    fn lock(&self) -> MutexGuard<'_, Inner<T>> {
        // A planner that panicked left the queue itself consistent: go on.
        self.inner
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Queues `item` behind those already waiting; `served_ns` is when its robot was last
    /// served (any clock the caller keeps to; 0: never).
    pub fn push(&self, item: T, served_ns: u64) {
        self.lock().ready.push_back((item, served_ns));
        self.wake.notify_one();
    }

    /// For a full queue: if a waiting item was served more than `margin_ns` after
    /// `served_ns`, the most recently served of them leaves the queue and is returned,
    /// and `item` is queued at the back instead (the queue keeps its length). Else `item` is
    /// handed back, not queued.
    fn push_in_place_of(&self, item: T, served_ns: u64, margin_ns: u64) -> Result<T, T> {
        let mut inner = self.lock();
        let latest = inner
            .ready
            .iter()
            .enumerate()
            .max_by_key(|(_, (_, at))| *at)
            .filter(|(_, (_, at))| *at > served_ns.saturating_add(margin_ns))
            .map(|(k, _)| k);
        let Some(k) = latest else {
            return Err(item);
        };
        let (out, _) = inner.ready.remove(k).expect("an index the queue just gave");
        inner.ready.push_back((item, served_ns));
        drop(inner);
        self.wake.notify_one();
        Ok(out)
    }

    /// The full door's rule: an item whose robot has gone unserved for at least `after_ns`
    /// at `now_ns` takes the place of the item served most recently, if that one was served
    /// more than [`FAIR_MARGIN_NS`] later (see `push_in_place_of`); any other item
    /// is handed back, not queued.
    pub fn rescue(&self, item: T, served_ns: u64, now_ns: u64, after_ns: u64) -> Result<T, T> {
        if now_ns.saturating_sub(served_ns) < after_ns {
            return Err(item);
        }
        self.push_in_place_of(item, served_ns, FAIR_MARGIN_NS)
    }

    /// Queues `item` again once `until` has come.
    pub fn defer(&self, item: T, until: Instant) {
        self.lock().deferred.push((until, item));
        self.wake.notify_one();
    }

    /// How many items are ready now (deferred ones not counted).
    pub fn ready_len(&self) -> usize {
        self.lock().ready.len()
    }

    /// Wakes every waiting [`pop`](Self::pop) with `None`, now and from now on.
    pub fn close(&self) {
        self.lock().closed = true;
        self.wake.notify_all();
    }

    /// The next item, waiting for one; `None` once closed.
    pub fn pop(&self) -> Option<T> {
        let mut inner = self.lock();
        loop {
            if inner.closed {
                return None;
            }
            let now = Instant::now();
            // Deferred items whose time has come go ahead of those pushed meanwhile: their
            // scans are the older.
            if let Some(k) = inner.deferred.iter().position(|(at, _)| *at <= now) {
                return Some(inner.deferred.swap_remove(k).1);
            }
            if let Some((item, _)) = inner.ready.pop_front() {
                return Some(item);
            }
            let next = inner.deferred.iter().map(|(at, _)| *at).min();
            inner = match next {
                Some(at) => {
                    self.wake
                        .wait_timeout(inner, at.saturating_duration_since(now))
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .0
                }
                None => self
                    .wake
                    .wait(inner)
                    .unwrap_or_else(std::sync::PoisonError::into_inner),
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::time::Duration;

    #[test]
    fn items_come_in_order_and_deferred_ones_when_due() {
        let q = ReadyQueue::default();
        q.push(1, 0);
        q.push(2, 0);
        q.defer(0, Instant::now() + Duration::from_millis(30));
        assert_eq!(q.ready_len(), 2);
        assert_eq!(q.pop(), Some(1));
        assert_eq!(q.pop(), Some(2));
        let t = Instant::now();
        assert_eq!(q.pop(), Some(0), "waits for the deferred one");
        assert!(t.elapsed() >= Duration::from_millis(20));
    }

    #[test]
    fn a_waiting_pop_wakes_on_a_push_and_on_close() {
        let q = Arc::new(ReadyQueue::default());
        let (popped, first) = std::sync::mpsc::channel();
        let consumer = {
            let q = q.clone();
            std::thread::spawn(move || {
                let _ = popped.send(q.pop());
                q.pop()
            })
        };
        // Most likely the consumer is asleep in `pop` by now; if not, it finds 7 at once.
        std::thread::sleep(Duration::from_millis(20));
        q.push(7, 0);
        let first = first
            .recv_timeout(Duration::from_secs(10))
            .expect("the push wakes the waiting pop");
        assert_eq!(first, Some(7));
        // The queue is empty now: the consumer's second pop waits (or is about to), and
        // closing must end it either way.
        q.close();
        let second = consumer.join().expect("consumer");
        assert_eq!(second, None);
    }

    #[test]
    fn a_robot_long_unserved_takes_the_place_of_the_one_served_last() {
        let q = ReadyQueue::default();
        q.push("a", 300);
        q.push("b", 900);
        q.push("c", 500);
        // Served at 850: within the margin of b's 900, so nobody is displaced.
        assert_eq!(q.push_in_place_of("d", 850, 100), Err("d"));
        // Served at 100: b, served last, leaves; d joins at the back.
        assert_eq!(q.push_in_place_of("d", 100, 100), Ok("b"));
        assert_eq!(q.ready_len(), 3);
        // Never served (0): c (500) is now the most recent, then a.
        assert_eq!(q.push_in_place_of("e", 0, 100), Ok("c"));
        assert_eq!(q.push_in_place_of("f", 0, 100), Ok("a"));
        // Only robots served no later than f remain: f cannot displace them.
        assert_eq!(q.push_in_place_of("g", 0, 100), Err("g"));
        let order: Vec<_> =
            std::iter::from_fn(|| (q.ready_len() > 0).then(|| q.pop()).flatten()).collect();
        assert_eq!(order, ["d", "e", "f"], "arrival order is kept");
        let empty: ReadyQueue<&str> = ReadyQueue::default();
        assert_eq!(empty.push_in_place_of("x", 0, 0), Err("x"));
    }

    /// The longest any of 40 robots goes unserved over 10 s, when they arrive in a fixed
    /// order (one every 2.5 ms, 10 Hz each) at twice the rate scans are served (one every
    /// 5 ms) through a door that holds 4: `rescue_after_ns` None is a door that only sheds
    /// when full.
    fn longest_gap_ns(rescue_after_ns: Option<u64>) -> u64 {
        const ROBOTS: usize = 40;
        const TICK_NS: u64 = 2_500_000;
        const END_NS: u64 = 10_000_000_000;
        const CAPACITY: usize = 4;
        let q = ReadyQueue::default();
        let (mut queued, mut served) = ([false; ROBOTS], [0u64; ROBOTS]);
        let mut longest_ns = 0;
        for tick in 0..END_NS / TICK_NS {
            let now_ns = tick * TICK_NS;
            if tick % 2 == 0 && q.ready_len() > 0 {
                let n: usize = q.pop().expect("an item is ready");
                queued[n] = false;
                longest_ns = longest_ns.max(now_ns - served[n]);
                served[n] = now_ns.max(1);
            }
            let n = tick as usize % ROBOTS;
            if queued[n] {
                continue;
            }
            if q.ready_len() < CAPACITY {
                q.push(n, served[n]);
                queued[n] = true;
            } else if let Some(after_ns) = rescue_after_ns {
                if let Ok(out) = q.rescue(n, served[n], now_ns, after_ns) {
                    queued[out] = false;
                    queued[n] = true;
                }
            }
        }
        served.iter().fold(longest_ns, |m, &at| m.max(END_NS - at))
    }

    #[test]
    fn past_capacity_the_rescue_keeps_every_robot_served() {
        // Shedding alone locks onto the arrival order: every freed place goes to the robot
        // that arrives right after a scan is served, always the same half of the fleet.
        let shedding_ns = longest_gap_ns(None);
        assert!(shedding_ns >= 9_000_000_000, "{shedding_ns} ns");
        // With the rescue at 150 ms every robot is served within the rescue time, a period
        // and the queue's wait.
        let rescued_ns = longest_gap_ns(Some(150_000_000));
        assert!(rescued_ns <= 300_000_000, "{rescued_ns} ns");
    }
}
