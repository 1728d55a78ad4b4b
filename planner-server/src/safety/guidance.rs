//! The reference heading of the clearance controller: where to steer, so that the safety
//! filter has a reference that goes around obstacles instead of into them.
//!
//! A barrier on the body's position can only brake for an obstacle ahead: the turn rate
//! barely moves the body's centre, so a reference that points at the goal through a wall
//! ends in a stop in front of it. The guidance picks, among evenly spaced headings, the one
//! closest to the goal's bearing along which the footprint can travel `look_m` (or to the
//! goal) without touching any point the LiDAR saw or any other robot. It keeps its previous
//! choice while that is nearly as good, so that a symmetric obstacle does not make it
//! hesitate between two sides, and it steers right of other robots ahead (they pass each
//! other left side to left side, and a crowd circulates one way round).
//!
//! It only shapes the reference: safety comes from the barrier rows, whatever it picks.

use nalgebra::{Point2, Vector2};
use std::f64::consts::TAU;

/// Settings of the reference heading.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GuidanceSettings {
    /// Evenly spaced candidate headings. Default 72 (5 degrees apart).
    pub headings: usize,
    /// How far ahead a heading must be free to count as open, m. Default 1.0.
    pub look_m: f64,
    /// Extra width kept from obstacles along a heading, beyond the footprint and margin, m.
    /// Default 0.05: a gap the robot would pass with less to spare is left to a wider way
    /// round, since LiDAR noise makes the models of its sides wobble by about a centimetre.
    pub extra_m: f64,
    /// A previous heading is kept while its alignment with the goal (cosine) is within this of
    /// the best open heading's. Default 0.25.
    pub hysteresis: f64,
    /// Other robots ahead within this distance push the reference to the right, m.
    /// Default 1.5.
    pub pass_range_m: f64,
    /// The push at contact distance, scaled down linearly to 0 at `pass_range_m`, rad.
    /// Default 0.8.
    pub pass_bias_rad: f64,
}

impl Default for GuidanceSettings {
    fn default() -> Self {
        Self {
            headings: 72,
            look_m: 1.0,
            extra_m: 0.05,
            hysteresis: 0.25,
            pass_range_m: 1.5,
            pass_bias_rad: 0.8,
        }
    }
}

/// An obstacle the guidance steers around: a disc (a LiDAR point has radius 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disc {
    pub center: Point2<f64>,
    pub radius_m: f64,
}

/// The chosen heading and how far it is free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Guidance {
    /// World-frame heading to steer to, rad.
    pub heading_rad: f64,
    /// Free travel along it, m, at most `look_m`.
    pub free_m: f64,
}

/// Buffers kept from step to step.
#[derive(Clone, Debug, Default)]
pub struct GuidanceWorkspace {
    /// Unit vector of each candidate heading.
    directions: Vec<Vector2<f64>>,
    free_m: Vec<f64>,
}

impl GuidanceWorkspace {
    fn prepare(&mut self, n: usize, look_m: f64) {
        if self.directions.len() != n {
            self.directions = (0..n)
                .map(|k| {
                    let (s, c) = (TAU * k as f64 / n as f64).sin_cos();
                    Vector2::new(c, s)
                })
                .collect();
        }
        self.free_m.clear();
        self.free_m.resize(n, look_m);
    }

    /// Shortens the free distance of every heading along which a disc of `reach_m` about
    /// `origin` meets `obstacle` (swept disc against a disc: `reach_m` plus its radius).
    fn block(&mut self, origin: &Point2<f64>, obstacle: &Disc, reach_m: f64, look_m: f64) {
        let n = self.directions.len();
        let d = obstacle.center - origin;
        let r = reach_m + obstacle.radius_m;
        let dist2 = d.norm_squared();
        if dist2 > (look_m + r) * (look_m + r) {
            return;
        }
        if dist2 <= r * r {
            // Already within reach: every heading that does not move away is blocked now.
            for k in 0..n {
                if self.directions[k].dot(&d) > 0.0 {
                    self.free_m[k] = 0.0;
                }
            }
            return;
        }
        let step = TAU / n as f64;
        let k0 = (d.y.atan2(d.x) / step).round() as i64;
        let hit = |dir: &Vector2<f64>| -> Option<f64> {
            let along = dir.dot(&d);
            let across = dir.x * d.y - dir.y * d.x;
            (along > 0.0 && across.abs() < r).then(|| along - (r * r - across * across).sqrt())
        };
        for sign in [1i64, -1] {
            let mut j = if sign == 1 { 0 } else { 1 };
            loop {
                let k = (k0 + sign * j).rem_euclid(n as i64) as usize;
                let Some(t) = hit(&self.directions[k]) else {
                    break;
                };
                self.free_m[k] = self.free_m[k].min(t.max(0.0));
                j += 1;
                if j as usize > n / 2 {
                    break;
                }
            }
        }
    }
}

/// Picks the heading for a footprint of radius `reach_m` at `origin` (its centre, world
/// frame) towards `goal`. `points` are LiDAR points (world frame), `robots` the other
/// robots' bodies, `previous` the heading chosen last step. Pure.
#[allow(clippy::too_many_arguments)]
pub fn guide(
    origin: &Point2<f64>,
    goal: &Point2<f64>,
    points: &[Point2<f64>],
    robots: &[Disc],
    reach_m: f64,
    previous: Option<f64>,
    s: &GuidanceSettings,
    ws: &mut GuidanceWorkspace,
) -> Guidance {
    let n = s.headings.max(4);
    ws.prepare(n, s.look_m);
    let reach_m = reach_m + s.extra_m;
    for p in points {
        ws.block(
            origin,
            &Disc {
                center: *p,
                radius_m: 0.0,
            },
            reach_m,
            s.look_m,
        );
    }
    // "Ahead" is towards the goal, not along the robot's heading: a push that came and went
    // as the robot turned would make it turn back and forth.
    let to_goal = goal - origin;
    let mut bias_rad: f64 = 0.0;
    for r in robots {
        ws.block(origin, r, reach_m, s.look_m);
        let d = r.center - origin;
        let gap_m = d.norm() - r.radius_m - reach_m;
        if d.dot(&to_goal) > 0.0 && d.norm() < to_goal.norm() && gap_m < s.pass_range_m {
            let share = (1.0 - gap_m.max(0.0) / s.pass_range_m).clamp(0.0, 1.0);
            bias_rad = bias_rad.max(s.pass_bias_rad * share);
        }
    }
    let goal_m = to_goal.norm();
    let goal_bearing = to_goal.y.atan2(to_goal.x) - bias_rad;
    let goal_dir = Vector2::new(goal_bearing.cos(), goal_bearing.sin());
    let need_m = s.look_m.min(goal_m);
    let alignment = |k: usize| ws.directions[k].dot(&goal_dir);
    let open = |k: usize| ws.free_m[k] >= need_m - 1e-9;
    // Which side of the goal's bearing a heading lies on: +1 left, -1 right, 0 within half a
    // step of it.
    let step = TAU / n as f64;
    let side = |heading: f64| {
        let off = proto::wrap_angle(heading - goal_bearing);
        if off.abs() <= 0.5 * step {
            0.0
        } else {
            off.signum()
        }
    };
    let best_where = |keep: &dyn Fn(usize) -> bool| {
        (0..n)
            .filter(|&k| open(k) && keep(k))
            .max_by(|&a, &b| alignment(a).total_cmp(&alignment(b)))
    };
    let previous_k = previous.map(|p| ((p / step).round() as i64).rem_euclid(n as i64) as usize);
    let best_open = best_where(&|_| true);
    let chosen = match (best_open, previous_k) {
        // Nothing is open that far: the most open heading, the better aligned of equals.
        (None, _) => (0..n)
            .max_by(|&a, &b| {
                ws.free_m[a]
                    .total_cmp(&ws.free_m[b])
                    .then(alignment(a).total_cmp(&alignment(b)))
            })
            .unwrap_or(0),
        (Some(best), None) => best,
        (Some(best), Some(prev)) => {
            let prev_side = side(TAU * prev as f64 / n as f64);
            if open(prev) && alignment(prev) >= alignment(best) - s.hysteresis {
                prev
            } else if side(TAU * best as f64 / n as f64) == 0.0 || prev_side == 0.0 {
                best
            } else {
                // While the way to the goal is closed, go round on the side taken before
                // (as a wall follower does): turning back at every change of view is how a
                // robot ends up pacing in front of a wide obstacle.
                best_where(&|k| side(TAU * k as f64 / n as f64) == prev_side).unwrap_or(best)
            }
        }
    };
    Guidance {
        heading_rad: TAU * chosen as f64 / n as f64,
        free_m: ws.free_m[chosen],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(points: &[Point2<f64>], robots: &[Disc], previous: Option<f64>) -> Guidance {
        guide(
            &Point2::new(0.0, 0.0),
            &Point2::new(3.0, 0.0),
            points,
            robots,
            0.14,
            previous,
            &GuidanceSettings::default(),
            &mut GuidanceWorkspace::default(),
        )
    }

    fn wall(x: f64, y0: f64, y1: f64) -> Vec<Point2<f64>> {
        let n = ((y1 - y0) / 0.01) as usize;
        (0..=n)
            .map(|i| Point2::new(x, y0 + (y1 - y0) * i as f64 / n as f64))
            .collect()
    }

    #[test]
    fn free_space_points_at_the_goal() {
        let g = run(&[], &[], None);
        assert_eq!(g.heading_rad, 0.0);
        assert_eq!(g.free_m, 1.0);
    }

    #[test]
    fn a_wall_across_the_way_is_rounded_at_its_near_end() {
        // Wall 0.6 m ahead from y = -0.3 (near end) to y = 2.5.
        let g = run(&wall(0.6, -0.3, 2.5), &[], None);
        let h = proto::wrap_angle(g.heading_rad);
        assert!(h < -0.3, "should head right of the near end, got {h}");
        assert!(g.free_m >= 1.0 - 1e-9);
    }

    #[test]
    fn the_previous_side_is_kept_at_a_symmetric_wall() {
        let w = wall(0.6, -1.5, 1.5);
        let left = run(&w, &[], Some(1.2));
        let right = run(&w, &[], Some(-1.2));
        assert!(proto::wrap_angle(left.heading_rad) > 0.0);
        assert!(proto::wrap_angle(right.heading_rad) < 0.0);
    }

    #[test]
    fn an_oncoming_robot_is_passed_on_the_right() {
        let other = Disc {
            center: Point2::new(1.2, 0.0),
            radius_m: 0.106,
        };
        let g = run(&[], &[other], None);
        assert!(
            proto::wrap_angle(g.heading_rad) < 0.0,
            "turns right, got {}",
            g.heading_rad
        );
    }

    #[test]
    fn a_gap_wide_enough_is_taken() {
        // A wall at x = 0.6 with a 0.6 m gap centred at y = 0.45.
        let mut w = wall(0.6, -2.0, 0.15);
        w.extend(wall(0.6, 0.75, 2.0));
        let g = run(&w, &[], None);
        let h = proto::wrap_angle(g.heading_rad);
        // Through the gap: the heading passes y in (0.15, 0.65) at x = 0.6.
        let y = 0.6 * h.tan();
        assert!(
            y > 0.15 + 0.1 && y < 0.65 - 0.1,
            "heading {h} meets the wall at {y}"
        );
    }
}
