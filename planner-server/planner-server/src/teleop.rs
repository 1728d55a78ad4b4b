//! A teleop-like nominal command: what a person with a joystick, pointing the robot at its
//! goal and blind to every obstacle, would send. The simulated runs in filter mode
//! ([`crate::sim::NominalSource::Teleop`]) hand it to the safety filter as a robot's nominal,
//! as the live server is handed a joystick's.
//!
//! Pure: a function of the pose, the goal and the planner's speed settings, no randomness.
//!
//! # The nominal
//!
//! With `d` the distance to the goal and `e` the heading error (the bearing of the goal less
//! the heading, wrapped to (-pi, pi]):
//!
//! - **Arrived** (`d <= goal_tolerance_m`): the stick is let go, `(0, 0)`.
//! - **Forward**: the speed goal mode drives at that distance ([`speed_for_distance`]: cruise
//!   speed, slowing inside `slow_radius_m`), times a share for the heading error: all of it up
//!   to [`FULL_AHEAD_RAD`], none from [`TURN_ONLY_RAD`] on (turning on the spot), linear in
//!   between.
//! - **Turn**: [`TURN_GAIN`] times the heading error beyond the stick's deadband
//!   ([`TURN_DEADBAND_RAD`]: no correction under about 3 degrees), capped at [`TURN_MAX_RADPS`]
//!   and at the planner's `omega_max_radps`.
//!
//! Neither part exceeds the planner's bounds (`cruise_speed_mps`, `omega_max_radps`), so a
//! nominal the filter changes was changed for an obstacle or another robot, never clipped.

use planner_core::safety::{speed_for_distance, Nominal, SafetySettings};
use proto::{wrap_angle, Pose2};

/// Heading error up to which the stick is pushed fully forward, rad (20 degrees).
pub const FULL_AHEAD_RAD: f64 = 20.0 * std::f64::consts::PI / 180.0;
/// Heading error from which the person only turns, rad (90 degrees: the goal is abeam).
pub const TURN_ONLY_RAD: f64 = std::f64::consts::FRAC_PI_2;
/// The turn axis' deadband, as a heading error, rad (about 3 degrees).
pub const TURN_DEADBAND_RAD: f64 = 0.05;
/// Turn rate per radian of heading error beyond the deadband, 1/s.
pub const TURN_GAIN: f64 = 2.0;
/// The fastest turn the person asks for, rad/s (about half the Burger's 2.84).
pub const TURN_MAX_RADPS: f64 = 1.5;

/// Whether a robot at `pose` has reached `goal`: within `goal_tolerance_m`, where the teleop
/// lets go of the stick.
pub fn arrived(pose: &Pose2, goal: [f64; 2], s: &SafetySettings) -> bool {
    distance_m(pose, goal) <= s.goal_tolerance_m
}

fn distance_m(pose: &Pose2, goal: [f64; 2]) -> f64 {
    (goal[0] - pose.x_m).hypot(goal[1] - pose.y_m)
}

/// The teleop's nominal for a robot at `pose` driven to `goal` (module documentation).
pub fn teleop_nominal(pose: &Pose2, goal: [f64; 2], s: &SafetySettings) -> Nominal {
    if arrived(pose, goal, s) {
        return Nominal {
            v_mps: 0.0,
            omega_radps: 0.0,
        };
    }
    let bearing_rad = (goal[1] - pose.y_m).atan2(goal[0] - pose.x_m);
    let error_rad = wrap_angle(bearing_rad - pose.theta_rad);
    let off_rad = error_rad.abs();
    let ahead = ((TURN_ONLY_RAD - off_rad) / (TURN_ONLY_RAD - FULL_AHEAD_RAD)).clamp(0.0, 1.0);
    let turn_radps = (TURN_GAIN * (off_rad - TURN_DEADBAND_RAD).max(0.0))
        .min(TURN_MAX_RADPS)
        .min(s.omega_max_radps);
    Nominal {
        v_mps: speed_for_distance(distance_m(pose, goal), s) * ahead,
        omega_radps: turn_radps.copysign(error_rad),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64, y: f64, theta: f64) -> Nominal {
        teleop_nominal(
            &Pose2::new(x, y, theta),
            [3.0, 0.0],
            &SafetySettings::default(),
        )
    }

    #[test]
    fn full_speed_when_aimed_turning_on_the_spot_when_abeam_stopped_at_the_goal() {
        let s = SafetySettings::default();
        // Aimed within the deadband: straight on at cruise speed.
        let n = at(0.0, 0.0, 0.03);
        assert_eq!((n.v_mps, n.omega_radps), (s.cruise_speed_mps, 0.0));
        // 10 degrees off, goal to the right: full speed, a turn right of 2 (0.1745 - 0.05).
        let n = at(0.0, 0.0, 10f64.to_radians());
        assert_eq!(n.v_mps, s.cruise_speed_mps);
        assert!((n.omega_radps + 2.0 * (10f64.to_radians() - 0.05)).abs() < 1e-12);
        // Goal behind: no forward push, the capped turn (the shorter way, left here).
        let n = at(0.0, 0.0, -3.0);
        assert_eq!((n.v_mps, n.omega_radps), (0.0, TURN_MAX_RADPS));
        // 55 degrees off: half way between full ahead and turning only.
        let n = at(0.0, 0.0, -55f64.to_radians());
        assert!((n.v_mps - 0.5 * s.cruise_speed_mps).abs() < 1e-12, "{n:?}");
        // Slower near the goal, stopped within its tolerance.
        assert!(at(2.9, 0.0, 0.0).v_mps < s.cruise_speed_mps);
        let n = at(2.97, 0.01, 1.0);
        assert_eq!((n.v_mps, n.omega_radps), (0.0, 0.0));
        assert!(arrived(&Pose2::new(2.97, 0.01, 1.0), [3.0, 0.0], &s));
        // Never beyond the planner's bounds.
        let slow = SafetySettings {
            omega_max_radps: 1.0,
            ..s
        };
        let n = teleop_nominal(&Pose2::new(0.0, 0.0, -3.0), [3.0, 0.0], &slow);
        assert_eq!(n.omega_radps, 1.0);
    }
}
