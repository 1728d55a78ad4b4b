//! The planners' work queue: robots with a scan to plan, in the order their scans came
//! (their deadlines come in the same order), each robot at most once (the caller sees to
//! that: a robot's newer scan replaces its waiting one), so that the queue never holds more
//! than the fleet and memory stays flat under any load.
//!
//! A robot whose scan must wait a little (its odometry has not caught up yet) is deferred
//! to an instant; a planner that finds nothing ready sleeps until the next deferred instant
//! or the next push.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::Instant;

#[derive(Debug)]
struct Inner<T> {
    ready: VecDeque<T>,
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

    /// Queues `item` behind those already waiting.
    pub fn push(&self, item: T) {
        self.lock().ready.push_back(item);
        self.wake.notify_one();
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
            if let Some(item) = inner.ready.pop_front() {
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
        q.push(1);
        q.push(2);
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
        let consumer = {
            let q = q.clone();
            std::thread::spawn(move || (q.pop(), q.pop()))
        };
        std::thread::sleep(Duration::from_millis(20));
        q.push(7);
        std::thread::sleep(Duration::from_millis(20));
        q.close();
        let (first, second) = consumer.join().expect("consumer");
        assert_eq!(first, Some(7));
        assert_eq!(second, None);
    }
}
