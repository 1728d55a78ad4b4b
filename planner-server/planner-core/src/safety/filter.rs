//! The safety filter: the command closest to a nominal one (a Nav2 controller's, a joystick's,
//! a learned policy's) under the clearance controller's barrier rows, the other half of what a
//! control barrier function is for.
//!
//! # Decisions
//!
//! - **The same rows.** Every obstacle model, noise point and nearby robot gets the row the
//!   clearance controller gives it ([`super::clearance`]), from the pose the command will take
//!   effect at, and the answer is checked over the command's life as there: the filter keeps
//!   exactly the clearance that goal mode keeps. Whatever the `controller` setting, since the
//!   paper's rows are not a clearance and fix the speed.
//! - **The cost.** `min w_v (v - v_nominal)^2 + w_omega (omega - omega_nominal)^2`, the weights
//!   [`FilterSettings`]'. A nominal inside every row and the speed bounds comes back unchanged.
//! - **Reverse.** A nominal that backs up is let through, up to `max_reverse_mps`, only when
//!   the scan covers the whole turn: the rows are then rows behind the robot as well, since `h`'s
//!   rate is linear in `v` whatever its sign. A scan that does not see behind the robot allows
//!   no speed below 0, so the reverse nominal is a stop.
//! - **Bounds.** Forward speed at most `cruise_speed_mps`, turn rate at most `omega_max_radps`:
//!   a nominal beyond them is clipped, and counted as changed.
//! - **No goal.** No guidance, no progress watch and no slowing for a goal: where the robot
//!   goes is the nominal's business, how close it comes to things is the filter's.

use super::clearance::{barrier_rows, solve_rows, ClearanceWorkspace, QpReference, Scene};
use super::{SafetyCommand, SafetySettings, StepStatus};
use proto::{wrap_angle, Pose2};

/// Settings of the safety filter (`[safety.filter]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterSettings {
    /// Weight of `(v - v_nominal)^2`, (s/m)^2. Default 25, as goal mode's `v_weight`
    /// (1 / 0.2^2: a full-speed change costs as much as a full-rate turn change).
    pub v_weight: f64,
    /// Weight of `(omega - omega_nominal)^2`, (s/rad)^2. Default 0.125 (about 1 / 2.84^2).
    pub omega_weight: f64,
    /// Fastest backing up the filter lets through, m/s; `cruise_speed_mps` if that is lower
    /// (the rows are culled by what cruise speed can do). Default 0.2.
    pub max_reverse_mps: f64,
}

impl Default for FilterSettings {
    fn default() -> Self {
        Self {
            v_weight: 25.0,
            omega_weight: 0.125,
            max_reverse_mps: 0.2,
        }
    }
}

impl FilterSettings {
    /// Fields that must be positive, with their names as the settings file spells them.
    pub(crate) fn positive_fields(&self) -> [(&'static str, f64); 3] {
        [
            ("filter.v_weight", self.v_weight),
            ("filter.omega_weight", self.omega_weight),
            ("filter.max_reverse_mps", self.max_reverse_mps),
        ]
    }
}

/// A nominal command: what the robot's own driver (Nav2, teleop) asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nominal {
    pub v_mps: f64,
    pub omega_radps: f64,
}

/// One step of the safety filter at `state` (the pose the command takes effect at).
pub fn filter_command(
    state: &Pose2,
    nominal: Nominal,
    scene: &Scene<'_>,
    s: &SafetySettings,
    ws: &mut ClearanceWorkspace,
) -> SafetyCommand {
    let min_h = barrier_rows(state, scene, s, ws);
    let f = &s.filter;
    // No faster than cruise speed, whatever the setting: the rows are culled by it.
    let reverse_mps = f.max_reverse_mps.min(s.cruise_speed_mps);
    // A nominal that is not finite asks for nothing the filter can keep close to: stop.
    let (v_nominal, omega_nominal) = if nominal.v_mps.is_finite() && nominal.omega_radps.is_finite()
    {
        (nominal.v_mps, nominal.omega_radps)
    } else {
        (0.0, 0.0)
    };
    // Backing up, when the scan sees behind: as far as a reverse nominal asks, and, inside
    // some row's margin (noise, the offset footprint turning), as far as the rows need to get
    // out, whatever the nominal: a forward-only filter there has no command that keeps every
    // row, and its fallback turns in place.
    let v_min = match (scene.sees_all_round, v_nominal < 0.0, min_h < 0.0) {
        (true, _, true) => -reverse_mps,
        (true, true, false) => v_nominal.max(-reverse_mps),
        _ => 0.0,
    };
    solve_rows(
        state,
        scene,
        s,
        ws,
        QpReference {
            v_ref: v_nominal,
            omega_ref: omega_nominal,
            v_min,
            weights: (f.v_weight, f.omega_weight),
        },
        // No goal: no CLF.
        (min_h, 0.0),
    )
}

/// The end of a goal with a heading, the robot at its point: a turn in place towards
/// `theta_rad` (the heading controller's rate, `heading_gain` times the error, within
/// `omega_max_radps`) through the filter, since a turn sweeps the footprint's offset centre
/// round; within `goal_heading_tolerance_rad` of it, a stop at the goal.
pub fn arrival_command(
    state: &Pose2,
    theta_rad: f64,
    scene: &Scene<'_>,
    s: &SafetySettings,
    ws: &mut ClearanceWorkspace,
) -> SafetyCommand {
    let error_rad = wrap_angle(theta_rad - state.theta_rad);
    if error_rad.abs() <= s.goal_heading_tolerance_rad {
        let min_h = barrier_rows(state, scene, s, ws);
        return SafetyCommand::stopped(StepStatus::AtGoal, 0.0, 0.0, min_h, 0.0);
    }
    let omega_radps = (s.heading_gain * error_rad).clamp(-s.omega_max_radps, s.omega_max_radps);
    let nominal = Nominal {
        v_mps: 0.0,
        omega_radps,
    };
    filter_command(state, nominal, scene, s, ws)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::{Ellipse, ModelKind, ObstacleModel};
    use crate::safety::clearance::clearance_h;
    use crate::safety::timing::Motion;
    use crate::safety::StepStatus;
    use nalgebra::Point2;

    fn pole(x: f64, y: f64, r: f64) -> ObstacleModel {
        ObstacleModel {
            kind: ModelKind::CircleMin,
            ellipse: Ellipse {
                center: Point2::new(x, y),
                a_m: r,
                b_m: r,
                phi_rad: 0.0,
            },
            coverage: 1.0,
        }
    }

    fn scene(models: &[ObstacleModel], sees_all_round: bool) -> Scene<'_> {
        Scene {
            models,
            points: &[],
            point_radius_m: 0.01,
            all_points: &[],
            neighbours: &[],
            now_s: 0.0,
            sees_all_round,
            motion: Motion::AT_REST,
        }
    }

    fn filtered(
        state: &Pose2,
        nominal: (f64, f64),
        models: &[ObstacleModel],
        all_round: bool,
    ) -> SafetyCommand {
        let s = SafetySettings::default();
        let mut ws = ClearanceWorkspace::default();
        filter_command(
            state,
            Nominal {
                v_mps: nominal.0,
                omega_radps: nominal.1,
            },
            &scene(models, all_round),
            &s,
            &mut ws,
        )
    }

    #[test]
    fn a_nominal_every_row_allows_passes_unchanged() {
        // A pole 0.6 m to the left of a robot driving along x and turning a little.
        let models = [pole(0.5, 0.6, 0.05)];
        let u = filtered(&Pose2::new(0.0, 0.0, 0.0), (0.15, -0.3), &models, true);
        assert_eq!(u.status, StepStatus::Solved);
        assert!((u.v_mps - 0.15).abs() < 1e-6, "{u:?}");
        assert!((u.omega_radps + 0.3).abs() < 1e-6, "{u:?}");
        assert!(u.min_h > 0.3);
    }

    #[test]
    fn full_speed_at_a_wall_brakes_and_keeps_the_margin() {
        let s = SafetySettings::default();
        // A wall (a long thin ellipse) across the way, 0.2 m of clearance left.
        let wall = ObstacleModel {
            kind: ModelKind::EllipseMvee,
            ellipse: Ellipse {
                center: Point2::new(0.2 + s.keep_out_m() + s.footprint_offset_m, 0.0),
                a_m: 1.0,
                b_m: 0.01,
                phi_rad: std::f64::consts::FRAC_PI_2,
            },
            coverage: 1.0,
        };
        let models = [wall];
        // Simulate the filter closing the loop: the nominal drives straight on at full speed.
        let mut pose = Pose2::new(0.0, 0.0, 0.0);
        let dt_s = 0.05;
        for _ in 0..200 {
            let u = filtered(&pose, (0.22, 0.0), &models, true);
            assert!(u.v_mps <= s.cruise_speed_mps + 1e-12);
            pose = Pose2::new(
                pose.x_m + u.v_mps * dt_s * pose.theta_rad.cos(),
                pose.y_m + u.v_mps * dt_s * pose.theta_rad.sin(),
                pose.theta_rad + u.omega_radps * dt_s,
            );
            assert!(clearance_h(&wall, &pose, &s) > -1e-3, "{pose:?}");
        }
        // It got close, and stopped there, rather than refusing to move at all.
        let h = clearance_h(&wall, &pose, &s);
        assert!(h < 0.05, "stopped {h} m short");
        let last = filtered(&pose, (0.22, 0.0), &models, true);
        assert!(last.v_mps < 0.02, "{last:?}");
    }

    #[test]
    fn reverse_towards_something_behind_is_stopped_and_reverse_into_the_open_is_not() {
        let s = SafetySettings::default();
        // Something just behind the robot, at its margin.
        let behind = [pole(
            s.footprint_offset_m - s.keep_out_m() - 0.05 - 0.001,
            0.0,
            0.05,
        )];
        let u = filtered(&Pose2::new(0.0, 0.0, 0.0), (-0.15, 0.0), &behind, true);
        assert!(u.v_mps > -1e-3, "backed into it: {u:?}");
        // The same nominal with nothing behind backs up as asked.
        let ahead = [pole(1.0, 0.0, 0.05)];
        let u = filtered(&Pose2::new(0.0, 0.0, 0.0), (-0.15, 0.0), &ahead, true);
        assert!((u.v_mps + 0.15).abs() < 1e-6, "{u:?}");
        // A scan that does not see behind the robot lets no reverse through.
        let u = filtered(&Pose2::new(0.0, 0.0, 0.0), (-0.15, 0.0), &ahead, false);
        assert!(u.v_mps.abs() < 1e-9, "{u:?}");
    }

    #[test]
    fn a_nominal_beyond_the_limits_or_not_finite_is_clipped_or_stopped() {
        let s = SafetySettings::default();
        let u = filtered(&Pose2::new(0.0, 0.0, 0.0), (1.0, 10.0), &[], true);
        assert!((u.v_mps - s.cruise_speed_mps).abs() < 1e-9, "{u:?}");
        assert!((u.omega_radps - s.omega_max_radps).abs() < 1e-9, "{u:?}");
        let u = filtered(&Pose2::new(0.0, 0.0, 0.0), (f64::NAN, 0.5), &[], true);
        assert_eq!((u.v_mps, u.omega_radps), (0.0, 0.0));
        let u = filtered(&Pose2::new(0.0, 0.0, 0.0), (-1.0, 0.0), &[], true);
        assert!((u.v_mps + s.filter.max_reverse_mps).abs() < 1e-9, "{u:?}");
    }

    /// Issue 30: just inside a row's margin (noise, the offset footprint turning) with a
    /// forward nominal, the filter backs off out of it when the scan sees behind, rather than
    /// finding no command and turning in place at full rate.
    #[test]
    fn inside_the_margin_a_forward_nominal_backs_off_when_the_scan_sees_behind() {
        let s = SafetySettings::default();
        // A pole whose row is just broken: h < 0 at the start.
        let models = [pole(0.13, 0.0, 0.02)];
        let start = Pose2::new(0.0, 0.0, 0.0);
        let h = clearance_h(&models[0], &start, &s);
        assert!(h < 0.0 && h > -0.01, "h = {h}");
        let u = filtered(&start, (0.2, 0.0), &models, true);
        assert_eq!(u.status, StepStatus::Solved, "{u:?}");
        assert!(!u.fallback && u.v_mps < 0.0, "{u:?}");
        assert!(u.omega_radps.abs() < 0.5, "{u:?}");
        // Without sight behind, no speed below 0: a stop.
        let blind = filtered(&start, (0.2, 0.0), &models, false);
        assert!(blind.v_mps == 0.0, "{blind:?}");
    }

    #[test]
    fn arriving_turns_in_place_the_short_way_then_stops_at_the_goal() {
        let s = SafetySettings::default();
        let mut ws = ClearanceWorkspace::default();
        let open = scene(&[], true);
        // Facing +x, asked for -100 degrees: a turn clockwise, at no speed.
        let mut state = Pose2::new(1.0, 2.0, 0.0);
        let target = -100f64.to_radians();
        let first = arrival_command(&state, target, &open, &s, &mut ws);
        assert_eq!(first.status, StepStatus::Solved, "{first:?}");
        assert_eq!(first.v_mps, 0.0);
        assert!(first.omega_radps < -1.0, "{first:?}");
        // Closed loop at 5 Hz: the heading comes within the tolerance and the robot stops.
        let mut steps = 0;
        loop {
            let u = arrival_command(&state, target, &open, &s, &mut ws);
            if u.status == StepStatus::AtGoal {
                assert_eq!((u.v_mps, u.omega_radps), (0.0, 0.0));
                break;
            }
            state.theta_rad = wrap_angle(state.theta_rad + u.omega_radps * 0.2);
            steps += 1;
            assert!(steps < 50, "still turning after {steps} steps: {state:?}");
        }
        assert!(wrap_angle(state.theta_rad - target).abs() <= s.goal_heading_tolerance_rad);
    }

    #[test]
    fn a_goal_with_a_heading_is_driven_to_as_a_point_then_turned_to() {
        use crate::safety::{plan_command, Reference, SafetyWorkspace};
        let s = SafetySettings::default();
        let open = scene(&[], true);
        let mut ws = SafetyWorkspace::default();
        let far = Pose2::new(0.0, 0.0, 0.0);
        let pose = Reference::to_goal([1.0, 0.0], Some(1.5));
        let point = Reference::to_goal([1.0, 0.0], None);
        let driving = plan_command(&far, pose, &open, &s, &mut ws);
        let mut ws2 = SafetyWorkspace::default();
        assert_eq!(driving, plan_command(&far, point, &open, &s, &mut ws2));
        assert!(driving.v_mps > 0.1, "{driving:?}");
        // At the point, facing the wrong way: the point alone is reached, the pose is not.
        let there = Pose2::new(0.98, 0.01, 0.0);
        assert_eq!(
            plan_command(&there, point, &open, &s, &mut ws2).status,
            StepStatus::AtGoal
        );
        let turning = plan_command(&there, pose, &open, &s, &mut ws);
        assert_eq!(turning.status, StepStatus::Solved);
        assert!(
            turning.omega_radps > 1.0 && turning.v_mps == 0.0,
            "{turning:?}"
        );
        let turned = Pose2::new(0.98, 0.01, 1.45);
        assert_eq!(
            plan_command(&turned, pose, &open, &s, &mut ws).status,
            StepStatus::AtGoal
        );
    }
}
