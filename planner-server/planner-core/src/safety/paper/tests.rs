use super::*;
use crate::perception::Ellipse;
use nalgebra::Point2;
use proptest::prelude::*;

/// One step from a fresh solver with the default settings.
fn command(state: &Pose2, goal: [f64; 2], obstacles: &[ObstacleModel]) -> SafetyCommand {
    paper_command(
        state,
        goal,
        obstacles,
        &SafetySettings::default(),
        &mut QpWorkspace::default(),
    )
}

fn model(kind: ModelKind, x: f64, y: f64, a: f64, b: f64, phi: f64) -> ObstacleModel {
    ObstacleModel {
        kind,
        ellipse: Ellipse {
            center: Point2::new(x, y),
            a_m: a,
            b_m: b,
            phi_rad: phi,
        },
        coverage: 1.0,
    }
}

/// The best omega by exhaustive search: the closest to omega_ref (the QP's cost, since
/// delta is decoupled) among grid values that satisfy every row.
fn brute_force(problem: &QpProblem) -> Option<f64> {
    let n = 200_000;
    (0..=n)
        .map(|i| -problem.omega_max + 2.0 * problem.omega_max * i as f64 / n as f64)
        .filter(|w| problem.rows.iter().all(|&(g, c)| g * w + c >= 0.0))
        .min_by(|a, b| {
            (a - problem.omega_ref)
                .abs()
                .total_cmp(&(b - problem.omega_ref).abs())
        })
}

fn obstacle_strategy() -> impl Strategy<Value = ObstacleModel> {
    (
        prop::sample::select(vec![ModelKind::CircleMin, ModelKind::EllipseMvee]),
        -1.5f64..1.5,
        -1.5f64..1.5,
        0.02f64..0.3,
        0.2f64..1.0,
        -1.6f64..1.6,
    )
        .prop_map(|(kind, x, y, a, ratio, phi)| {
            let b = if kind == ModelKind::CircleMin {
                a
            } else {
                a * ratio
            };
            model(kind, x, y, a, b, phi)
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(crate::testing::proptest_cases(200)))]

    #[test]
    fn qp_matches_brute_force_and_every_row_holds(
        x in -1.0f64..1.0, y in -1.0f64..1.0, theta in -3.2f64..3.2,
        gx in -2.0f64..2.0, gy in -2.0f64..2.0,
        obstacles in prop::collection::vec(obstacle_strategy(), 0..6),
    ) {
      for qp_solver in [QpSolver::Exact, QpSolver::Clarabel] {
        let s = SafetySettings { qp_solver, ..SafetySettings::default() };
        let state = Pose2::new(x, y, theta);
        let cmd = paper_command(&state, [gx, gy], &obstacles, &s, &mut QpWorkspace::default());
        if cmd.status == StepStatus::AtGoal {
            prop_assert_eq!((cmd.v_mps, cmd.omega_radps), (0.0, 0.0));
            continue;
        }
        let v = cmd.v_mps.max(speed_for_distance((gx - x).hypot(gy - y), &s));
        let problem = QpProblem {
            omega_ref: cmd.omega_ref_radps,
            omega_max: s.omega_max_radps,
            h_weight: s.h_weight,
            p_weight: s.p_weight,
            clf_rhs: 0.0,
            rows: obstacles
                .iter()
                .map(|m| barrier_for(m, &state, v, &s))
                .map(|b| (b.lg_h, b.lf_h + s.c2 * b.h))
                .collect(),
        };
        let best = brute_force(&problem);
        match (&cmd.status, best) {
            (StepStatus::Solved, Some(w)) => {
                prop_assert!((cmd.omega_radps - w).abs() < 1e-3, "qp {} vs brute force {}", cmd.omega_radps, w);
                for &(g, c) in &problem.rows {
                    prop_assert!(g * cmd.omega_radps + c >= -1e-6 * (1.0 + c.abs()), "row {g} {c}");
                }
                prop_assert!(!cmd.fallback);
            }
            (StepStatus::Infeasible, None) | (StepStatus::SolverError(_), _) => {
                prop_assert!(cmd.fallback);
                prop_assert_eq!(cmd.v_mps, 0.0);
                prop_assert_eq!(cmd.omega_radps.abs(), s.omega_max_radps);
            }
            // The grid can miss a feasible sliver, or the solver declare infeasible a
            // set thinner than its tolerance: both only when the set is a near-point.
            (StepStatus::Infeasible, Some(w)) => {
                let slack = problem.rows.iter().map(|&(g, c)| g * w + c).fold(f64::INFINITY, f64::min);
                prop_assert!(slack < 1e-6, "infeasible but brute force found {w} with slack {slack}");
            }
            (StepStatus::Solved, None) => {
                let w = cmd.omega_radps;
                let slack = problem.rows.iter().map(|&(g, c)| g * w + c).fold(f64::INFINITY, f64::min);
                prop_assert!(slack > -1e-6, "solved but rows break: {slack}");
            }
            (StepStatus::AtGoal | StepStatus::SensorFault(_) | StepStatus::Stuck, _) => unreachable!(),
        }
      }
    }
}

#[test]
fn inside_an_obstacle_with_no_escape_gives_the_fallback_not_u_ref() {
    let s = SafetySettings::default();
    // The robot sits on the centre of a big circle, heading for a goal straight ahead:
    // h < 0 and L_g h = 0 there, so no omega can satisfy the row.
    let obstacles = [model(ModelKind::CircleMin, 0.0, 0.0, 0.5, 0.5, 0.0)];
    let cmd = command(&Pose2::new(0.0, 0.0, 0.0), [2.0, 0.0], &obstacles);
    assert_eq!(cmd.status, StepStatus::Infeasible);
    assert!(cmd.fallback);
    assert_eq!(cmd.v_mps, 0.0);
    assert_eq!(cmd.omega_radps.abs(), s.omega_max_radps);
}

#[test]
fn turns_away_from_an_obstacle_on_the_left() {
    let obstacles = [model(ModelKind::CircleMin, 0.0, 0.05, 0.3, 0.3, 0.0)];
    let cmd = command(&Pose2::new(0.0, 0.0, 0.0), [2.0, 0.0], &obstacles);
    assert!(cmd.fallback);
    assert!(cmd.omega_radps < 0.0, "obstacle on the left: turn right");
}

#[test]
fn free_space_follows_the_reference_and_the_goal_stops_the_robot() {
    let s = SafetySettings::default();
    let cmd = command(&Pose2::new(0.0, 0.0, 0.0), [-1.2, 1.2], &[]);
    assert_eq!(cmd.status, StepStatus::Solved);
    let want = cmd
        .omega_ref_radps
        .clamp(-s.omega_max_radps, s.omega_max_radps);
    assert!(
        (cmd.omega_radps - want).abs() < 1e-6,
        "{} vs {want}",
        cmd.omega_radps
    );
    assert_eq!(cmd.v_mps, s.cruise_speed_mps);
    let near = command(&Pose2::new(-1.0, 1.0, 2.3), [-1.2, 1.2], &[]);
    assert!(near.v_mps < s.cruise_speed_mps && near.v_mps > 0.0);
    let there = command(&Pose2::new(-1.19, 1.2, 0.0), [-1.2, 1.2], &[]);
    assert_eq!(there.status, StepStatus::AtGoal);
    assert_eq!((there.v_mps, there.omega_radps), (0.0, 0.0));
}

#[test]
fn a_barrier_ahead_bends_the_command_away_from_u_ref() {
    // Goal straight ahead, obstacle slightly left of the path, 0.6 m out: its row
    // demands omega <= -2.5 (worked by hand), within the bound.
    let obstacles = [model(ModelKind::EllipseMvee, 0.6, 0.05, 0.1, 0.05, 0.0)];
    let cmd = command(&Pose2::new(0.0, 0.0, 0.0), [2.0, 0.0], &obstacles);
    assert_eq!(cmd.status, StepStatus::Solved);
    assert!(cmd.omega_ref_radps.abs() < 1e-9);
    assert!(
        cmd.omega_radps < -1e-3,
        "should turn right, got {}",
        cmd.omega_radps
    );
}
