//! Minimum-volume enclosing ellipse by Khachiyan's algorithm with Todd-Yildirim away steps.
//!
//! Plain Khachiyan (Frank-Wolfe on the D-optimal design problem) only ever moves weight
//! towards the worst point, so weight parked on a point that stops mattering decays slowly:
//! on thin clusters (a wall seen edge-on) it takes thousands of iterations. The away step of
//! Todd and Yildirim (2007) moves weight off the least useful support point directly, which
//! makes convergence linear. Both steps use exact line search.
//!
//! The points are lifted to `z = (x, y, 1)`; with weights `u` on the simplex,
//! `X(u) = sum u_i z_i z_i^T` and `M_i = z_i^T X^-1 z_i`. At the optimum `max M_i = 3` and
//! `M_i = 3` on the support. The ellipse is `{p : (p - c)^T (2 Q)^-1 (p - c) <= 1}` with
//! `c = sum u_i p_i`, `Q = sum u_i p_i p_i^T - c c^T`, and `M_i - 1` is exactly
//! `(p_i - c)^T Q^-1 (p_i - c)`. The algorithm is affine-invariant, so we centre and scale the
//! input first purely for conditioning.

use super::ellipse::Ellipse;
use nalgebra::{Matrix3, Point2, Vector3};

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MveeReport {
    pub iterations: usize,
    /// `max(max_i M_i / 3 - 1, 1 - min_{u_i > 0} M_i / 3)` at the end: 0 at the optimum.
    pub gap: f64,
    pub converged: bool,
}

/// The minimum-area ellipse around `points` (at least three, not all collinear), to relative
/// tolerance `tolerance` on the optimality gap. Returns `None` when the points span no area
/// (or are not finite), for the caller to fall back on a degenerate model.
///
/// The ellipse is not yet guaranteed to contain every point: the gap means points may sit up
/// to `1 + 1.5 tolerance` in level. Callers scale it to cover.
pub fn khachiyan_todd_yildirim(
    points: &[Point2<f64>],
    tolerance: f64,
    max_iterations: usize,
) -> Option<(Ellipse, MveeReport)> {
    let n = points.len();
    if n < 3 {
        return None;
    }
    let inv_n = 1.0 / n as f64;
    let mean = points
        .iter()
        .fold(nalgebra::Vector2::zeros(), |acc, p| acc + p.coords)
        * inv_n;
    let scale = points
        .iter()
        .map(|p| (p.coords - mean).amax())
        .fold(0.0, f64::max);
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    let z: Vec<Vector3<f64>> = points
        .iter()
        .map(|p| {
            let q = (p.coords - mean) / scale;
            Vector3::new(q.x, q.y, 1.0)
        })
        .collect();

    let mut u = vec![inv_n; n];
    let build = |u: &[f64]| {
        let mut x = Matrix3::zeros();
        for (zi, &ui) in z.iter().zip(u) {
            if ui > 0.0 {
                x += zi * zi.transpose() * ui;
            }
        }
        x
    };
    let mut x_inv = build(&u).try_inverse()?;
    let mut m: Vec<f64> = z.iter().map(|zi| zi.dot(&(x_inv * zi))).collect();
    let mut w = vec![0.0; n];
    let mut report = MveeReport {
        iterations: 0,
        gap: f64::INFINITY,
        converged: false,
    };
    const D1: f64 = 3.0; // lifted dimension
    loop {
        let (mut j, mut k) = (0usize, usize::MAX);
        for i in 0..n {
            if m[i] > m[j] {
                j = i;
            }
            if u[i] > 0.0 && (k == usize::MAX || m[i] < m[k]) {
                k = i;
            }
        }
        if !m[j].is_finite() || k == usize::MAX {
            return None;
        }
        let eps_plus = m[j] / D1 - 1.0;
        let eps_minus = 1.0 - m[k] / D1;
        report.gap = eps_plus.max(eps_minus);
        if report.gap <= tolerance {
            report.converged = true;
            break;
        }
        if report.iterations == max_iterations {
            break;
        }
        report.iterations += 1;
        // Both steps are X <- (1 - t) X + t z_p z_p^T (t < 0 for the away step), so
        // Sherman-Morrison updates X^-1 and every M_i from w_i = z_i^T X^-1 z_p in O(n).
        let (p, t) = if eps_plus >= eps_minus {
            (j, (m[j] - D1) / (D1 * (m[j] - 1.0)))
        } else {
            // Away step, capped so that u_k stays non-negative (a "drop" step at the cap).
            let line = (D1 - m[k]) / (D1 * (m[k] - 1.0));
            let cap = u[k] / (1.0 - u[k]);
            (
                k,
                -if line.is_finite() && line < cap {
                    line
                } else {
                    cap
                },
            )
        };
        let v = x_inv * z[p];
        let denom = (1.0 - t) + t * m[p];
        if !(denom.is_finite() && denom > 0.0 && t < 1.0) {
            return None;
        }
        for (wi, zi) in w.iter_mut().zip(&z) {
            *wi = zi.dot(&v);
        }
        let scale_inv = 1.0 / (1.0 - t);
        for (mi, wi) in m.iter_mut().zip(&w) {
            *mi = (*mi - t * wi * wi / denom) * scale_inv;
        }
        x_inv = (x_inv - v * v.transpose() * (t / denom)) * scale_inv;
        for ui in u.iter_mut() {
            *ui *= 1.0 - t;
        }
        u[p] += t;
        if u[p] < 1e-15 {
            u[p] = 0.0;
        }
        // Rank-one updates drift; rebuilding from u now and then keeps them honest.
        if report.iterations % 64 == 0 {
            x_inv = build(&u).try_inverse()?;
            for (mi, zi) in m.iter_mut().zip(&z) {
                *mi = zi.dot(&(x_inv * zi));
            }
        }
    }

    let mut c = nalgebra::Vector2::zeros();
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (zi, &ui) in z.iter().zip(&u) {
        c.x += ui * zi.x;
        c.y += ui * zi.y;
        sxx += ui * zi.x * zi.x;
        sxy += ui * zi.x * zi.y;
        syy += ui * zi.y * zi.y;
    }
    sxx -= c.x * c.x;
    sxy -= c.x * c.y;
    syy -= c.y * c.y;
    let center = Point2::from(c * scale + mean);
    let k = 2.0 * scale * scale;
    let e = Ellipse::from_scatter(center, sxx, sxy, syy, k);
    (e.a_m.is_finite() && e.b_m > 0.0).then_some((e, report))
}
