//! The goals an operator sends a robot through its planner (`planner-server goal`), and how
//! they outrank the goals before them.
//!
//! Planners and agents keep a goal only when its `seq` is greater than the one they hold
//! (agents put their held goal back on the wire with its `seq`, and a robot's own starting
//! goal has seq 0). An operator's goal takes as its seq the wall clock in nanoseconds since
//! the Unix epoch: a goal sent later outranks every goal sent before it, from any operator's
//! machine, with no counter to share.

use proto::msg::Goal;
use proto::RobotId;
use std::time::{SystemTime, UNIX_EPOCH};

/// The seq of an operator's goal sent at `wall_clock`: nanoseconds since the Unix epoch
/// (truncated to 64 bits), or 1 on a clock set before the epoch.
pub fn seq_at(wall_clock: SystemTime) -> u64 {
    wall_clock
        .duration_since(UNIX_EPOCH)
        .map_or(1, |since_epoch| since_epoch.as_nanos() as u64)
}

/// The goal an operator sends at `wall_clock` for `robot` to drive to `xy_m` (world frame).
pub fn at(robot: RobotId, xy_m: [f64; 2], wall_clock: SystemTime) -> Goal {
    Goal {
        robot,
        seq: seq_at(wall_clock),
        x_m: xy_m[0],
        y_m: xy_m[1],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn the_seq_is_the_wall_clock_in_nanoseconds_since_the_epoch() {
        let at_1_5_s = UNIX_EPOCH + Duration::from_millis(1500);
        assert_eq!(seq_at(at_1_5_s), 1_500_000_000);
        let later = at_1_5_s + Duration::from_nanos(1);
        assert!(seq_at(later) > seq_at(at_1_5_s));
        assert_eq!(seq_at(UNIX_EPOCH - Duration::from_secs(1)), 1);
    }

    #[test]
    fn an_operators_goal_outranks_a_robots_starting_goal() {
        let robot = RobotId::new("tb3_0").expect("id");
        let goal = at(robot.clone(), [1.0, -2.0], SystemTime::now());
        assert!(goal.seq > 0);
        assert_eq!((goal.robot, goal.x_m, goal.y_m), (robot, 1.0, -2.0));
    }
}
