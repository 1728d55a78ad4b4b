//! The clearance controller, the default: a true clearance for every obstacle model, speed and
//! turn rate decided together, and barrier rows for the fleet's other robots.
//!
//! # Decisions
//!
//! - **Footprint.** The robot is a disc of `footprint_radius_m` about its body centre, which
//!   sits `footprint_offset_m` ahead of the wheel axis (negative: behind). The defaults are the
//!   smallest disc that covers the Burger's outline (`proto::burger::OUTLINE_IN_ROBOT`; tested).
//! - **Barrier.** For an obstacle model, `h = d(c) - (footprint_radius_m + clearance_margin_m)`
//!   with `d` the exact signed distance from the body centre `c` to the model (circle or
//!   ellipse, [`crate::perception::distance`]). So `h >= 0` means the footprint is at least the margin off
//!   the model, whatever the model's axis ratio: eq. (12)'s inflation, which is not a
//!   clearance near the tips of an elongated ellipse, is not used here.
//! - **Both inputs.** The body centre moves as `c_dot = v e + o omega e_perp` (`e` the heading,
//!   `o` the offset), so `h_dot = grad d . c_dot` holds `v` and `omega` and the CBF row
//!   `h_dot + alpha h >= 0` is linear in both. The QP ([`super::qp_vw`]) picks `v` in
//!   `[0, v_max]` and `omega` together: braking is part of the optimum, and stopping
//!   satisfies every row at every safe state (`h >= 0`), so a safe answer always exists.
//! - **Other robots.** For each robot of the fleet within `fleet_range_m`, from its known
//!   pose moved on by the speed its odometry reports over the pose's age: `h = |c - c_j| - (2 r + margin)`,
//!   and the robot takes `fleet_share` of the decay (`h_dot_own >= -share alpha h`): when both
//!   robots take half, the pair's barrier holds whatever each does within its half. The
//!   LiDAR's view of the other robot stays in as well, as any obstacle.
//! - **Noise points.** LiDAR returns that DBSCAN calls noise, within `noise_horizon_m`,
//!   are obstacles of their own (a thin pole is one or two beams).
//! - **Reference.** [`super::guidance`] picks the heading; `omega_ref` turns towards it and
//!   `v_ref` is the goal-distance speed scaled by how well the robot faces it.
//! - **Failure.** For the exact solver only a state already inside the margin makes the QP
//!   infeasible (Clarabel may also call a sliver of a set so, and any non-finite row is a
//!   solver error). Then the robot stops and turns (or not) whichever way raises the worst
//!   barrier most.

use super::guidance::{guide, Disc, GuidanceWorkspace};
use super::progress::Mode;
use super::qp_vw::{solve_vw_exact_in, PolygonScratch, VwProblem, VwWorkspace};
use super::timing::{predict, Life, Motion};
use super::{clf, speed_for_distance, QpSolver, SafetyCommand, SafetySettings, StepStatus};
use crate::perception::distance::{circle_clearance, ellipse_clearance, Clearance};
use crate::perception::{ModelKind, ObstacleModel};
use nalgebra::{Point2, Vector2};
use proto::{wrap_angle, Pose2};

/// Another robot of the fleet, as the planner last heard of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    /// Its wheel-axis pose, world frame.
    pub pose: Pose2,
    pub v_mps: f64,
    pub omega_radps: f64,
    /// How old `pose` is at the instant being planned, s.
    pub age_s: f64,
    /// Which robot it is, the same from step to step (for what this robot's LiDAR last saw
    /// of it, [`crate::fleet_view`]).
    pub id: u64,
    /// How far its pose may be from where it says, beyond what its age allows, m: the drift
    /// of its odometry since this robot's LiDAR last saw it ([`crate::fleet_view`]). Its rows
    /// keep this much more clearance.
    pub uncertainty_m: f64,
}

impl Neighbour {
    /// Its pose moved on by its velocity over `age_s` (at most one second).
    pub fn predicted_pose(&self) -> Pose2 {
        self.pose_after(0.0)
    }

    /// Its pose moved on by its velocity over `age_s + later_s` (at most one second).
    pub fn pose_after(&self, later_s: f64) -> Pose2 {
        let dt_s = (self.age_s + later_s).clamp(0.0, 1.0);
        predict(&self.pose, (self.v_mps, self.omega_radps), dt_s)
    }
}

/// What the clearance controller looks at in one step.
#[derive(Clone, Copy, Debug)]
pub struct Scene<'a> {
    /// The obstacle models (pieces where clusters were split).
    pub models: &'a [ObstacleModel],
    /// Noise points near the robot, world frame; each is an obstacle of radius
    /// `point_radius_m`.
    pub points: &'a [Point2<f64>],
    pub point_radius_m: f64,
    /// Every valid LiDAR point and what the robot's memory adds to them, for the guidance.
    pub all_points: &'a [Point2<f64>],
    pub neighbours: &'a [Neighbour],
    /// When the scan was taken, robot clock, s: the progress watch's time.
    pub now_s: f64,
    /// The scan covers the whole turn: a recovery may back the robot off (behind it, only
    /// what the scan and the memory show gets rows).
    pub sees_all_round: bool,
    /// When the command will take effect ([`super::timing`]).
    pub motion: Motion,
}

/// What the controller keeps from step to step.
#[derive(Debug, Default)]
pub struct ClearanceWorkspace {
    pub(crate) problem: VwProblem,
    scratch: PolygonScratch,
    clarabel: VwWorkspace,
    guidance: GuidanceWorkspace,
    /// The progress watch: recovery, then `stuck`.
    pub progress: super::progress::ProgressWatch,
    robots: Vec<Disc>,
    /// The heading the guidance chose last step, rad.
    pub previous_heading_rad: Option<f64>,
    life: Life,
    life_centres: Vec<Point2<f64>>,
    pairs: Vec<Pair>,
}

impl ClearanceWorkspace {
    /// The guidance's buffers, its last way among them.
    pub fn guidance(&self) -> &GuidanceWorkspace {
        &self.guidance
    }
}

/// Another robot of the fleet as the life check sees it, from the planned state.
#[derive(Clone, Copy, Debug)]
struct Pair {
    /// Unit vector from the other robot's body centre to this one's.
    normal: Vector2<f64>,
    /// The pair's barrier, m, as its row has it.
    h_m: f64,
    /// This robot's share of it.
    share: f64,
}

/// The body centre of a robot at `pose`.
pub fn body_center(pose: &Pose2, s: &SafetySettings) -> Point2<f64> {
    let (sin, cos) = pose.theta_rad.sin_cos();
    Point2::new(
        pose.x_m + s.footprint_offset_m * cos,
        pose.y_m + s.footprint_offset_m * sin,
    )
}

/// The clearance of the footprint centred at `c` from `model`, before subtracting the
/// footprint: the exact signed distance to the model's boundary.
pub fn model_clearance(model: &ObstacleModel, c: &Point2<f64>) -> Clearance {
    let e = &model.ellipse;
    match model.kind {
        ModelKind::CircleCentroid | ModelKind::CircleMin => circle_clearance(&e.center, e.a_m, c),
        _ => ellipse_clearance(e, c),
    }
}

/// `h` of the clearance barrier for `model` with the robot at `state`, m.
pub fn clearance_h(model: &ObstacleModel, state: &Pose2, s: &SafetySettings) -> f64 {
    model_clearance(model, &body_center(state, s)).distance_m - s.keep_out_m()
}

/// One step of the clearance controller.
pub fn clearance_command(
    state: &Pose2,
    goal: [f64; 2],
    scene: &Scene<'_>,
    s: &SafetySettings,
    ws: &mut ClearanceWorkspace,
) -> SafetyCommand {
    let (dx, dy) = (goal[0] - state.x_m, goal[1] - state.y_m);
    let distance_m = dx.hypot(dy);
    let speed_mps = speed_for_distance(distance_m, s);
    let lyapunov = clf(state, speed_mps, goal);
    let min_h = barrier_rows(state, scene, s, ws);
    let c = body_center(state, s);
    let keep_out_m = s.keep_out_m();
    if speed_mps == 0.0 {
        return SafetyCommand::stopped(StepStatus::AtGoal, 0.0, 0.0, min_h, lyapunov.v);
    }

    let guidance = guide(
        &c,
        &Point2::new(goal[0], goal[1]),
        scene.all_points,
        &ws.robots,
        keep_out_m,
        ws.previous_heading_rad,
        &s.guidance,
        &mut ws.guidance,
    );
    ws.previous_heading_rad = Some(guidance.heading_rad);
    let heading_error = wrap_angle(guidance.heading_rad - state.theta_rad);
    let omega_ref = s.heading_gain * heading_error;
    let mode = ws.progress.observe(
        goal,
        guidance.way_m.unwrap_or(distance_m),
        guidance.way_m.is_some(),
        [state.x_m, state.y_m],
        scene.now_s,
        &s.progress,
    );
    if mode == Mode::Stuck {
        let mut stop = SafetyCommand::stopped(StepStatus::Stuck, 0.0, omega_ref, min_h, lyapunov.v);
        // A decision, not the fallback of a failed solve.
        stop.fallback = false;
        return stop;
    }
    let (v_ref, v_min) = if mode == Mode::Recover && scene.sees_all_round {
        // Back off while turning towards the way: the rows hold backwards as forwards.
        (-s.progress.reverse_speed_mps, -s.progress.reverse_speed_mps)
    } else {
        let facing = heading_error.cos().max(0.0);
        (speed_mps * facing * facing, 0.0)
    };
    let weights = (s.v_weight, s.omega_weight);
    solve_rows(
        state,
        scene,
        s,
        ws,
        QpReference {
            v_ref,
            omega_ref,
            v_min,
            weights,
        },
        (min_h, lyapunov.v),
    )
}

/// What the QP over the rows of [`barrier_rows`] is to come closest to.
#[derive(Clone, Copy, Debug)]
pub(super) struct QpReference {
    pub v_ref: f64,
    pub omega_ref: f64,
    /// The lowest speed allowed, at most 0 (below 0: backing off).
    pub v_min: f64,
    /// `(v_weight, omega_weight)` of the cost.
    pub weights: (f64, f64),
}

/// Solves the QP over the rows [`barrier_rows`] left in `ws` towards `reference`, checks the
/// solution against them and over the command's life ([`held_over_life`]), and on failure
/// stops with the turn rate that leaves the worst row best off. `(min_h, clf_v)`, the
/// barrier and CLF values the caller found, go into the command as they are.
pub(super) fn solve_rows(
    state: &Pose2,
    scene: &Scene<'_>,
    s: &SafetySettings,
    ws: &mut ClearanceWorkspace,
    reference: QpReference,
    (min_h, clf_v): (f64, f64),
) -> SafetyCommand {
    let problem = &mut ws.problem;
    problem.v_ref = reference.v_ref;
    problem.v_min = reference.v_min;
    problem.omega_ref = reference.omega_ref;
    problem.v_max = s.cruise_speed_mps;
    problem.omega_max = s.omega_max_radps;
    (problem.v_weight, problem.omega_weight) = reference.weights;

    let solution = match s.qp_solver {
        QpSolver::Exact => solve_vw_exact_in(problem, &mut ws.scratch),
        QpSolver::Clarabel => ws.clarabel.solve(problem),
    };
    let status = match &solution {
        Ok(u) => {
            let worst = problem.min_row(u.v_mps, u.omega_radps);
            if worst < -s.row_tolerance {
                StepStatus::SolverError("the solver's command breaks a barrier row".into())
            } else {
                StepStatus::Solved
            }
        }
        Err(status) => status.clone(),
    };
    let omega_ref = reference.omega_ref;
    match (status, solution) {
        (StepStatus::Solved, Ok(u)) => {
            let (u, slowed) = held_over_life((u.v_mps, u.omega_radps), state, scene, s, ws);
            SafetyCommand {
                v_mps: u.0,
                omega_radps: u.1,
                status: StepStatus::Solved,
                fallback: false,
                omega_ref_radps: omega_ref,
                min_h,
                clf_v,
                delta: 0.0,
                slowed,
            }
        }
        (status, _) => {
            // Stopped, the turn rate that leaves the worst row best off.
            let problem = &ws.problem;
            let w = s.omega_max_radps;
            let mut omega = 0.0;
            for candidate in [w, -w] {
                if problem.min_row(0.0, candidate) > problem.min_row(0.0, omega) {
                    omega = candidate;
                }
            }
            SafetyCommand::stopped(status, omega, omega_ref, min_h, clf_v)
        }
    }
}

/// Fills `ws.problem.rows` with one barrier row per obstacle model, noise point and nearby
/// robot of the fleet at `state` (and `ws`'s pairs and discs of those robots, for the life
/// check and the guidance); the smallest barrier value, m (+inf with none, NaN when one is).
pub(super) fn barrier_rows(
    state: &Pose2,
    scene: &Scene<'_>,
    s: &SafetySettings,
    ws: &mut ClearanceWorkspace,
) -> f64 {
    let (sin, cos) = state.theta_rad.sin_cos();
    let e = Vector2::new(cos, sin);
    let e_perp = Vector2::new(-sin, cos);
    let o = s.footprint_offset_m;
    let alpha = s.clearance_gain;
    let keep_out_m = s.keep_out_m();
    let c = body_center(state, s);

    ws.robots.clear();
    ws.pairs.clear();
    let problem = &mut ws.problem;
    problem.rows.clear();
    let mut min_h = f64::INFINITY;
    // A row whose barrier term alone outweighs anything the inputs can do never binds.
    let reach = |a: f64, b: f64| a.abs() * s.cruise_speed_mps + b.abs() * s.omega_max_radps;
    // A row with anything non-finite in it is kept, so that the solver refuses the problem
    // and the robot stops, rather than dropped as "far".
    let push = |normal: Vector2<f64>, h: f64, share: f64, rows: &mut Vec<[f64; 3]>| {
        let (a, b) = (normal.dot(&e), o * normal.dot(&e_perp));
        let c0 = share * alpha * h;
        let finite = c0.is_finite() && a.is_finite() && b.is_finite();
        if !finite || c0 <= reach(a, b) {
            rows.push([a, b, c0]);
        }
    };
    // `f64::min` would hide a NaN barrier value.
    let lower = |min_h: f64, h: f64| if h.is_nan() { f64::NAN } else { min_h.min(h) };
    for model in scene.models {
        let cl = model_clearance(model, &c);
        let h = cl.distance_m - keep_out_m;
        min_h = lower(min_h, h);
        push(cl.normal, h, 1.0, &mut problem.rows);
    }
    for p in scene.points {
        let cl = circle_clearance(p, scene.point_radius_m, &c);
        let h = cl.distance_m - keep_out_m;
        min_h = lower(min_h, h);
        push(cl.normal, h, 1.0, &mut problem.rows);
    }
    for n in scene.neighbours {
        let other = body_center(&n.pose_after(scene.motion.ahead_s), s);
        let d = c - other;
        let dist_m = d.norm();
        // Decoding refuses non-finite poses, so a non-finite one is not a robot we heard of.
        if !dist_m.is_finite() || dist_m - 2.0 * s.footprint_radius_m > s.fleet_range_m {
            continue;
        }
        let normal = if dist_m > 0.0 { d / dist_m } else { -e };
        // Since its pose was taken the other robot may have changed its command: lower the
        // barrier by what it could have driven at cruise speed instead. A robot not heard of
        // for over a second may no longer be running this planner: this robot takes the whole
        // of the pair's barrier.
        let age_s = n.age_s.max(0.0);
        let h = dist_m
            - (2.0 * s.footprint_radius_m + s.clearance_margin_m)
            - s.cruise_speed_mps * age_s.min(1.0)
            - n.uncertainty_m.max(0.0);
        let share = if age_s > 1.0 { 1.0 } else { s.fleet_share };
        min_h = lower(min_h, h);
        push(normal, h, share, &mut problem.rows);
        ws.pairs.push(Pair {
            normal,
            h_m: h,
            share,
        });
        ws.robots.push(Disc {
            center: other,
            radius_m: s.footprint_radius_m,
        });
    }
    min_h
}

/// The largest share of `u` (all, a half, a quarter, an eighth, then a stop) under which no
/// obstacle's barrier goes below its floor over the command's whole life, from either start
/// ([`super::timing`]), and whether that is less than all of `u`. Scaling `v` and `omega`
/// together keeps the arc and keeps every QP row (they hold at `u` and at the stop). The stop
/// is the last rung whether it passes or not.
fn held_over_life(
    u: (f64, f64),
    state: &Pose2,
    scene: &Scene<'_>,
    s: &SafetySettings,
    ws: &mut ClearanceWorkspace,
) -> ((f64, f64), bool) {
    if !s.timing.checks_life() {
        return (u, false);
    }
    for (rung, share) in [1.0, 0.5, 0.25, 0.125].into_iter().enumerate() {
        let candidate = (share * u.0, share * u.1);
        if life_holds(
            candidate,
            state,
            scene,
            &ws.pairs,
            s,
            &mut ws.life,
            &mut ws.life_centres,
        ) {
            return (candidate, rung > 0);
        }
    }
    ((0.0, 0.0), u != (0.0, 0.0))
}

/// Whether, with `u` taking effect at either of the motion's starts, every obstacle model and
/// noise point the life could reach keeps `h >= min(sample_allowance_m, h at the start)` at
/// every checked instant: a barrier that starts above the allowance stays above it, one that
/// starts below it does not fall.
///
/// For each of the fleet's robots, this robot's own approach along the line of centres, from
/// the planned state, stays within its share of the pair's barrier less the allowance at every
/// checked instant (nothing, when that is not positive). When the other robot keeps within
/// its share the same way and the shares sum to at most 1, the pair's distance, at least its
/// projection on the line, keeps the barrier at or above 0 ([`super::timing`]).
fn life_holds(
    u: (f64, f64),
    state: &Pose2,
    scene: &Scene<'_>,
    pairs: &[Pair],
    s: &SafetySettings,
    life: &mut Life,
    centres: &mut Vec<Point2<f64>>,
) -> bool {
    let keep_out_m = s.keep_out_m();
    let allowance_m = s.timing.sample_allowance_m(s);
    let motion = &scene.motion;
    for start in &motion.starts(state) {
        life.trace(start, motion.velocity, u, &s.timing, s);
        centres.clear();
        centres.extend(life.samples.iter().map(|(_, p)| body_center(p, s)));
        let Some(&c0) = centres.first() else {
            return true;
        };
        // `h` moves no faster than the body centre: a barrier farther than the centre ever
        // gets from its start cannot be reached.
        let reach_m = centres.iter().map(|c| (c - c0).norm()).fold(0.0, f64::max);
        let holds = |h_at: &dyn Fn(&Point2<f64>) -> f64| {
            let h0 = h_at(&c0);
            if h0 > reach_m + allowance_m {
                return true;
            }
            let floor = allowance_m.min(h0) - 1e-9;
            centres.iter().all(|c| h_at(c) >= floor)
        };
        let models = scene
            .models
            .iter()
            .all(|m| holds(&|c| model_clearance(m, c).distance_m - keep_out_m));
        let points = models
            && scene.points.iter().all(|p| {
                holds(&|c| circle_clearance(p, scene.point_radius_m, c).distance_m - keep_out_m)
            });
        if !points {
            return false;
        }
        let c_state = body_center(state, s);
        let reach_from_state_m = centres
            .iter()
            .map(|c| (c - c_state).norm())
            .fold(0.0, f64::max);
        // The approach is linear in the centre, so between two samples it rises at most the
        // allowance above the larger of theirs: hence the budget's `- allowance_m`.
        let robots = pairs.iter().all(|pair| {
            let budget_m = (pair.share * pair.h_m - allowance_m).max(0.0) + 1e-9;
            reach_from_state_m <= budget_m
                || centres
                    .iter()
                    .all(|c| -(c - c_state).dot(&pair.normal) <= budget_m)
        });
        if !robots {
            return false;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::Ellipse;
    use crate::safety::TimingSettings;
    use proptest::prelude::*;
    use proto::burger;

    /// The Burger's outline at `pose`, sampled every centimetre along its edges.
    fn outline_in_world(pose: &Pose2) -> Vec<Point2<f64>> {
        let n = burger::OUTLINE_IN_ROBOT.len();
        let mut out = Vec::new();
        for i in 0..n {
            let (p, q) = (
                burger::OUTLINE_IN_ROBOT[i],
                burger::OUTLINE_IN_ROBOT[(i + 1) % n],
            );
            let steps = (((q[0] - p[0]).hypot(q[1] - p[1])) / 0.01).ceil().max(1.0) as usize;
            for k in 0..steps {
                let t = k as f64 / steps as f64;
                let (x, y) =
                    pose.transform_point(p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1]));
                out.push(Point2::new(x, y));
            }
        }
        out
    }

    fn model(kind: ModelKind, e: Ellipse) -> ObstacleModel {
        ObstacleModel {
            kind,
            ellipse: e,
            coverage: 1.0,
        }
    }

    #[test]
    fn the_default_footprint_covers_the_burger() {
        let s = SafetySettings::default();
        let c = body_center(&Pose2::new(0.0, 0.0, 0.0), &s);
        for p in burger::OUTLINE_IN_ROBOT {
            let d = (p[0] - c.x).hypot(p[1] - c.y);
            assert!(d <= s.footprint_radius_m, "{p:?} is {d} m from the centre");
        }
        // And not by much: the rear corners and the wheels' outer corners touch it.
        let farthest = burger::OUTLINE_IN_ROBOT
            .iter()
            .map(|p| (p[0] - c.x).hypot(p[1] - c.y))
            .fold(0.0, f64::max);
        assert!(s.footprint_radius_m - farthest < 5e-4);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(crate::testing::proptest_cases(500)))]

        /// Two robots planned at the same instant keep the pair's barrier through both
        /// commands' lives, whatever their speeds and goals, wherever stopping would have kept
        /// each within its half (otherwise the previous commands' checks answer for the
        /// delay): at every checked instant at least the smaller of where it started and
        /// twice the allowance.
        #[test]
        fn a_pair_planned_together_keeps_its_barrier_over_the_lives(
            x in 0.25f64..0.9, y in -0.4f64..0.4,
            theta in [-3.2f64..3.2, -3.2f64..3.2],
            v in [0.0f64..0.22, 0.0f64..0.22], omega in [-2.0f64..2.0, -2.0f64..2.0],
            goal_angle in [-3.2f64..3.2, -3.2f64..3.2],
        ) {
            let s = SafetySettings::default();
            let allowance_m = s.timing.sample_allowance_m(&s);
            let scans = [Pose2::new(0.0, 0.0, theta[0]), Pose2::new(x, y, theta[1])];
            let velocities = [(v[0], omega[0]), (v[1], omega[1])];
            let goals = [0, 1].map(|i| {
                [scans[i].x_m + 2.0 * goal_angle[i].cos(), scans[i].y_m + 2.0 * goal_angle[i].sin()]
            });
            let plan = plan_pair(scans, velocities, goals, &s);
            prop_assume!(plan.h0 > 0.0);
            let budget_m = (s.fleet_share * plan.h0 - allowance_m).max(0.0);
            let (_, stopping) = over_lives(&plan, [(0.0, 0.0); 2], &s);
            prop_assume!(stopping.iter().all(|a| *a <= budget_m + 1e-9));
            let (hs, approach_m) = over_lives(&plan, commanded(&plan), &s);
            for a in approach_m {
                prop_assert!(a <= budget_m + 1e-9, "approach {a} over {budget_m}");
            }
            let floor = (2.0 * allowance_m).min(plan.h0) - 1e-8;
            for (k, h) in hs.iter().enumerate() {
                prop_assert!(*h >= floor, "sample {k}: h {h} under {floor}, from {}", plan.h0);
            }
        }

        /// `h >= 0` keeps the whole Burger (its true outline, not the disc) off the model, for
        /// ellipses of axis ratios up to 1000 and circles: checked on the outline's points with
        /// the model's own level function, independently of the distance code.
        #[test]
        fn nonnegative_h_keeps_the_burger_off_the_model(
            x in -2.0f64..2.0, y in -2.0f64..2.0, theta in -3.2f64..3.2,
            a in 0.01f64..3.0, log_ratio in 0.0f64..3.0, phi in -1.57f64..1.57,
            circle in any::<bool>(),
        ) {
            let s = SafetySettings::default();
            let b = (a / 10f64.powf(log_ratio)).max(1e-3);
            let kind = if circle { ModelKind::CircleMin } else { ModelKind::EllipseMvee };
            let e = if circle {
                Ellipse::circle(Point2::new(0.0, 0.0), a)
            } else {
                Ellipse { center: Point2::new(0.0, 0.0), a_m: a, b_m: b.min(a), phi_rad: phi }
            };
            let m = model(kind, e);
            let pose = Pose2::new(x, y, theta);
            let h = clearance_h(&m, &pose, &s);
            if h >= 0.0 {
                for p in outline_in_world(&pose) {
                    prop_assert!(e.level(&p) > 1.0, "outline point {p:?} inside the model, h = {h}");
                }
            }
        }
    }

    fn scene<'a>(models: &'a [ObstacleModel], neighbours: &'a [Neighbour]) -> Scene<'a> {
        Scene {
            models,
            points: &[],
            point_radius_m: 0.01,
            all_points: &[],
            neighbours,
            now_s: 0.0,
            sees_all_round: true,
            motion: Motion::AT_REST,
        }
    }

    /// Two robots planned at the same instant, each with the other as its neighbour.
    struct PairPlan {
        /// Each one's planned state and motion.
        planned: [(Pose2, Motion); 2],
        velocities: [(f64, f64); 2],
        commands: [SafetyCommand; 2],
        /// The pair's barrier between the planned states, m.
        h0: f64,
    }

    fn plan_pair(
        scans: [Pose2; 2],
        velocities: [(f64, f64); 2],
        goals: [[f64; 2]; 2],
        s: &SafetySettings,
    ) -> PairPlan {
        // Both robots' states are at the same instant, so the times are taken from the
        // default timing even when `s` turns the check off.
        let t = TimingSettings::default();
        let planned = [0, 1].map(|i| Motion::ahead(&scans[i], velocities[i], &t));
        let commands = [0, 1].map(|i| {
            let other = Neighbour {
                pose: scans[1 - i],
                v_mps: velocities[1 - i].0,
                omega_radps: velocities[1 - i].1,
                age_s: 0.0,
                id: 1 - i as u64,
                uncertainty_m: 0.0,
            };
            let mut sc = scene(&[], std::slice::from_ref(&other));
            sc.motion = planned[i].1;
            let mut ws = ClearanceWorkspace::default();
            clearance_command(&planned[i].0, goals[i], &sc, s, &mut ws)
        });
        let h0 = pair_h(&planned[0].0, &planned[1].0, s);
        PairPlan {
            planned,
            velocities,
            commands,
            h0,
        }
    }

    fn pair_h(a: &Pose2, b: &Pose2, s: &SafetySettings) -> f64 {
        let keep_out_m = 2.0 * s.footprint_radius_m + s.clearance_margin_m;
        (body_center(a, s) - body_center(b, s)).norm() - keep_out_m
    }

    /// Under commands `u`, with the default timing: the pair's barrier at each checked instant
    /// of the two lives, both started at the same end of the delay window (each end in turn),
    /// and each robot's largest approach along the line of centres from its planned state.
    fn over_lives(plan: &PairPlan, u: [(f64, f64); 2], s: &SafetySettings) -> (Vec<f64>, [f64; 2]) {
        let t = TimingSettings::default();
        let centres = plan.planned.map(|(state, _)| body_center(&state, s));
        let normal = (centres[0] - centres[1]).normalize();
        let (mut hs, mut approach_m) = (Vec::new(), [f64::NEG_INFINITY; 2]);
        for end in 0..2 {
            let lives = [0, 1].map(|i| {
                let mut life = Life::default();
                let (state, motion) = &plan.planned[i];
                life.trace(&motion.starts(state)[end], plan.velocities[i], u[i], &t, s);
                life.samples
            });
            for (i, life) in lives.iter().enumerate() {
                let towards = if i == 0 { -normal } else { normal };
                for (_, p) in life {
                    let a = (body_center(p, s) - centres[i]).dot(&towards);
                    approach_m[i] = approach_m[i].max(a);
                }
            }
            let n = lives[0].len().max(lives[1].len());
            // A life that has ended is at rest where it ended.
            let at = |life: &Vec<(f64, Pose2)>, k: usize| life[k.min(life.len() - 1)].1;
            hs.extend((0..n).map(|k| pair_h(&at(&lives[0], k), &at(&lives[1], k), s)));
        }
        (hs, approach_m)
    }

    fn commanded(plan: &PairPlan) -> [(f64, f64); 2] {
        plan.commands.each_ref().map(|c| (c.v_mps, c.omega_radps))
    }

    /// Found by the property below with the check turned off: two robots 5 cm of barrier
    /// apart, both still moving and both told to turn on the spot. Their body centres sit
    /// behind the wheel axes, so a turn swings each centre round, and the rows, true at the
    /// planned instant, say nothing of where the swing has taken it 0.3 s later.
    #[test]
    fn two_robots_turning_close_by_keep_their_barrier_over_the_lives() {
        let s = SafetySettings::default();
        let scans = [
            Pose2::new(0.0, 0.0, -0.828),
            Pose2::new(0.2512, -0.0998, 2.950),
        ];
        let velocities = [(0.159, -1.776), (0.135, -1.456)];
        let goals = [2.461, -2.837].map(|angle: f64| [2.0 * angle.cos(), 2.0 * angle.sin()]);
        let goals = [goals[0], [0.2512 + goals[1][0], -0.0998 + goals[1][1]]];
        let floor_m = 2.0 * s.timing.sample_allowance_m(&s) - 1e-8;
        let lowest = |plan: &PairPlan| {
            let (hs, _) = over_lives(plan, commanded(plan), &s);
            hs.iter().copied().fold(f64::INFINITY, f64::min)
        };
        let unchecked = SafetySettings {
            timing: TimingSettings {
                check_interval_s: 0.0,
                ..s.timing
            },
            ..s
        };
        let rows_only = plan_pair(scans, velocities, goals, &unchecked);
        assert!(rows_only.h0 > 0.04, "{}", rows_only.h0);
        assert!(lowest(&rows_only) < -0.02, "{}", lowest(&rows_only));
        let checked = plan_pair(scans, velocities, goals, &s);
        assert!(lowest(&checked) >= floor_m, "{}", lowest(&checked));
        assert!(
            checked.commands.iter().any(|c| c.slowed),
            "{:?}",
            checked.commands
        );
    }

    /// A pole ahead of a robot at the origin facing +x whose barrier is `h_m` there.
    fn pole_ahead(h_m: f64, s: &SafetySettings) -> ObstacleModel {
        let c = body_center(&Pose2::default(), s);
        let r = 0.1;
        model(
            ModelKind::CircleMin,
            Ellipse {
                center: Point2::new(c.x + s.keep_out_m() + h_m + r, 0.0),
                a_m: r,
                b_m: r,
                phi_rad: 0.0,
            },
        )
    }

    #[test]
    fn a_command_whose_life_would_cross_the_margin_is_slowed_to_a_stop() {
        let s = SafetySettings::default();
        let pole = [pole_ahead(0.02, &s)];
        let t = &s.timing;
        // Driving at cruise towards it: the QP at this pose admits 0.04 m/s, but by the latest
        // delay the robot is 1.5 cm on and braking takes another 0.6 cm.
        let mut moving = scene(&pole, &[]);
        moving.motion = Motion {
            velocity: (0.2, 0.0),
            start_offsets_s: [
                t.command_delay_min_s - t.command_delay_s,
                t.command_delay_max_s - t.command_delay_s,
            ],
            ahead_s: t.command_delay_s,
        };
        let mut ws = ClearanceWorkspace::default();
        let cmd = clearance_command(&Pose2::default(), [3.0, 0.0], &moving, &s, &mut ws);
        assert_eq!(cmd.status, StepStatus::Solved);
        assert!(cmd.slowed && cmd.v_mps == 0.0, "{cmd:?}");
        // At rest the QP's answer stands: 0.3 s at 0.04 m/s keeps the pole beyond the margin.
        let cmd = clearance_command(
            &Pose2::default(),
            [3.0, 0.0],
            &scene(&pole, &[]),
            &s,
            &mut ws,
        );
        assert!(!cmd.slowed && cmd.v_mps > 0.03, "{cmd:?}");
        // Without the check the moving robot is given the QP's answer.
        let unchecked = SafetySettings {
            timing: TimingSettings {
                check_interval_s: 0.0,
                ..s.timing
            },
            ..s
        };
        let cmd = clearance_command(&Pose2::default(), [3.0, 0.0], &moving, &unchecked, &mut ws);
        assert!(!cmd.slowed && cmd.v_mps > 0.03, "{cmd:?}");
    }

    #[test]
    fn a_wall_dead_ahead_is_a_brake_not_a_swerve_into_it() {
        let s = SafetySettings::default();
        // A 2 m wall across the way, 0.2 m beyond the margin from the body centre.
        let wall = model(
            ModelKind::EllipseMvee,
            Ellipse {
                center: Point2::new(0.5, 0.0),
                a_m: 1.0,
                b_m: 0.02,
                phi_rad: std::f64::consts::FRAC_PI_2,
            },
        );
        let state = Pose2::new(
            0.5 - 0.02 - s.keep_out_m() - 0.03 - s.footprint_offset_m,
            0.0,
            0.0,
        );
        let cmd = clearance_command(
            &state,
            [3.0, 0.0],
            &scene(&[wall], &[]),
            &s,
            &mut ClearanceWorkspace::default(),
        );
        assert_eq!(cmd.status, StepStatus::Solved);
        // h = 0.03 m: the row allows v <= alpha h = 0.06 m/s (plus the small turn term).
        assert!(cmd.v_mps <= 0.07, "{cmd:?}");
        assert!((cmd.min_h - 0.03).abs() < 1e-9, "{cmd:?}");
    }

    #[test]
    fn two_robots_head_on_each_brake_within_their_share() {
        let s = SafetySettings::default();
        let me = Pose2::new(0.0, 0.0, 0.0);
        let other = Neighbour {
            pose: Pose2::new(0.45, 0.0, std::f64::consts::PI),
            v_mps: 0.2,
            omega_radps: 0.0,
            age_s: 0.0,
            id: 1,
            uncertainty_m: 0.0,
        };
        let cmd = clearance_command(
            &me,
            [2.0, 0.0],
            &scene(&[], &[other]),
            &s,
            &mut ClearanceWorkspace::default(),
        );
        assert_eq!(cmd.status, StepStatus::Solved);
        // Both body centres sit behind their wheel axes: 0.45 m plus both offsets apart.
        let centres_m = 0.45 - 2.0 * s.footprint_offset_m;
        let gap = centres_m - 2.0 * s.footprint_radius_m - s.clearance_margin_m;
        assert!((cmd.min_h - gap).abs() < 1e-9, "{cmd:?}");
        // Closing speed along the line at most half of alpha h.
        assert!(cmd.v_mps <= 0.5 * s.clearance_gain * gap + 1e-3, "{cmd:?}");
    }

    #[test]
    fn inside_the_margin_the_fallback_stops() {
        let s = SafetySettings::default();
        let post = model(
            ModelKind::CircleMin,
            Ellipse::circle(Point2::new(0.12, 0.0), 0.02),
        );
        let cmd = clearance_command(
            &Pose2::new(0.0, 0.0, 0.0),
            [2.0, 0.0],
            &scene(&[post], &[]),
            &s,
            &mut ClearanceWorkspace::default(),
        );
        assert!(cmd.min_h < 0.0);
        assert_eq!(cmd.v_mps, 0.0);
        assert!(cmd.fallback, "{cmd:?}");
    }

    /// A model whose distance is not finite (corrupt data from anywhere upstream) must stop
    /// the robot, not vanish from the QP as "far".
    #[test]
    fn a_non_finite_model_stops_the_robot() {
        let s = SafetySettings::default();
        let bad = model(
            ModelKind::CircleMin,
            Ellipse::circle(Point2::new(f64::NAN, 0.0), 0.1),
        );
        let cmd = clearance_command(
            &Pose2::new(0.0, 0.0, 0.0),
            [2.0, 0.0],
            &scene(&[bad], &[]),
            &s,
            &mut ClearanceWorkspace::default(),
        );
        assert!(cmd.fallback, "{cmd:?}");
        assert_eq!((cmd.v_mps, cmd.omega_radps), (0.0, 0.0));
        assert!(cmd.min_h.is_nan());
    }

    /// An old pose of another robot counts for what it could have driven since.
    #[test]
    fn an_old_neighbour_pose_is_a_nearer_one() {
        let s = SafetySettings::default();
        let at = |age_s: f64| {
            let other = Neighbour {
                pose: Pose2::new(1.0, 0.0, std::f64::consts::PI),
                v_mps: 0.0,
                omega_radps: 0.0,
                age_s,
                id: 1,
                uncertainty_m: 0.0,
            };
            clearance_command(
                &Pose2::new(0.0, 0.0, 0.0),
                [2.0, 0.0],
                &scene(&[], &[other]),
                &s,
                &mut ClearanceWorkspace::default(),
            )
            .min_h
        };
        assert!((at(0.0) - at(0.5) - 0.5 * s.cruise_speed_mps).abs() < 1e-9);
    }

    /// No grid is built for an absurd goal: the guidance falls back to its bearing.
    #[test]
    fn an_absurdly_far_goal_plans_without_panicking() {
        let s = SafetySettings::default();
        let cmd = clearance_command(
            &Pose2::new(0.0, 0.0, 0.0),
            [1e36, 0.0],
            &scene(&[], &[]),
            &s,
            &mut ClearanceWorkspace::default(),
        );
        assert_eq!(cmd.status, StepStatus::Solved);
    }
}
