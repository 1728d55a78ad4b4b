//! The goals an operator sends a robot through its planner (`planner-server goal`), and how
//! they outrank the goals before them.
//!
//! Planners and agents keep a goal only when its `seq` is greater than the one they hold
//! (agents put their held goal back on the wire with its `seq`, and a robot's own starting
//! goal has seq 0). An operator's goal takes as its seq the wall clock in nanoseconds since
//! the Unix epoch: a goal sent later outranks every goal sent before it, from any operator's
//! machine, with no counter to share.
//!
//! A seq is only a claim, and a forged or corrupted frame can claim any: one goal of seq
//! near `u64::MAX` would outrank every goal an operator could ever send. So a planner
//! ([`admit`]) refuses a seq more than [`FUTURE_SEQ_NS`] ahead of its own wall clock, and
//! of a seq ahead of its clock keeps only its clock as the mark to beat: the operator's
//! next goal applies, whatever the frame before it claimed. It also refuses a goal outside
//! the robot's world (farther than `max_goal_range_m` from the frame's origin).
//!
//! A cancel is a goal without a target: it outranks the goals before it as any goal does, and
//! is held (and put in status) with its seq, so that a goal older than it, announced again by
//! an agent or taken from another planner's status, does not come back.

use proto::msg::{Goal, GoalTarget};
use proto::RobotId;
use std::time::SystemTime;

/// How far ahead of the planner's wall clock an operator's seq may be, ns: the clocks of a
/// fleet's machines agree within seconds (NTP); a forged or corrupted seq is years ahead.
pub const FUTURE_SEQ_NS: u64 = 60_000_000_000;

/// A goal as a planner holds it: its mark (the seq a newer goal must pass) and where
/// (`None`: cancelled).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeldGoal {
    pub seq: u64,
    pub target: Option<GoalTarget>,
}

/// What a planner does with a goal it is sent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GoalAdmission {
    /// A new goal: hold this from now on.
    New(HeldGoal),
    /// The goal held, sent again with a later seq: only its mark moves.
    Again(HeldGoal),
    /// Not newer than the goal held.
    Older,
    /// Refused, and why.
    Refused(&'static str),
}

/// What a planner whose wall clock reads `now_ns` (ns since the Unix epoch) does with `goal`
/// when it holds `held`.
pub fn admit(
    held: Option<&HeldGoal>,
    goal: &Goal,
    now_ns: u64,
    max_goal_range_m: f64,
) -> GoalAdmission {
    if let Some(t) = goal.target {
        let finite =
            t.x_m.is_finite() && t.y_m.is_finite() && t.theta_rad.is_none_or(f64::is_finite);
        if !(finite && t.x_m.hypot(t.y_m) <= max_goal_range_m) {
            return GoalAdmission::Refused("a goal outside the robot's world (max_goal_range_m)");
        }
    }
    if goal.seq > now_ns.saturating_add(FUTURE_SEQ_NS) {
        return GoalAdmission::Refused("a goal whose seq is ahead of the wall clock");
    }
    if held.is_some_and(|h| goal.seq <= h.seq) {
        return GoalAdmission::Older;
    }
    // A seq ahead of this clock is believed only as far as the clock: the next goal sent
    // after it, from a clock that agrees with this one, outranks it.
    let kept = HeldGoal {
        seq: goal.seq.min(now_ns),
        target: goal.target,
    };
    match held {
        Some(h) if h.target == goal.target => GoalAdmission::Again(kept),
        _ => GoalAdmission::New(kept),
    }
}

/// The seq of an operator's goal sent at `wall_clock`: nanoseconds since the Unix epoch
/// (truncated to 64 bits), or 1 on a clock set before the epoch.
pub fn seq_at(wall_clock: SystemTime) -> u64 {
    proto::clock::unix_ns(wall_clock)
}

/// The goal an operator sends at `wall_clock` for `robot` to drive to `target` (world
/// frame), or, with `None`, the cancel of whatever goal it has.
pub fn at(robot: RobotId, target: Option<GoalTarget>, wall_clock: SystemTime) -> Goal {
    Goal {
        robot,
        seq: seq_at(wall_clock),
        target,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, UNIX_EPOCH};

    #[test]
    fn the_seq_is_the_wall_clock_in_nanoseconds_since_the_epoch() {
        let at_1_5_s = UNIX_EPOCH + Duration::from_millis(1500);
        assert_eq!(seq_at(at_1_5_s), 1_500_000_000);
        let later = at_1_5_s + Duration::from_nanos(1);
        assert!(seq_at(later) > seq_at(at_1_5_s));
        assert_eq!(seq_at(UNIX_EPOCH - Duration::from_secs(1)), 1);
    }

    const NOW: u64 = 1_798_000_000_000_000_000;
    const RANGE_M: f64 = 1000.0;

    fn goal(seq: u64, x_m: f64, y_m: f64) -> Goal {
        Goal {
            robot: RobotId::new("r").expect("id"),
            seq,
            target: Some(GoalTarget::at(x_m, y_m)),
        }
    }

    fn held(seq: u64, x_m: f64, y_m: f64) -> HeldGoal {
        HeldGoal {
            seq,
            target: Some(GoalTarget::at(x_m, y_m)),
        }
    }

    /// Issue 31: a mutated frame set seq to about 9.2e18 and locked the operator out.
    #[test]
    fn a_forged_seq_never_outranks_the_operators_next_goal() {
        let going = held(NOW - 5_000_000_000, 1.0, 1.0);
        // Far ahead: refused outright, and the held goal stays.
        assert!(matches!(
            admit(
                Some(&going),
                &goal(9_200_000_000_000_000_000, 2.0, 2.0),
                NOW,
                RANGE_M
            ),
            GoalAdmission::Refused(_)
        ));
        // Ahead, but within what clocks may disagree by: taken, with the clock as its mark.
        let GoalAdmission::New(forged) = admit(
            Some(&going),
            &goal(NOW + 50_000_000_000, 2.0, 2.0),
            NOW,
            RANGE_M,
        ) else {
            panic!("a seq within the tolerance is taken");
        };
        assert_eq!(forged.seq, NOW);
        // The operator's next goal, one second later on a clock that agrees: it applies.
        let next = goal(NOW + 1_000_000_000, 3.0, 1.0);
        assert_eq!(
            admit(Some(&forged), &next, NOW + 1_000_000_000, RANGE_M),
            GoalAdmission::New(held(NOW + 1_000_000_000, 3.0, 1.0))
        );
    }

    #[test]
    fn a_goal_outside_the_world_is_refused() {
        for (x, y) in [
            (3.4e10, 1.7e-316),
            (f64::NAN, 0.0),
            (0.0, f64::INFINITY),
            (800.0, 800.0),
        ] {
            assert!(
                matches!(
                    admit(None, &goal(NOW, x, y), NOW, RANGE_M),
                    GoalAdmission::Refused(_)
                ),
                "({x}, {y})"
            );
        }
        assert!(matches!(
            admit(None, &goal(NOW, -999.0, 0.0), NOW, RANGE_M),
            GoalAdmission::New(_)
        ));
    }

    #[test]
    fn older_goals_are_not_kept_and_the_same_goal_again_moves_only_its_mark() {
        let going = held(NOW - 10, 1.0, 2.0);
        assert_eq!(
            admit(Some(&going), &goal(NOW - 10, 5.0, 5.0), NOW, RANGE_M),
            GoalAdmission::Older
        );
        assert_eq!(
            admit(Some(&going), &goal(NOW - 5, 1.0, 2.0), NOW, RANGE_M),
            GoalAdmission::Again(held(NOW - 5, 1.0, 2.0))
        );
        // A robot's starting goal (seq 0) is taken when nothing is held.
        assert!(matches!(
            admit(None, &goal(0, 1.0, 2.0), NOW, RANGE_M),
            GoalAdmission::New(_)
        ));
    }

    #[test]
    fn an_operators_goal_outranks_a_robots_starting_goal() {
        let robot = RobotId::new("tb3_0").expect("id");
        let goal = at(
            robot.clone(),
            Some(GoalTarget::at(1.0, -2.0)),
            SystemTime::now(),
        );
        assert!(goal.seq > 0);
        assert_eq!(
            (goal.robot, goal.target),
            (robot, Some(GoalTarget::at(1.0, -2.0)))
        );
    }

    #[test]
    fn a_cancel_outranks_older_goals_and_a_later_goal_outranks_it() {
        let going = held(NOW - 10, 1.0, 2.0);
        let cancel = Goal {
            target: None,
            ..goal(NOW - 5, 0.0, 0.0)
        };
        let GoalAdmission::New(cancelled) = admit(Some(&going), &cancel, NOW, RANGE_M) else {
            panic!("a newer cancel is taken");
        };
        assert_eq!(cancelled.target, None);
        // The goal it cancelled, announced again by its agent with its old seq: old.
        assert_eq!(
            admit(Some(&cancelled), &goal(NOW - 10, 1.0, 2.0), NOW, RANGE_M),
            GoalAdmission::Older
        );
        assert!(matches!(
            admit(Some(&cancelled), &goal(NOW, 1.0, 2.0), NOW, RANGE_M),
            GoalAdmission::New(_)
        ));
        // A heading makes another goal of the same point.
        let turned = Goal {
            target: Some(GoalTarget {
                theta_rad: Some(1.0),
                ..GoalTarget::at(1.0, 2.0)
            }),
            ..goal(NOW, 0.0, 0.0)
        };
        assert!(matches!(
            admit(Some(&going), &turned, NOW, RANGE_M),
            GoalAdmission::New(_)
        ));
        let bad_heading = Goal {
            target: Some(GoalTarget {
                theta_rad: Some(f64::NAN),
                ..GoalTarget::at(1.0, 2.0)
            }),
            ..goal(NOW, 0.0, 0.0)
        };
        assert!(matches!(
            admit(None, &bad_heading, NOW, RANGE_M),
            GoalAdmission::Refused(_)
        ));
    }
}
