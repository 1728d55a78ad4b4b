//! The QP of eq. (11) in the form Clarabel takes: minimise `1/2 x^T P x + q^T x` subject to
//! `A x + s = b`, `s >= 0`, over `x = [omega, delta]`.

use super::QpStatus;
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
/// [`QpStatus`] they are, never as a panic.
pub fn solve_qp(problem: &QpProblem) -> Result<QpSolution, QpStatus> {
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
        return Err(QpStatus::SolverError("non-finite QP data".into()));
    }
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
    let mut omega_rows: Vec<usize> = vec![0, 1];
    let mut omega_vals: Vec<f64> = vec![1.0, -1.0];
    let mut b = vec![
        problem.omega_max,
        problem.omega_max,
        delta0 - problem.clf_rhs,
    ];
    for (k, &(g, c)) in problem.rows.iter().enumerate() {
        // A zero coefficient would be an explicit zero in the sparse matrix: leave it out.
        if g != 0.0 {
            omega_rows.push(3 + k);
            omega_vals.push(-g);
        }
        b.push(c);
    }
    let omega_nnz = omega_rows.len();
    let mut rowval = omega_rows;
    rowval.push(2);
    let mut nzval = omega_vals;
    nzval.push(-1.0);
    let a = CscMatrix::new(m, 2, vec![0, omega_nnz, omega_nnz + 1], rowval, nzval);
    let cones = [SupportedConeT::NonnegativeConeT(m)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .build()
        .map_err(|e| QpStatus::SolverError(format!("settings: {e:?}")))?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
        .map_err(|e| QpStatus::SolverError(format!("setup: {e}")))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(QpSolution {
            omega: solver.solution.x[0].clamp(-problem.omega_max, problem.omega_max),
            delta: delta0 + solver.solution.x[1],
        }),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Err(QpStatus::Infeasible)
        }
        other => Err(QpStatus::SolverError(format!("{other:?}"))),
    }
}
