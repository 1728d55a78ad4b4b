//! The agent's safety rule for commands, pure and clocked from outside: a command is applied
//! only if it is for this robot, arrives before its deadline and answers a newer scan than
//! the last one applied; it is held for at most the hold time, then the robot stops until a
//! fresh command arrives. Nothing from the network can keep a robot moving longer than that.

use proto::msg::Command;
use proto::RobotId;

/// What the gate did with a command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Applied,
    /// Arrived after its deadline.
    Late,
    /// Answers an older scan than the command being held.
    Stale,
    /// Answers the same scan as the command being held.
    Duplicate,
    /// Addressed to another robot.
    WrongRobot,
    /// A velocity that is not finite.
    Invalid,
}

/// Counts of everything the gate saw, for logs and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct GateStats {
    pub applied: u64,
    pub late: u64,
    pub stale: u64,
    pub duplicate: u64,
    pub wrong_robot: u64,
    pub invalid: u64,
    /// Frames that did not decode as a command.
    pub undecodable: u64,
    /// Times the hold ran out and the robot was stopped.
    pub watchdog_stops: u64,
}

impl GateStats {
    /// Every command not applied.
    pub fn rejected(&self) -> u64 {
        self.late + self.stale + self.duplicate + self.wrong_robot + self.invalid + self.undecodable
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Held {
    scan_seq: u64,
    v_mps: f64,
    omega_radps: f64,
    until_ns: u64,
}

/// The command gate of one robot.
#[derive(Clone, Debug)]
pub struct CommandGate {
    robot: RobotId,
    hold_ns: u64,
    last_applied_seq: Option<u64>,
    held: Option<Held>,
    /// Robot-clock time the last watchdog stop took effect.
    last_stop_ns: Option<u64>,
    stats: GateStats,
}

impl CommandGate {
    pub fn new(robot: RobotId, hold_ns: u64) -> Self {
        Self {
            robot,
            hold_ns,
            last_applied_seq: None,
            held: None,
            last_stop_ns: None,
            stats: GateStats::default(),
        }
    }

    /// Judges `cmd`, arrived at `now_ns` on the robot's clock.
    pub fn offer(&mut self, cmd: &Command, now_ns: u64) -> Verdict {
        let verdict = if cmd.robot != self.robot {
            Verdict::WrongRobot
        } else if !(cmd.v_mps.is_finite() && cmd.omega_radps.is_finite()) {
            Verdict::Invalid
        } else if now_ns > cmd.deadline_ns {
            Verdict::Late
        } else {
            match self.last_applied_seq {
                Some(seq) if cmd.scan_seq == seq => Verdict::Duplicate,
                Some(seq) if cmd.scan_seq < seq => Verdict::Stale,
                _ => Verdict::Applied,
            }
        };
        let counter = match verdict {
            Verdict::Applied => &mut self.stats.applied,
            Verdict::Late => &mut self.stats.late,
            Verdict::Stale => &mut self.stats.stale,
            Verdict::Duplicate => &mut self.stats.duplicate,
            Verdict::WrongRobot => &mut self.stats.wrong_robot,
            Verdict::Invalid => &mut self.stats.invalid,
        };
        *counter += 1;
        if verdict == Verdict::Applied {
            self.last_applied_seq = Some(cmd.scan_seq);
            self.held = Some(Held {
                scan_seq: cmd.scan_seq,
                v_mps: cmd.v_mps,
                omega_radps: cmd.omega_radps,
                until_ns: now_ns.saturating_add(self.hold_ns),
            });
        }
        verdict
    }

    /// Counts a frame on the command key that was not a command.
    pub fn note_undecodable(&mut self) {
        self.stats.undecodable += 1;
    }

    /// The velocity to drive at `now_ns`: the held command, or zero once its hold is over.
    pub fn velocity(&mut self, now_ns: u64) -> (f64, f64) {
        match self.held {
            Some(h) if now_ns < h.until_ns => (h.v_mps, h.omega_radps),
            Some(_) => {
                self.held = None;
                self.stats.watchdog_stops += 1;
                self.last_stop_ns = Some(now_ns);
                (0.0, 0.0)
            }
            None => (0.0, 0.0),
        }
    }

    /// When the last watchdog stop was commanded (robot clock): the first call of
    /// [`Self::velocity`] after the hold ran out.
    pub fn last_stop_ns(&self) -> Option<u64> {
        self.last_stop_ns
    }

    pub fn stats(&self) -> GateStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const MS: u64 = 1_000_000;

    fn robot() -> RobotId {
        RobotId::new("tb3_0").expect("valid id")
    }

    fn cmd(seq: u64, deadline_ns: u64, v: f64) -> Command {
        Command {
            robot: robot(),
            scan_seq: seq,
            scan_stamp_ns: 0,
            deadline_ns,
            v_mps: v,
            omega_radps: 0.5,
        }
    }

    #[test]
    fn applies_fresh_commands_and_stops_after_the_hold() {
        let mut gate = CommandGate::new(robot(), 300 * MS);
        assert_eq!(gate.velocity(0), (0.0, 0.0));
        assert_eq!(
            gate.offer(&cmd(1, 100 * MS, 0.2), 10 * MS),
            Verdict::Applied
        );
        assert_eq!(gate.velocity(309 * MS), (0.2, 0.5));
        assert_eq!(gate.velocity(310 * MS), (0.0, 0.0));
        assert_eq!(gate.stats().watchdog_stops, 1);
        assert_eq!(gate.last_stop_ns(), Some(310 * MS));
        // Stopped until a fresh command comes, and the stop is counted once.
        assert_eq!(gate.velocity(900 * MS), (0.0, 0.0));
        assert_eq!(gate.stats().watchdog_stops, 1);
        assert_eq!(
            gate.offer(&cmd(2, 1000 * MS, 0.1), 950 * MS),
            Verdict::Applied
        );
        assert_eq!(gate.velocity(951 * MS), (0.1, 0.5));
    }

    #[test]
    fn refuses_late_stale_duplicate_foreign_and_invalid_commands() {
        let mut gate = CommandGate::new(robot(), 300 * MS);
        assert_eq!(gate.offer(&cmd(5, 100 * MS, 0.2), 101 * MS), Verdict::Late);
        assert_eq!(
            gate.velocity(102 * MS),
            (0.0, 0.0),
            "a late command never moves the robot"
        );
        assert_eq!(
            gate.offer(&cmd(5, 200 * MS, 0.2), 150 * MS),
            Verdict::Applied
        );
        assert_eq!(
            gate.offer(&cmd(5, 200 * MS, 0.3), 151 * MS),
            Verdict::Duplicate
        );
        assert_eq!(gate.offer(&cmd(4, 200 * MS, 0.3), 152 * MS), Verdict::Stale);
        let mut foreign = cmd(6, 200 * MS, 0.3);
        foreign.robot = RobotId::new("tb3_1").expect("valid id");
        assert_eq!(gate.offer(&foreign, 153 * MS), Verdict::WrongRobot);
        assert_eq!(
            gate.offer(&cmd(7, 200 * MS, f64::NAN), 154 * MS),
            Verdict::Invalid
        );
        gate.note_undecodable();
        assert_eq!(
            gate.velocity(160 * MS),
            (0.2, 0.5),
            "the applied command is still held"
        );
        let s = gate.stats();
        assert_eq!((s.applied, s.late, s.duplicate, s.stale), (1, 1, 1, 1));
        assert_eq!((s.wrong_robot, s.invalid, s.undecodable), (1, 1, 1));
        assert_eq!(s.rejected(), 6);
    }

    proptest! {
        /// Whatever arrives, the robot never moves past hold time after the last applied
        /// command, and never on a command that arrived after its deadline.
        #[test]
        fn never_moves_past_the_hold(
            events in proptest::collection::vec((0u64..50, 0u64..400, 0u64..400), 1..60)
        ) {
            let hold_ns = 300 * MS;
            let mut gate = CommandGate::new(robot(), hold_ns);
            let mut now_ns = 0;
            let mut last_applied_at: Option<u64> = None;
            for (seq, slack_ms, gap_ms) in events {
                now_ns += gap_ms * MS;
                let deadline_ns = (now_ns + slack_ms * MS).saturating_sub(200 * MS);
                let verdict = gate.offer(&cmd(seq, deadline_ns, 0.2), now_ns);
                if verdict == Verdict::Applied {
                    prop_assert!(now_ns <= deadline_ns);
                    last_applied_at = Some(now_ns);
                }
                let probe_ns = now_ns + 5 * MS;
                let moving = gate.velocity(probe_ns) != (0.0, 0.0);
                if moving {
                    let at = last_applied_at.expect("moving only after an applied command");
                    prop_assert!(probe_ns < at + hold_ns);
                }
            }
        }
    }
}
