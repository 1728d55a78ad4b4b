//! The QP of the clearance controller, over both inputs of the unicycle, `u = [v, omega]`:
//!
//! `min w_v (v - v_ref)^2 + w_omega (omega - omega_ref)^2`
//! subject to `v_min <= v <= v_max` (`v_min` 0 but in a recovery, which backs off), `|omega| <= omega_max` and one row `a v + b omega + c >= 0`
//! per barrier.
//!
//! Stopping (`u = 0`) satisfies a row exactly when its `c >= 0`, that is when its barrier
//! holds, so the QP is feasible at every safe state. [`solve_vw_exact`] solves it in closed
//! form (a projection onto a convex polygon); [`VwWorkspace`] with Clarabel is the
//! independent solver the property tests hold it to.

use super::StepStatus;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// One step's QP over `[v, omega]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VwProblem {
    pub v_ref: f64,
    pub omega_ref: f64,
    /// At most 0: below 0 only while a recovery backs the robot off.
    pub v_min: f64,
    pub v_max: f64,
    pub omega_max: f64,
    pub v_weight: f64,
    pub omega_weight: f64,
    /// `[a, b, c]` of each row `a v + b omega + c >= 0`.
    pub rows: Vec<[f64; 3]>,
}

/// The command the QP chose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VwSolution {
    pub v_mps: f64,
    pub omega_radps: f64,
}

impl VwProblem {
    /// The smallest row value at `(v, omega)`; +inf with no rows.
    pub fn min_row(&self, v: f64, omega: f64) -> f64 {
        self.rows
            .iter()
            .map(|[a, b, c]| a * v + b * omega + c)
            .fold(f64::INFINITY, f64::min)
    }

    fn check_finite(&self) -> Result<(), StepStatus> {
        let scalars = [
            self.v_ref,
            self.omega_ref,
            self.v_min,
            self.v_max,
            self.omega_max,
            self.v_weight,
            self.omega_weight,
        ];
        if scalars.iter().all(|x| x.is_finite())
            && self.rows.iter().flatten().all(|x| x.is_finite())
            && self.v_weight > 0.0
            && self.omega_weight > 0.0
            && self.v_max >= 0.0
            && self.v_min <= 0.0
            && self.omega_max >= 0.0
        {
            Ok(())
        } else {
            Err(StepStatus::SolverError(
                "non-finite or non-positive QP data".into(),
            ))
        }
    }
}

/// Scratch polygons of [`solve_vw_exact_in`], kept to avoid allocating per step.
#[derive(Clone, Debug, Default)]
pub struct PolygonScratch {
    polygon: Vec<[f64; 2]>,
    clipped: Vec<[f64; 2]>,
}

/// Solves `problem` exactly. In the scaled coordinates `(sqrt(w_v) v, sqrt(w_omega) omega)`
/// the cost is the squared distance to the scaled reference, and the feasible set is the
/// bound box cut by every row's half-plane: a convex polygon, built by clipping the box one
/// half-plane at a time. The optimum is the reference if it lies inside, else the closest
/// point of the polygon's boundary. O(rows x vertices); empty polygon: infeasible.
pub fn solve_vw_exact(problem: &VwProblem) -> Result<VwSolution, StepStatus> {
    solve_vw_exact_in(problem, &mut PolygonScratch::default())
}

/// [`solve_vw_exact`] with kept scratch buffers.
pub fn solve_vw_exact_in(
    problem: &VwProblem,
    scratch: &mut PolygonScratch,
) -> Result<VwSolution, StepStatus> {
    problem.check_finite()?;
    let (sv, sw) = (problem.v_weight.sqrt(), problem.omega_weight.sqrt());
    let (v_lo, v_hi, w_hi) = (
        problem.v_min * sv,
        problem.v_max * sv,
        problem.omega_max * sw,
    );
    let polygon = &mut scratch.polygon;
    polygon.clear();
    polygon.extend_from_slice(&[[v_lo, -w_hi], [v_hi, -w_hi], [v_hi, w_hi], [v_lo, w_hi]]);
    for &[a, b, c] in &problem.rows {
        // The row in scaled coordinates: (a / sv) x + (b / sw) y + c >= 0.
        let (ax, by) = (a / sv, b / sw);
        if ax == 0.0 && by == 0.0 {
            if c < 0.0 {
                return Err(StepStatus::Infeasible);
            }
            continue;
        }
        // Rounding may leave a vertex a hair outside a row it lies on: that is kept.
        let tolerance = 1e-12 * (1.0 + c.abs());
        let side = |p: &[f64; 2]| ax * p[0] + by * p[1] + c;
        let clipped = &mut scratch.clipped;
        clipped.clear();
        for i in 0..polygon.len() {
            let (p, q) = (polygon[i], polygon[(i + 1) % polygon.len()]);
            let (sp, sq) = (side(&p), side(&q));
            if sp >= -tolerance {
                clipped.push(p);
            }
            if (sp >= -tolerance) != (sq >= -tolerance) {
                let t = sp / (sp - sq);
                if t.is_finite() {
                    clipped.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
                }
            }
        }
        std::mem::swap(polygon, clipped);
        if polygon.is_empty() {
            return Err(StepStatus::Infeasible);
        }
    }
    let target = [problem.v_ref * sv, problem.omega_ref * sw];
    let inside = polygon.len() >= 3 && {
        // Counter-clockwise by construction (the box is, and clipping keeps the order).
        (0..polygon.len()).all(|i| {
            let (p, q) = (polygon[i], polygon[(i + 1) % polygon.len()]);
            (q[0] - p[0]) * (target[1] - p[1]) - (q[1] - p[1]) * (target[0] - p[0]) >= 0.0
        })
    };
    let best = if inside {
        target
    } else {
        let mut best = polygon[0];
        let mut best_d2 = f64::INFINITY;
        for i in 0..polygon.len() {
            let (p, q) = (polygon[i], polygon[(i + 1) % polygon.len()]);
            let e = [q[0] - p[0], q[1] - p[1]];
            let len2 = e[0] * e[0] + e[1] * e[1];
            let t = if len2 > 0.0 {
                (((target[0] - p[0]) * e[0] + (target[1] - p[1]) * e[1]) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let c = [p[0] + t * e[0], p[1] + t * e[1]];
            let d2 = (c[0] - target[0]).powi(2) + (c[1] - target[1]).powi(2);
            if d2 < best_d2 {
                best_d2 = d2;
                best = c;
            }
        }
        best
    };
    Ok(VwSolution {
        v_mps: (best[0] / sv).clamp(problem.v_min, problem.v_max),
        omega_radps: (best[1] / sw).clamp(-problem.omega_max, problem.omega_max),
    })
}

/// A Clarabel solver for [`VwProblem`], kept between steps while the number of rows stays the
/// same (same sparsity) and rebuilt when it changes.
#[derive(Default)]
pub struct VwWorkspace {
    solver: Option<(usize, DefaultSolver<f64>)>,
}

impl std::fmt::Debug for VwWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VwWorkspace")
            .field("rows", &self.solver.as_ref().map(|s| s.0))
            .finish()
    }
}

struct VwData {
    p: CscMatrix<f64>,
    q: [f64; 2],
    a: CscMatrix<f64>,
    b: Vec<f64>,
}

/// Clarabel's form `min 1/2 x^T P x + q^T x`, `A x + s = b`, `s >= 0`: the four bounds, then
/// `-a v - b omega <= c` per row. Every row keeps both entries, zero or not, so that problems
/// with as many rows share one sparsity pattern.
fn vw_data(problem: &VwProblem) -> VwData {
    let p = CscMatrix::new(
        2,
        2,
        vec![0, 1, 2],
        vec![0, 1],
        vec![2.0 * problem.v_weight, 2.0 * problem.omega_weight],
    );
    let q = [
        -2.0 * problem.v_weight * problem.v_ref,
        -2.0 * problem.omega_weight * problem.omega_ref,
    ];
    let m = 4 + problem.rows.len();
    let mut b = vec![
        problem.v_max,
        -problem.v_min,
        problem.omega_max,
        problem.omega_max,
    ];
    // Column v: rows 0 (v <= max), 1 (-v <= -v_min), then each barrier row.
    let mut rowval = vec![0, 1];
    let mut nzval = vec![1.0, -1.0];
    for (k, row) in problem.rows.iter().enumerate() {
        rowval.push(4 + k);
        nzval.push(-row[0]);
    }
    let v_nnz = rowval.len();
    // Column omega: rows 2 (omega <= max), 3 (-omega <= max), then each barrier row.
    rowval.extend([2, 3]);
    nzval.extend([1.0, -1.0]);
    for (k, row) in problem.rows.iter().enumerate() {
        rowval.push(4 + k);
        nzval.push(-row[1]);
        b.push(row[2]);
    }
    let a = CscMatrix::new(m, 2, vec![0, v_nnz, rowval.len()], rowval, nzval);
    VwData { p, q, a, b }
}

fn vw_settings() -> Result<clarabel::solver::DefaultSettings<f64>, StepStatus> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .build()
        .map_err(|e| StepStatus::SolverError(format!("settings: {e:?}")))
}

fn read_vw(solver: &DefaultSolver<f64>, problem: &VwProblem) -> Result<VwSolution, StepStatus> {
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(VwSolution {
            v_mps: solver.solution.x[0].clamp(problem.v_min, problem.v_max),
            omega_radps: solver.solution.x[1].clamp(-problem.omega_max, problem.omega_max),
        }),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Err(StepStatus::Infeasible)
        }
        other => Err(StepStatus::SolverError(format!("{other:?}"))),
    }
}

impl VwWorkspace {
    /// Solves `problem` with Clarabel, reusing the previous solver when it can.
    pub fn solve(&mut self, problem: &VwProblem) -> Result<VwSolution, StepStatus> {
        problem.check_finite()?;
        let data = vw_data(problem);
        let rows = problem.rows.len();
        if let Some((n, solver)) = &mut self.solver {
            if *n == rows
                && solver
                    .update_q(&data.q.to_vec())
                    .and_then(|_| solver.update_A(&data.a.nzval))
                    .and_then(|_| solver.update_b(&data.b))
                    .is_ok()
            {
                solver.solve();
                // A kept solver keeps its first problem's equilibration, which can stall on a
                // later one: a failure is retried once on a fresh solver.
                if !matches!(read_vw(solver, problem), Err(StepStatus::SolverError(_))) {
                    return read_vw(solver, problem);
                }
            }
        }
        let cones = [SupportedConeT::NonnegativeConeT(data.b.len())];
        let mut solver =
            DefaultSolver::new(&data.p, &data.q, &data.a, &data.b, &cones, vw_settings()?)
                .map_err(|e| StepStatus::SolverError(format!("setup: {e}")))?;
        solver.solve();
        let answer = read_vw(&solver, problem);
        self.solver = Some((rows, solver));
        answer
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn problem(v_ref: f64, omega_ref: f64, rows: Vec<[f64; 3]>) -> VwProblem {
        VwProblem {
            v_ref,
            omega_ref,
            v_min: 0.0,
            v_max: 0.2,
            omega_max: 2.84,
            v_weight: 25.0,
            omega_weight: 0.125,
            rows,
        }
    }

    fn cost(p: &VwProblem, s: &VwSolution) -> f64 {
        p.v_weight * (s.v_mps - p.v_ref).powi(2)
            + p.omega_weight * (s.omega_radps - p.omega_ref).powi(2)
    }

    /// The best command on a fine grid of the box (the cost's minimum over feasible grid
    /// points), or None when no grid point is feasible.
    fn brute_force(p: &VwProblem) -> Option<VwSolution> {
        let n = 600;
        let mut best: Option<(f64, VwSolution)> = None;
        for i in 0..=n {
            for j in 0..=n {
                let s = VwSolution {
                    v_mps: p.v_min + (p.v_max - p.v_min) * i as f64 / n as f64,
                    omega_radps: -p.omega_max + 2.0 * p.omega_max * j as f64 / n as f64,
                };
                if p.min_row(s.v_mps, s.omega_radps) >= 0.0 {
                    let c = cost(p, &s);
                    if best.is_none_or(|(b, _)| c < b) {
                        best = Some((c, s));
                    }
                }
            }
        }
        best.map(|(_, s)| s)
    }

    fn rows_strategy() -> impl Strategy<Value = Vec<[f64; 3]>> {
        prop::collection::vec(
            (-1.0f64..1.0, -0.1f64..0.1, -0.2f64..0.4).prop_map(|(a, b, c)| [a, b, c]),
            0..8,
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(crate::testing::proptest_cases(200)))]

        /// The closed form against Clarabel (kept between cases, as the planner keeps it) and
        /// against a grid search: same optimum, every row held.
        #[test]
        fn exact_matches_clarabel_and_brute_force(
            v_ref in -0.1f64..0.3, omega_ref in -4.0f64..4.0, rows in rows_strategy(),
            reverse in any::<bool>(),
        ) {
            // With `reverse`, the box of a recovery, which may back off.
            let p = VwProblem { v_min: if reverse { -0.08 } else { 0.0 }, ..problem(v_ref, omega_ref, rows) };
            let exact = solve_vw_exact(&p);
            let clarabel = VwWorkspace::default().solve(&p);
            match (&exact, &clarabel) {
                (Ok(e), Ok(c)) => {
                    prop_assert!(p.min_row(e.v_mps, e.omega_radps) >= -1e-9, "{e:?} breaks a row");
                    // Clarabel stops within its tolerance of the optimum; compare costs, which
                    // are flat there, and the points loosely.
                    prop_assert!(cost(&p, e) <= cost(&p, c) + 1e-6, "exact {e:?} clarabel {c:?}");
                    prop_assert!((e.v_mps - c.v_mps).abs() < 2e-3 && (e.omega_radps - c.omega_radps).abs() < 2e-2,
                        "exact {e:?} clarabel {c:?}");
                    if let Some(g) = brute_force(&p) {
                        prop_assert!(cost(&p, e) <= cost(&p, &g) + 1e-9, "exact {e:?} grid {g:?}");
                    }
                }
                (Err(StepStatus::Infeasible), Err(StepStatus::Infeasible)) => {
                    prop_assert!(brute_force(&p).is_none());
                }
                // Clarabel may call a sliver of a set either way; then the set is a sliver.
                (e, c) => {
                    let grid = brute_force(&p);
                    prop_assert!(grid.is_none_or(|g| p.min_row(g.v_mps, g.omega_radps) < 1e-3),
                        "exact {e:?} clarabel {c:?} grid {grid:?}");
                }
            }
        }

        /// Rows that stopping satisfies (c >= 0) never make the QP infeasible.
        #[test]
        fn stopping_is_always_an_answer_at_a_safe_state(
            v_ref in 0.0f64..0.2, omega_ref in -4.0f64..4.0,
            rows in prop::collection::vec((-1.0f64..1.0, -0.1f64..0.1, 0.0f64..0.4).prop_map(|(a, b, c)| [a, b, c]), 0..30),
        ) {
            let p = problem(v_ref, omega_ref, rows);
            let s = solve_vw_exact(&p);
            prop_assert!(s.is_ok(), "{s:?}");
        }
    }

    #[test]
    fn worked_cases() {
        // No rows: the reference, clamped to the box.
        let s = solve_vw_exact(&problem(0.3, -5.0, vec![])).expect("feasible");
        assert_eq!((s.v_mps, s.omega_radps), (0.2, -2.84));
        // A wall ahead: v <= 0.05 (row -v + 0.05 >= 0); omega untouched.
        let s = solve_vw_exact(&problem(0.2, 1.0, vec![[-1.0, 0.0, 0.05]])).expect("feasible");
        assert!((s.v_mps - 0.05).abs() < 1e-12 && (s.omega_radps - 1.0).abs() < 1e-12);
        // A row no command meets: infeasible.
        let e = solve_vw_exact(&problem(0.2, 0.0, vec![[0.0, 0.0, -1.0]]));
        assert_eq!(e, Err(StepStatus::Infeasible));
        let e = solve_vw_exact(&problem(0.2, 0.0, vec![[-1.0, 0.0, -0.01]]));
        assert_eq!(e, Err(StepStatus::Infeasible));
        // Stopping exactly on the boundary of a row (c = 0) is feasible.
        let s = solve_vw_exact(&problem(0.2, 0.0, vec![[-1.0, 0.0, 0.0]])).expect("feasible");
        assert_eq!(s.v_mps, 0.0);
    }

    #[test]
    fn bad_data_is_a_solver_error() {
        let mut p = problem(0.2, 0.0, vec![[f64::NAN, 0.0, 1.0]]);
        assert!(matches!(
            solve_vw_exact(&p),
            Err(StepStatus::SolverError(_))
        ));
        p.rows.clear();
        p.v_weight = 0.0;
        assert!(matches!(
            VwWorkspace::default().solve(&p),
            Err(StepStatus::SolverError(_))
        ));
    }
}
