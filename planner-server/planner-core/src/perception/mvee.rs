//! Minimum-area enclosing ellipse: Newton's method on a small support, with Khachiyan's
//! algorithm with Todd-Yildirim away steps to fall back on.
//!
//! The points are lifted to `z = (x, y, 1)`; with weights `u` on the simplex,
//! `X(u) = sum u_i z_i z_i^T` and `M_i = z_i^T X^-1 z_i`. The weights that maximise
//! `log det X(u)` give the minimum-area ellipse: at the optimum `max M_i = 3` and `M_i = 3` on
//! the support. The ellipse is `{p : (p - c)^T (2 Q)^-1 (p - c) <= 1}` with `c = sum u_i p_i`,
//! `Q = sum u_i p_i p_i^T - c c^T`, and `M_i - 1` is exactly `(p_i - c)^T Q^-1 (p_i - c)`.
//!
//! # Why Newton
//!
//! Khachiyan's algorithm is Frank-Wolfe on that problem: each step moves weight towards the
//! point of largest `M_i`, and Todd and Yildirim's away step moves it off the point of smallest.
//! Convergence is linear, and on the hulls of LiDAR clusters (7 to 15 vertices) it takes 20 to
//! 160 steps to a gap of 1e-3. But the optimum rests on at most five points (John's bound
//! `d (d + 3) / 2` in the plane), and on a support that small Newton's method is cheap: the
//! Hessian of `log det X` in the support's weights is `-(K o K)` with `K_ab = z_a^T X^-1 z_b`,
//! and since `(K o K) u` is the vector of levels, the Newton step needs one solve of a 5 x 5
//! system and no gradient. Points enter the support by Khachiyan's step when their level is
//! the largest, and leave when a step takes their weight to zero. Quadratic convergence takes
//! the gap to 1e-6 for a step or two more than 1e-3 would cost, so the result is the optimum to
//! 1.5e-6 in area rather than to the first-order tolerance, and the same, to that, in every
//! frame.
//!
//! The Newton phase gives up, and Khachiyan-Todd-Yildirim runs from the start, when a
//! support's system is singular to working precision (six points on a common conic, where the
//! optimal weights are not unique) or its steps stall.
//!
//! Everything is affine-invariant, so the points are first whitened (their covariance made the
//! identity), which keeps `X` well conditioned for a wall seen edge-on.

use super::ellipse::Ellipse;
use nalgebra::Point2;

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MveeReport {
    /// Newton steps and entering steps, or, after a fallback, first-order steps.
    pub iterations: usize,
    /// `max(max_i M_i / 3 - 1, 1 - min_{u_i > 0} M_i / 3)` at the end: 0 at the optimum.
    pub gap: f64,
    pub converged: bool,
    /// Whether the Newton phase gave up and the first-order iteration gave the answer.
    pub first_order: bool,
}

/// One lifted point `z = (x, y, 1)`, its weight `u` and its level `M = z^T X^-1 z`, together so
/// that the sweeps of an iteration walk one array.
#[derive(Clone, Copy, Debug, Default)]
struct Support {
    x: f64,
    y: f64,
    u: f64,
    m: f64,
}

/// A symmetric 3 x 3 matrix by its upper triangle: `[a11, a12, a13, a22, a23, a33]`.
#[derive(Clone, Copy, Debug)]
struct Sym3([f64; 6]);

impl Sym3 {
    /// `X(u) = sum u_i z_i z_i^T`.
    fn scatter(points: &[Support]) -> Self {
        Self::scatter_over(points.iter().filter(|p| p.u > 0.0))
    }

    /// `X(u)` over the points `support` of `points`.
    fn scatter_of(points: &[Support], support: &[usize]) -> Self {
        Self::scatter_over(support.iter().map(|&i| &points[i]))
    }

    fn scatter_over<'a>(points: impl Iterator<Item = &'a Support>) -> Self {
        let mut a = [0.0; 6];
        for p in points {
            let (x, y, u) = (p.x, p.y, p.u);
            a[0] += u * x * x;
            a[1] += u * x * y;
            a[2] += u * x;
            a[3] += u * y * y;
            a[4] += u * y;
            a[5] += u;
        }
        Sym3(a)
    }

    /// The inverse by cofactors, `None` unless positive definite enough to trust.
    fn inverse(&self) -> Option<Self> {
        let [a, b, c, d, e, f] = self.0;
        let (c11, c12, c13) = (d * f - e * e, c * e - b * f, b * e - c * d);
        let det = a * c11 + b * c12 + c * c13;
        if !(det.is_finite() && det > 0.0) {
            return None;
        }
        let inv = 1.0 / det;
        let (c22, c23, c33) = (a * f - c * c, b * c - a * e, a * d - b * b);
        Some(Sym3([
            c11 * inv,
            c12 * inv,
            c13 * inv,
            c22 * inv,
            c23 * inv,
            c33 * inv,
        ]))
    }

    /// `X z` for `z = (x, y, 1)`.
    #[inline]
    fn apply(&self, x: f64, y: f64) -> [f64; 3] {
        let [a, b, c, d, e, f] = self.0;
        [a * x + b * y + c, b * x + d * y + e, c * x + e * y + f]
    }

    /// `z^T X z`.
    #[inline]
    fn level(&self, x: f64, y: f64) -> f64 {
        let [a, b, c, d, e, f] = self.0;
        a * x * x + d * y * y + f + 2.0 * (b * x * y + c * x + e * y)
    }
}

/// `X(u)^-1` from the weights, and every point's level from it; `None` if `X` is singular.
fn rebuild(z: &mut [Support]) -> Option<Sym3> {
    let x_inv = Sym3::scatter(z).inverse()?;
    for q in z.iter_mut() {
        q.m = x_inv.level(q.x, q.y);
    }
    Some(x_inv)
}

/// The minimum-area ellipse around `points` (at least three, not all collinear), in at most
/// `max_iterations` steps of either phase: to a relative optimality gap of 1e-6 (or
/// `tolerance`, if smaller) when the Newton phase succeeds, to `tolerance` when the
/// first-order iteration has to take over. Returns `None` when the points span no area (or are
/// not finite), for the caller to fall back on a degenerate model.
///
/// The ellipse is not yet guaranteed to contain every point: the gap means points may sit up
/// to `1 + 1.5 tolerance` in level. Callers scale it to cover.
pub fn minimum_area_ellipse(
    points: &[Point2<f64>],
    tolerance: f64,
    max_iterations: usize,
) -> Option<(Ellipse, MveeReport)> {
    solve(points, tolerance, max_iterations, true)
}

/// `newton_first: false` runs the first-order iteration alone, for the tests to compare with.
fn solve(
    points: &[Point2<f64>],
    tolerance: f64,
    max_iterations: usize,
    newton_first: bool,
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
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let d = p.coords - mean;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    // Whitening by the Cholesky factor `L` of the scatter: `q = L^-1 (p - mean)`. A width
    // under 1e-12 of the length spans no area that double precision can resolve.
    let l11 = sxx.sqrt();
    let l21 = sxy / l11;
    let l22_squared = syy - l21 * l21;
    if !(l11.is_finite() && l11 > 0.0 && l22_squared > 1e-24 * (sxx + syy)) {
        return None;
    }
    let l22 = l22_squared.sqrt();
    // Hulls of LiDAR clusters have a few to a few tens of vertices: no allocation for them.
    let mut on_stack = [Support::default(); 48];
    let mut on_heap = Vec::new();
    let z = if n <= on_stack.len() {
        &mut on_stack[..n]
    } else {
        on_heap.resize(n, Support::default());
        &mut on_heap[..]
    };
    let (inv_l11, inv_l22) = (1.0 / l11, 1.0 / l22);
    for (q, p) in z.iter_mut().zip(points) {
        let d = p.coords - mean;
        q.x = d.x * inv_l11;
        q.y = (d.y - l21 * q.x) * inv_l22;
    }
    let newton = newton_first
        .then(|| newton_on_support(z, tolerance, max_iterations))
        .flatten();
    let report = match newton {
        Some(report) => report,
        None => khachiyan_todd_yildirim(z, tolerance, max_iterations)?,
    };

    // The ellipse from the weights, in the input's coordinates (relative to the mean).
    let (mut cx, mut cy) = (0.0, 0.0);
    for (p, q) in points.iter().zip(z.iter()) {
        cx += q.u * (p.x - mean.x);
        cy += q.u * (p.y - mean.y);
    }
    let (mut qxx, mut qxy, mut qyy) = (0.0, 0.0, 0.0);
    for (p, q) in points.iter().zip(z.iter()).filter(|(_, q)| q.u > 0.0) {
        let (dx, dy) = (p.x - mean.x - cx, p.y - mean.y - cy);
        qxx += q.u * dx * dx;
        qxy += q.u * dx * dy;
        qyy += q.u * dy * dy;
    }
    let center = Point2::new(mean.x + cx, mean.y + cy);
    let e = Ellipse::from_scatter(center, qxx, qxy, qyy, 2.0);
    (e.a_m.is_finite() && e.b_m > 0.0).then_some((e, report))
}

/// The lifted dimension: the optimal levels are 3 on the support.
const D1: f64 = 3.0;

/// The exact line search along `X <- (1 - t) X + t z z^T` for a point of level `m`: the `t`
/// that maximises `log det X`, negative (a step away from the point) when `m < 3`.
fn line_search(m: f64) -> f64 {
    (m - D1) / (D1 * (m - 1.0))
}

/// Most points a Newton support holds: John's bound of five, and one entering.
const MAX_SUPPORT: usize = 6;

/// The gap the Newton phase stops at, unless `tolerance` asks for less: the area is then
/// within 1.5e-6 of the minimum, the same in every frame to that, and Newton's quadratic
/// convergence makes the last digits cheap (a gap of 1e-9 costs 10% more steps on the room
/// scan). It bounds both halves of the gap: every level at most `3 (1 + NEWTON_GAP)`,
/// and every support level at least `3 (1 - NEWTON_GAP)`.
const NEWTON_GAP: f64 = 1e-6;

/// Newton steps in a row on one support before the phase gives up: from an entering step
/// they take 3 to 5, and stalling means the support's system is ill-conditioned.
const NEWTON_STEPS_PER_SUPPORT: usize = 30;

/// The Newton phase (see the module's notes). `None` when it gives up; the weights are then
/// left in an arbitrary state.
///
/// Each round measures both halves of the gap on the current support: how far the worst
/// point outside it rises above 3, and how far the support's own levels are from 3. The
/// larger decides the move, as between Todd-Yildirim's two steps: the outside point enters by
/// Khachiyan's step, or the support takes a Newton step, which may send a point out.
/// It gives up when a support of six stays singular or a support stalls.
fn newton_on_support(
    z: &mut [Support],
    tolerance: f64,
    max_iterations: usize,
) -> Option<MveeReport> {
    let target = tolerance.min(NEWTON_GAP);
    // Start on the extremes along the whitened axes (Kumar and Yildirim's start): at most four
    // points, most of them on the optimal support.
    let mut support = [0usize; MAX_SUPPORT];
    let mut k = 0;
    let extremes: [fn(&Support) -> f64; 4] = [|q| q.x, |q| -q.x, |q| q.y, |q| -q.y];
    for key in extremes {
        let (i, _) = z
            .iter()
            .enumerate()
            .max_by(|a, b| key(a.1).total_cmp(&key(b.1)))?;
        if !support[..k].contains(&i) {
            support[k] = i;
            k += 1;
        }
    }
    if k < 3 {
        // Two points extreme along both axes: add the one farthest from the mean.
        let (i, _) = z
            .iter()
            .enumerate()
            .filter(|(i, _)| !support[..k].contains(i))
            .max_by(|a, b| (a.1.x.hypot(a.1.y)).total_cmp(&b.1.x.hypot(b.1.y)))?;
        support[k] = i;
        k += 1;
    }
    for &i in &support[..k] {
        z[i].u = 1.0 / k as f64;
    }

    let mut iterations = 0;
    let mut steps_on_support = 0;
    loop {
        let s = &support[..k];
        let x_inv = Sym3::scatter_of(z, s).inverse()?;
        // `gram[a][b] = K_ab^2` on the support (lower triangle), and every point's level.
        let mut gram = [[0.0; MAX_SUPPORT]; MAX_SUPPORT];
        let mut imbalance: f64 = 0.0;
        for (a, &i) in s.iter().enumerate() {
            let v = x_inv.apply(z[i].x, z[i].y);
            let mut level = 0.0;
            for (b, &j) in s[..=a].iter().enumerate() {
                let kab = v[0] * z[j].x + v[1] * z[j].y + v[2];
                gram[a][b] = kab * kab;
                level = kab; // the last is `K_aa`, the point's own level
            }
            z[i].m = level;
            imbalance = imbalance.max((level / D1 - 1.0).abs());
        }
        let (mut j, mut m_max) = (usize::MAX, f64::NEG_INFINITY);
        for (i, q) in z.iter_mut().enumerate().filter(|(_, q)| q.u == 0.0) {
            q.m = x_inv.level(q.x, q.y);
            if q.m > m_max {
                (j, m_max) = (i, q.m);
            }
        }
        let eps_outside = m_max / D1 - 1.0;
        if !(imbalance.is_finite() && (j == usize::MAX || eps_outside.is_finite())) {
            return None;
        }
        if imbalance <= target && eps_outside <= target {
            return Some(MveeReport {
                iterations,
                gap: imbalance.max(eps_outside),
                converged: true,
                first_order: false,
            });
        }
        if iterations >= max_iterations {
            return None;
        }
        iterations += 1;
        // A full support (six generic points have no balanced weights) takes Newton steps
        // until one leaves.
        if eps_outside > imbalance && k < MAX_SUPPORT {
            // Khachiyan's step towards `j`.
            let t = line_search(m_max);
            for &i in s {
                z[i].u *= 1.0 - t;
            }
            z[j].u = t;
            support[k] = j;
            k += 1;
            steps_on_support = 0;
            continue;
        }
        steps_on_support += 1;
        if steps_on_support > NEWTON_STEPS_PER_SUPPORT {
            return None;
        }
        if let Some(a) = newton_step(z, s, &mut gram)? {
            z[support[a]].u = 0.0;
            support.copy_within(a + 1..k, a);
            k -= 1;
            if k < 3 {
                return None;
            }
        }
    }
}

/// One Newton step on the weights of `support` (summing to one), `gram` holding `K o K`.
/// Returns the support position of a point whose weight the step took to zero, if any.
///
/// The step, on the face `sum du = 0`, solves `A du = g - nu 1` with `A = K o K` and `g` the
/// levels; as `A u = g`, it is `du = u - w / (1^T w)` for `w = A^-1 1`, and the Newton
/// decrement is `lambda^2 = 3 - 1 / (1^T w)`. `-log det X` is self-concordant, so the damped
/// step `1 / (1 + lambda)` always gains, and the full step does once `lambda < 1/4`.
fn newton_step(
    z: &mut [Support],
    support: &[usize],
    gram: &mut [[f64; MAX_SUPPORT]; MAX_SUPPORT],
) -> Option<Option<usize>> {
    let w = ldlt_solve_ones(gram, support.len())?;
    let sum_w: f64 = w[..support.len()].iter().sum();
    if !(sum_w.is_finite() && sum_w > 0.0) {
        return None;
    }
    let lambda = (D1 - 1.0 / sum_w).max(0.0).sqrt();
    let mut alpha = if lambda < 0.25 {
        1.0
    } else {
        1.0 / (1.0 + lambda)
    };
    let mut du = [0.0; MAX_SUPPORT];
    let mut leaving = None;
    for (a, &i) in support.iter().enumerate() {
        du[a] = z[i].u - w[a] / sum_w;
        if du[a] < 0.0 {
            let cap = -z[i].u / du[a];
            if cap <= alpha {
                (alpha, leaving) = (cap, Some(a));
            }
        }
    }
    let mut sum_u = 0.0;
    for (a, &i) in support.iter().enumerate() {
        z[i].u += alpha * du[a];
        sum_u += z[i].u;
    }
    // The step keeps the sum only if it is one: rounding left alone would double its error at
    // every full step.
    for &i in support {
        z[i].u /= sum_u;
    }
    Some(leaving)
}

/// Solves `A w = 1` for the symmetric `A` whose lower triangle is in `a[..k][..k]`, by an
/// `L D L^T` factorisation in place (no square roots on the step's critical path); `None`
/// when a pivot falls below 1e-12 of its diagonal entry (the support's lifted outer products
/// are dependent to working precision).
fn ldlt_solve_ones(
    a: &mut [[f64; MAX_SUPPORT]; MAX_SUPPORT],
    k: usize,
) -> Option<[f64; MAX_SUPPORT]> {
    let mut d = [0.0; MAX_SUPPORT];
    let mut inv_d = [0.0; MAX_SUPPORT];
    for j in 0..k {
        // `ld[p] = L_jp d_p`.
        let mut ld = [0.0; MAX_SUPPORT];
        for p in 0..j {
            ld[p] = a[j][p] * d[p];
        }
        let pivot = a[j][j] - (0..j).map(|p| a[j][p] * ld[p]).sum::<f64>();
        if pivot.is_nan() || pivot <= 1e-12 * a[j][j] {
            return None;
        }
        (d[j], inv_d[j]) = (pivot, 1.0 / pivot);
        for row in &mut a[j + 1..k] {
            let dot: f64 = (0..j).map(|p| row[p] * ld[p]).sum();
            row[j] = (row[j] - dot) * inv_d[j];
        }
    }
    let mut w = [0.0; MAX_SUPPORT];
    for i in 0..k {
        let dot: f64 = (0..i).map(|p| a[i][p] * w[p]).sum();
        w[i] = 1.0 - dot;
    }
    for i in 0..k {
        w[i] *= inv_d[i];
    }
    for i in (0..k).rev() {
        let dot: f64 = (i + 1..k).map(|p| a[p][i] * w[p]).sum();
        w[i] -= dot;
    }
    Some(w)
}

/// Khachiyan's algorithm with Todd-Yildirim away steps from uniform weights: linear
/// convergence, no conditions on the points. Plain Khachiyan only ever moves weight towards
/// the worst point, so weight parked on a point that stops mattering decays slowly (thousands
/// of steps on a wall seen edge-on); the away step moves weight off the least useful support
/// point directly. Both steps use exact line search.
fn khachiyan_todd_yildirim(
    z: &mut [Support],
    tolerance: f64,
    max_iterations: usize,
) -> Option<MveeReport> {
    let inv_n = 1.0 / z.len() as f64;
    for q in z.iter_mut() {
        q.u = inv_n;
    }
    let mut x_inv = rebuild(z)?;
    let mut report = MveeReport {
        iterations: 0,
        gap: f64::INFINITY,
        converged: false,
        first_order: true,
    };
    loop {
        let (mut j, mut k) = (0usize, usize::MAX);
        let (mut m_max, mut m_min) = (z[0].m, f64::INFINITY);
        for (i, p) in z.iter().enumerate() {
            if p.m > m_max {
                (j, m_max) = (i, p.m);
            }
            if p.u > 0.0 && p.m < m_min {
                (k, m_min) = (i, p.m);
            }
        }
        if !m_max.is_finite() || k == usize::MAX {
            return None;
        }
        let eps_plus = m_max / D1 - 1.0;
        let eps_minus = 1.0 - m_min / D1;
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
            (j, line_search(m_max))
        } else {
            // Away step, capped so that u_k stays non-negative (a "drop" step at the cap).
            let line = -line_search(m_min);
            let cap = z[k].u / (1.0 - z[k].u);
            (
                k,
                -if line.is_finite() && line < cap {
                    line
                } else {
                    cap
                },
            )
        };
        let v = x_inv.apply(z[p].x, z[p].y);
        let denom = (1.0 - t) + t * z[p].m;
        if !(denom.is_finite() && denom > 0.0 && t < 1.0) {
            return None;
        }
        let shrink = 1.0 - t;
        let scale_inv = 1.0 / shrink;
        let t_over_denom = t / denom;
        for q in z.iter_mut() {
            let w = v[0] * q.x + v[1] * q.y + v[2];
            q.m = (q.m - t_over_denom * w * w) * scale_inv;
            q.u *= shrink;
        }
        let outer = [
            v[0] * v[0],
            v[0] * v[1],
            v[0] * v[2],
            v[1] * v[1],
            v[1] * v[2],
            v[2] * v[2],
        ];
        for (a, o) in x_inv.0.iter_mut().zip(outer) {
            *a = (*a - o * t_over_denom) * scale_inv;
        }
        z[p].u += t;
        if z[p].u < 1e-15 {
            z[p].u = 0.0;
        }
        // Rank-one updates drift; rebuilding from u now and then keeps them honest.
        if report.iterations % 64 == 0 {
            x_inv = rebuild(z)?;
        }
    }
    Some(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn points(raw: &[(f64, f64)]) -> Vec<Point2<f64>> {
        raw.iter().map(|&(x, y)| Point2::new(x, y)).collect()
    }

    /// Both phases solve the same problem. The unscaled ellipse of any weights is no larger
    /// than the minimum (its `det X(u)` is a lower bound), and weights at gap `g` are within
    /// `(1 + g)^1.5` of it in area: each answer must sit in the other's bracket.
    fn assert_same_as_first_order(pts: &[Point2<f64>]) -> Result<MveeReport, TestCaseError> {
        let (fast, report) = minimum_area_ellipse(pts, 1e-3, 1000).expect("spans an area");
        let (slow, slow_report) = solve(pts, 1e-8, 200_000, false).expect("spans an area");
        // Rounding stalls the first order near 1e-6 on some thin sets.
        prop_assert!(slow_report.gap <= 1e-5, "{slow_report:?}");
        let (fast_area, slow_area) = (fast.area_m2(), slow.area_m2());
        // Across a thin set, rounding is relative to its length: it grows with the aspect.
        let rounding = 1e-12 * slow.a_m / slow.b_m;
        prop_assert!(
            fast_area * (1.0 + report.gap).powf(1.5) >= slow_area * (1.0 - rounding),
            "Newton {fast:?} below the first order's bracket {slow:?} ({report:?})"
        );
        prop_assert!(
            fast_area <= slow_area * (1.0 + slow_report.gap).powf(1.5) * (1.0 + rounding),
            "Newton {fast:?} above the first order's bracket {slow:?} ({report:?}, {slow_report:?})"
        );
        prop_assert!(
            (fast.center - slow.center).norm() < 1e-2 * slow.a_m,
            "{fast:?} vs {slow:?}"
        );
        Ok(report)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(crate::testing::proptest_cases(300)))]

        #[test]
        fn newton_matches_the_first_order_optimum(
            raw in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 3..40),
            squash in 1e-3f64..1.0,
            angle in -PI..PI,
        ) {
            let (s, c) = angle.sin_cos();
            let pts: Vec<_> = raw
                .iter()
                .map(|&(x, y)| (c * x - s * y * squash, s * x + c * y * squash))
                .collect();
            let pts = points(&pts);
            let hull = super::super::hull::convex_hull(&pts);
            prop_assume!(hull.len() >= 3);
            let report = assert_same_as_first_order(&hull)?;
            // Off a common conic, the Newton phase does not give up.
            prop_assert!(!report.first_order, "{report:?}");
            prop_assert!(report.gap <= 1e-3, "{report:?}");
        }
    }

    /// A regular polygon's vertices lie on their MVEE, the circumcircle; every support of six
    /// of them is singular, which the Newton phase either avoids or leaves to the first order.
    #[test]
    fn co_circular_points_give_the_circumcircle() {
        for n in [3usize, 4, 5, 6, 7, 8, 12, 20] {
            let raw: Vec<_> = (0..n)
                .map(|i| {
                    let t = 2.0 * PI * i as f64 / n as f64 + 0.3;
                    (2.0 + 0.5 * t.cos(), -1.0 + 0.5 * t.sin())
                })
                .collect();
            let pts = points(&raw);
            let (e, report) = minimum_area_ellipse(&pts, 1e-3, 1000).expect("spans an area");
            assert!(report.converged, "{n}: {report:?}");
            let tolerance = 1e-3 * 0.5;
            assert!(
                (e.a_m - 0.5).abs() < tolerance && (e.b_m - 0.5).abs() < tolerance,
                "{n}: {e:?}"
            );
            assert!(
                (e.center - Point2::new(2.0, -1.0)).norm() < tolerance,
                "{n}: {e:?}"
            );
        }
    }

    #[test]
    fn too_few_or_collinear_points_span_no_area() {
        assert!(minimum_area_ellipse(&points(&[(0.0, 0.0), (1.0, 1.0)]), 1e-3, 100).is_none());
        let line = points(&[(0.0, 0.0), (1.0, 2.0), (2.0, 4.0), (3.0, 6.0)]);
        assert!(minimum_area_ellipse(&line, 1e-3, 100).is_none());
    }
}
