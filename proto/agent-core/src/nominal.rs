//! Filter mode on the robot: the nominal commands of whatever drives it (Nav2's controller, a
//! joystick), from any source, the newest judged fresh on the robot's own clock and passed on
//! with each scan, so that the planner answers with the safe command closest to it.
//!
//! Pure: times come in as arguments, robot clock, ns.

use proto::msg::{self, NominalCommand};
use std::collections::VecDeque;

/// How many scans' nominals are remembered for the latency of their answers (a second of
/// scans at 5 Hz and then some: answers come within the deadline, 150 ms).
const SENT_KEPT: usize = 16;

/// A nominal command as a source handed it over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NominalReading {
    pub v_mps: f64,
    pub omega_radps: f64,
    /// When it reached the agent (or the driver), robot clock, ns.
    pub received_ns: u64,
}

/// The newest nominal command a driver's own side received, and how many it has received:
/// the agent takes it as arrived when the count changes (at its loop turn, so within one
/// control period, 10 ms at 100 Hz, of its arrival).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriverNominal {
    pub count: u64,
    pub v_mps: f64,
    pub omega_radps: f64,
}

/// What the agent did with nominal commands.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct NominalStats {
    /// Taken as the newest.
    pub received: u64,
    /// Refused: undecodable, another robot's, not finite, or older than one already taken.
    pub refused: u64,
    /// Scans sent with a stop for a nominal because none had come within the timeout.
    pub stale_scans: u64,
}

/// The newest nominal, and which scans carried which.
#[derive(Debug)]
pub struct NominalInbox {
    timeout_ns: u64,
    newest: Option<NominalReading>,
    /// The newest `seq` taken from the Zenoh key, and when.
    frame_seq: Option<(u64, u64)>,
    /// `(scan seq, when its nominal arrived)`, for the nominal-to-base latency.
    sent: VecDeque<(u64, u64)>,
    stats: NominalStats,
}

impl NominalInbox {
    /// A nominal older than `timeout_ns` when a scan goes out is a stop.
    pub fn new(timeout_ns: u64) -> Self {
        Self {
            timeout_ns,
            newest: None,
            frame_seq: None,
            sent: VecDeque::with_capacity(SENT_KEPT),
            stats: NominalStats::default(),
        }
    }

    pub fn stats(&self) -> NominalStats {
        self.stats
    }

    /// A frame from the robot's `nominal` key, for `robot`, at `now_ns`. Taken when its seq
    /// is above the last one taken, or when that one is older than the timeout (a sender that
    /// restarted and counts from 0 again is followed once its old commands are stale anyway).
    pub fn offer_frame(&mut self, frame: &NominalCommand, robot: &proto::RobotId, now_ns: u64) {
        let finite = frame.v_mps.is_finite() && frame.omega_radps.is_finite();
        let newer = self.frame_seq.is_none_or(|(seq, at_ns)| {
            frame.seq > seq || now_ns.saturating_sub(at_ns) > self.timeout_ns
        });
        if &frame.robot != robot || !finite || !newer {
            self.stats.refused += 1;
            return;
        }
        self.frame_seq = Some((frame.seq, now_ns));
        self.take(NominalReading {
            v_mps: frame.v_mps,
            omega_radps: frame.omega_radps,
            received_ns: now_ns,
        });
    }

    /// A nominal from the robot's own driver (the ROS 2 driver's `cmd_vel_in`): taken when it
    /// arrived after the newest held.
    pub fn offer_reading(&mut self, reading: NominalReading) {
        if !(reading.v_mps.is_finite() && reading.omega_radps.is_finite()) {
            self.stats.refused += 1;
            return;
        }
        if self
            .newest
            .is_none_or(|n| reading.received_ns > n.received_ns)
        {
            self.take(reading);
        }
    }

    /// A frame on the `nominal` key that did not decode as a nominal command.
    pub fn note_undecodable(&mut self) {
        self.stats.refused += 1;
    }

    fn take(&mut self, reading: NominalReading) {
        self.newest = Some(reading);
        self.stats.received += 1;
    }

    /// The nominal scan `scan_seq` carries, sent at `now_ns`: the newest, or a stop when it
    /// is older than the timeout or none came.
    pub fn for_scan(&mut self, scan_seq: u64, now_ns: u64) -> msg::Nominal {
        let fresh = self
            .newest
            .filter(|n| now_ns.saturating_sub(n.received_ns) <= self.timeout_ns);
        let age_ns = self
            .newest
            .map_or(u64::MAX, |n| now_ns.saturating_sub(n.received_ns));
        match fresh {
            Some(n) => {
                if self.sent.len() == SENT_KEPT {
                    self.sent.pop_front();
                }
                self.sent.push_back((scan_seq, n.received_ns));
                msg::Nominal {
                    v_mps: n.v_mps,
                    omega_radps: n.omega_radps,
                    age_ns,
                }
            }
            None => {
                self.stats.stale_scans += 1;
                msg::Nominal {
                    v_mps: 0.0,
                    omega_radps: 0.0,
                    age_ns,
                }
            }
        }
    }

    /// The answer to scan `scan_seq` was applied at `now_ns`: how long since the nominal it
    /// carried reached the agent, if it carried a fresh one.
    pub fn applied(&self, scan_seq: u64, now_ns: u64) -> Option<u64> {
        self.sent
            .iter()
            .rev()
            .find(|(seq, _)| *seq == scan_seq)
            .map(|(_, received_ns)| now_ns.saturating_sub(*received_ns))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::RobotId;

    const MS: u64 = 1_000_000;

    fn frame(robot: &str, seq: u64, v: f64) -> NominalCommand {
        NominalCommand {
            robot: RobotId::new(robot).expect("id"),
            seq,
            v_mps: v,
            omega_radps: 0.5 * v,
        }
    }

    #[test]
    fn the_newest_fresh_nominal_travels_and_a_stale_one_is_a_stop() {
        let me = RobotId::new("r1").expect("id");
        let mut inbox = NominalInbox::new(500 * MS);
        // None yet: a stop, of unknown age.
        let n = inbox.for_scan(0, 100 * MS);
        assert_eq!((n.v_mps, n.omega_radps, n.age_ns), (0.0, 0.0, u64::MAX));
        inbox.offer_frame(&frame("r1", 5, 0.1), &me, 200 * MS);
        let n = inbox.for_scan(1, 300 * MS);
        assert_eq!((n.v_mps, n.omega_radps, n.age_ns), (0.1, 0.05, 100 * MS));
        assert_eq!(inbox.applied(1, 350 * MS), Some(150 * MS));
        // Older seqs, other robots and non-finite values are refused.
        inbox.offer_frame(&frame("r1", 4, 0.2), &me, 310 * MS);
        inbox.offer_frame(&frame("r2", 9, 0.2), &me, 310 * MS);
        inbox.offer_frame(&frame("r1", 9, f64::NAN), &me, 310 * MS);
        assert_eq!(inbox.stats().refused, 3);
        // 600 ms after it came the nominal is stale: a stop, and its answer has no latency.
        let n = inbox.for_scan(2, 800 * MS);
        assert_eq!((n.v_mps, n.omega_radps, n.age_ns), (0.0, 0.0, 600 * MS));
        assert_eq!(inbox.stats().stale_scans, 2);
        assert_eq!(inbox.applied(2, 850 * MS), None);
        // A sender that restarted at seq 0 is followed once the old seq is stale.
        inbox.offer_frame(&frame("r1", 0, 0.15), &me, 900 * MS);
        assert_eq!(inbox.for_scan(3, 950 * MS).v_mps, 0.15);
    }

    #[test]
    fn the_later_arrival_wins_between_the_driver_and_the_key() {
        let me = RobotId::new("r1").expect("id");
        let mut inbox = NominalInbox::new(500 * MS);
        inbox.offer_frame(&frame("r1", 1, 0.1), &me, 100 * MS);
        inbox.offer_reading(NominalReading {
            v_mps: -0.05,
            omega_radps: 0.0,
            received_ns: 150 * MS,
        });
        assert_eq!(inbox.for_scan(0, 160 * MS).v_mps, -0.05);
        // The driver's same reading again, polled at the next turn, changes nothing.
        inbox.offer_reading(NominalReading {
            v_mps: -0.05,
            omega_radps: 0.0,
            received_ns: 150 * MS,
        });
        assert_eq!(inbox.stats().received, 2);
        inbox.offer_frame(&frame("r1", 2, 0.2), &me, 170 * MS);
        assert_eq!(inbox.for_scan(1, 180 * MS).v_mps, 0.2);
    }
}
