//! The QP of eq. (11) in the form Clarabel takes: minimise `1/2 x^T P x + q^T x` subject to
//! `A x + s = b`, `s >= 0`, over `x = [omega, delta]`.

use super::StepStatus;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// One step's QP: `min H/2 (omega - omega_ref)^2 + p delta^2` subject to the CLF row
/// `clf_rhs <= delta` (`clf_rhs = L_f V + c1 V`, eq. 11 with `L_g V = 0`), one CBF row
/// `g omega + c >= 0` per obstacle, and `|omega| <= omega_max`.
#[derive(Clone, Debug, PartialEq)]
pub struct QpProblem {
    pub omega_ref: f64,
    pub omega_max: f64,
    pub h_weight: f64,
    pub p_weight: f64,
    pub clf_rhs: f64,
    /// `(g, c)` of each CBF row `g omega + c >= 0`.
    pub rows: Vec<(f64, f64)>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpSolution {
    pub omega: f64,
    pub delta: f64,
}

/// Solves `problem` with Clarabel. Infeasibility and solver failures are returned as the
/// [`StepStatus`] they are, never as a panic.
pub fn solve_qp(problem: &QpProblem) -> Result<QpSolution, StepStatus> {
    check_finite(problem)?;
    let QpData { p, q, a, b, delta0 } = qp_data(problem);
    let cones = [SupportedConeT::NonnegativeConeT(b.len())];
    let settings = settings()?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
        .map_err(|e| StepStatus::SolverError(format!("setup: {e}")))?;
    solver.solve();
    read_solution(&solver, problem, delta0)
}

/// Solves `problem` exactly, without an iterative solver. Because `L_g V = 0` (eq. 10: the
/// CLF does not depend on `omega`), the slack decouples: `delta = max(0, clf_rhs)`. What
/// is left is one variable, `min (omega - omega_ref)^2` over the intersection of
/// `|omega| <= omega_max` and the half-lines `g omega + c >= 0`: an interval, so the
/// answer is `omega_ref` clamped to it, or infeasible when it is empty. O(rows), and exact
/// where an interior-point solver stops ~1e-5 inside an active bound. Clarabel
/// ([`solve_qp`]) stays for QPs that are not of this form.
pub fn solve_exact(problem: &QpProblem) -> Result<QpSolution, StepStatus> {
    check_finite(problem)?;
    let (mut lo, mut hi) = (-problem.omega_max, problem.omega_max);
    for &(g, c) in &problem.rows {
        if g > 0.0 {
            lo = lo.max(-c / g);
        } else if g < 0.0 {
            hi = hi.min(-c / g);
        } else if c < 0.0 {
            // A row with no omega in it holds or fails whatever the robot does.
            return Err(StepStatus::Infeasible);
        }
    }
    // A set thinner than rounding is a point, not an empty set.
    let tolerance = 1e-12 * (1.0 + lo.abs().max(hi.abs()));
    if lo > hi + tolerance || lo.is_nan() || hi.is_nan() {
        return Err(StepStatus::Infeasible);
    }
    let omega = if lo > hi {
        0.5 * (lo + hi)
    } else {
        problem.omega_ref.clamp(lo, hi)
    };
    Ok(QpSolution {
        omega,
        delta: problem.clf_rhs.max(0.0),
    })
}

/// The Clarabel data of `problem`. Every CBF row keeps its `omega` entry, zero or not, so
/// that problems with the same number of rows share one sparsity pattern.
struct QpData {
    p: CscMatrix<f64>,
    q: [f64; 2],
    a: CscMatrix<f64>,
    b: Vec<f64>,
    delta0: f64,
}

fn qp_data(problem: &QpProblem) -> QpData {
    // Clarabel takes the upper triangle of P.
    let p = CscMatrix::new(
        2,
        2,
        vec![0, 1, 2],
        vec![0, 1],
        vec![problem.h_weight, 2.0 * problem.p_weight],
    );
    // The slack is solved as `delta = delta0 + d` with `delta0 = max(0, clf_rhs)`, its
    // optimum when the rows are feasible. Far from the goal `p delta^2` is a large constant
    // (V is metres squared), and an interior-point solver stops on a relative gap: left in,
    // that constant would cost omega three digits. The shift changes nothing else:
    // `p (delta0 + d)^2 = p d^2 + 2 p delta0 d + const`.
    let delta0 = problem.clf_rhs.max(0.0);
    let q = [
        -problem.h_weight * problem.omega_ref,
        2.0 * problem.p_weight * delta0,
    ];
    // Rows (A x <= b): omega <= max, -omega <= max, -d <= delta0 - clf_rhs, -g omega <= c.
    let m = 3 + problem.rows.len();
    let mut rowval: Vec<usize> = vec![0, 1];
    let mut nzval: Vec<f64> = vec![1.0, -1.0];
    let mut b = vec![
        problem.omega_max,
        problem.omega_max,
        delta0 - problem.clf_rhs,
    ];
    for (k, &(g, c)) in problem.rows.iter().enumerate() {
        rowval.push(3 + k);
        nzval.push(-g);
        b.push(c);
    }
    let omega_nnz = rowval.len();
    rowval.push(2);
    nzval.push(-1.0);
    let a = CscMatrix::new(m, 2, vec![0, omega_nnz, omega_nnz + 1], rowval, nzval);
    QpData { p, q, a, b, delta0 }
}

fn settings() -> Result<clarabel::solver::DefaultSettings<f64>, StepStatus> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .build()
        .map_err(|e| StepStatus::SolverError(format!("settings: {e:?}")))
}

fn check_finite(problem: &QpProblem) -> Result<(), StepStatus> {
    let values = [
        problem.omega_ref,
        problem.omega_max,
        problem.h_weight,
        problem.p_weight,
        problem.clf_rhs,
    ];
    if values.iter().any(|v| !v.is_finite())
        || problem
            .rows
            .iter()
            .any(|(g, c)| !(g.is_finite() && c.is_finite()))
    {
        return Err(StepStatus::SolverError("non-finite QP data".into()));
    }
    Ok(())
}

fn read_solution(
    solver: &DefaultSolver<f64>,
    problem: &QpProblem,
    delta0: f64,
) -> Result<QpSolution, StepStatus> {
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(QpSolution {
            omega: solver.solution.x[0].clamp(-problem.omega_max, problem.omega_max),
            delta: delta0 + solver.solution.x[1],
        }),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Err(StepStatus::Infeasible)
        }
        other => Err(StepStatus::SolverError(format!("{other:?}"))),
    }
}

/// A Clarabel solver kept between steps and updated in place while the number of rows stays
/// the same (same sparsity), rebuilt when it changes.
#[derive(Default)]
pub struct QpWorkspace {
    solver: Option<(usize, DefaultSolver<f64>)>,
}

impl std::fmt::Debug for QpWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("QpWorkspace")
            .field("rows", &self.solver.as_ref().map(|s| s.0))
            .finish()
    }
}

impl QpWorkspace {
    /// Same answer as [`solve_qp`], reusing the previous solver when it can.
    pub fn solve(&mut self, problem: &QpProblem) -> Result<QpSolution, StepStatus> {
        check_finite(problem)?;
        let data = qp_data(problem);
        let rows = problem.rows.len();
        let reused = match &mut self.solver {
            Some((n, solver)) if *n == rows => {
                let updated = solver
                    .update_q(&data.q.to_vec())
                    .and_then(|_| solver.update_A(&data.a.nzval))
                    .and_then(|_| solver.update_b(&data.b));
                updated.is_ok()
            }
            _ => false,
        };
        if reused {
            if let Some((_, solver)) = &mut self.solver {
                solver.solve();
                match read_solution(solver, problem, data.delta0) {
                    // A kept solver keeps the equilibration of the problem it was built for;
                    // after a degenerate one (a zero row) that scaling can stall the next
                    // solve. A failure is therefore retried once on a fresh solver.
                    Err(StepStatus::SolverError(_)) => {}
                    answer => return answer,
                }
            }
        }
        let cones = [SupportedConeT::NonnegativeConeT(data.b.len())];
        let mut solver =
            DefaultSolver::new(&data.p, &data.q, &data.a, &data.b, &cones, settings()?)
                .map_err(|e| StepStatus::SolverError(format!("setup: {e}")))?;
        solver.solve();
        let answer = read_solution(&solver, problem, data.delta0);
        self.solver = Some((rows, solver));
        answer
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(crate::testing::proptest_cases(100)))]

        #[test]
        fn a_reused_solver_gives_the_fresh_answer(
            problems in prop::collection::vec(
                (-4.0f64..4.0, -2.0f64..2.0, prop::collection::vec((-2.0f64..2.0, -1.0f64..3.0), 0..4)),
                1..8,
            )
        ) {
            let mut ws = QpWorkspace::default();
            for (omega_ref, clf_rhs, rows) in problems {
                let p = QpProblem { omega_ref, omega_max: 2.84, h_weight: 1.0, p_weight: 10.0, clf_rhs, rows };
                match (solve_qp(&p), ws.solve(&p)) {
                    // The kept solver keeps the equilibration of its first problem, so the
                    // two interior-point paths differ and stop at different points within
                    // tolerance: ~1e-5 rad/s on weakly active bounds.
                    (Ok(a), Ok(b)) => {
                        prop_assert!((a.omega - b.omega).abs() < 1e-4, "{a:?} {b:?}");
                        prop_assert!((a.delta - b.delta).abs() < 1e-4, "{a:?} {b:?}");
                    }
                    (Err(a), Err(b)) => prop_assert_eq!(a, b),
                    (a, b) => prop_assert!(false, "fresh {a:?} vs reused {b:?}"),
                }
            }
        }

        #[test]
        fn the_exact_path_agrees_with_clarabel(
            omega_ref in -6.0f64..6.0,
            clf_rhs in -2.0f64..2.0,
            rows in prop::collection::vec((-2.0f64..2.0, -1.0f64..3.0), 0..8),
        ) {
            let p = QpProblem { omega_ref, omega_max: 2.84, h_weight: 1.0, p_weight: 10.0, clf_rhs, rows };
            match (solve_exact(&p), solve_qp(&p)) {
                (Ok(e), Ok(c)) => {
                    prop_assert!((e.omega - c.omega).abs() < 1e-4, "exact {e:?} clarabel {c:?}");
                    prop_assert!((e.delta - c.delta).abs() < 1e-4, "exact {e:?} clarabel {c:?}");
                    for &(g, c) in &p.rows {
                        prop_assert!(g * e.omega + c >= -1e-9 * (1.0 + c.abs()));
                    }
                }
                (Err(StepStatus::Infeasible), Err(StepStatus::Infeasible)) => {}
                // Clarabel's tolerances may call a sliver of a set either way; the exact
                // path is right by construction, so only check that the set is a sliver.
                (e, c) => {
                    let (mut lo, mut hi) = (-p.omega_max, p.omega_max);
                    for &(g, c) in &p.rows {
                        if g > 0.0 { lo = lo.max(-c / g) } else if g < 0.0 { hi = hi.min(-c / g) }
                    }
                    prop_assert!((lo - hi).abs() < 1e-6, "exact {e:?} clarabel {c:?}, interval [{lo}, {hi}]");
                }
            }
        }
    }

    #[test]
    fn the_exact_path_clamps_to_the_feasible_interval() {
        let p = QpProblem {
            omega_ref: 2.0,
            omega_max: 2.84,
            h_weight: 1.0,
            p_weight: 10.0,
            clf_rhs: 0.7,
            // omega >= -1 and omega <= 0.5.
            rows: vec![(1.0, 1.0), (-2.0, 1.0)],
        };
        let s = solve_exact(&p).expect("feasible");
        assert_eq!((s.omega, s.delta), (0.5, 0.7));
        let mut q = p.clone();
        q.rows.push((1.0, -0.6)); // omega >= 0.6: empty
        assert_eq!(solve_exact(&q), Err(StepStatus::Infeasible));
        q.rows = vec![(0.0, -1e-3)];
        assert_eq!(solve_exact(&q), Err(StepStatus::Infeasible));
        q.rows = vec![(0.0, 0.0)];
        assert_eq!(solve_exact(&q).map(|s| s.omega), Ok(2.0));
    }
}
