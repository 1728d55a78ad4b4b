//! Exact signed distances from a point to the obstacle models, with their gradients, for
//! barriers of the form `h = distance - (footprint radius + margin)` (DESIGN section 5,
//! point 4: a true clearance for every model, thin walls included).
//!
//! # Method (ellipse)
//!
//! In the ellipse's axes, with semi-axes `e0 = a >= e1 = b` and the point `y` reflected into
//! the first quadrant (`y0, y1 >= 0`; the closest point lies in the same quadrant), the
//! closest boundary point `x` satisfies the normal condition `y - x = t grad(L)/2` for the
//! level `L(x) = (x0/e0)^2 + (x1/e1)^2`, that is
//!
//! ```text
//! x_i = e_i^2 y_i / (t + e_i^2),   F(t) = sum_i (e_i y_i / (t + e_i^2))^2 = 1,
//! ```
//!
//! with `t > 0` outside and `t < 0` inside. For `y0, y1 > 0` the closest point is given by the
//! unique root of `F = 1` on `t > -e1^2` (Eberly, "Distance from a point to an ellipse, an
//! ellipsoid, or a hyperellipsoid"), where `F` is strictly decreasing. Two changes of
//! variable make the root finder fast and exact:
//!
//! - `tau = t + e1^2 > 0`, so that the pole of the `x1` term sits at `tau = 0`, where a float
//!   keeps its full relative precision (`t` near `-e1^2` loses it when `e1` is small: inside
//!   points near the major axis of a thin ellipse). The other pole is at
//!   `tau = -(e0^2 - e1^2) <= 0`.
//! - The root finder runs on `psi(tau) = 1/S(tau) - 1` with `S = sqrt(F)`, not on `F`
//!   itself. With `u_i = (tau + d_i)/c_i` affine in `tau`, `1/S = (sum_i u_i^-2)^(-1/2)` is
//!   a power mean of exponent -2 of the `u_i`, hence concave; it is increasing and exactly
//!   linear when one term dominates (the trust-region secular equation has the same form,
//!   Moré-Sorensen). Newton on a concave increasing function started left of its root
//!   (`psi <= 0`) never overshoots, where Newton on `F` (a `1/tau^2` pole) creeps by a
//!   factor 1.5 per step from far left. Halley's step, which uses `psi''` as well and
//!   converges cubically, is at most twice Newton's from the left (a guard falls back to
//!   Newton otherwise) and shorter than Newton's from the right: a few iterations suffice
//!   for any ratio (at most 4 evaluations in the tests, about 3 on average).
//!
//! The root is bracketed by `c1 = e1 y1` and `c0 - d` (`c_i = e_i y_i`,
//! `d = e0^2 - e1^2`; each keeps one term of `F`), a bound for the evolute's cusp
//! (`cusp_bound`) and `t = 0` (`tau = e1^2`, where `F` is the point's level: below the root
//! outside, above inside) from below, and `hypot(c0, c1)` from above. The iterations start at
//! the lower bound and stay in the bracket: a step that leaves it goes to the untried end,
//! then to bisection. They stop when the iterate's level is 1 to rounding; the point is then
//! scaled onto `L = 1` exactly.
//!
//! The axes, where the root is at a pole:
//!
//! - `y0 = 0` (minor axis, outside or inside, the centre included): `x = (0, e1)`, the
//!   nearer end of the minor axis. Its centre of curvature, `(0, e1 - e0^2/e1)`, lies on the
//!   far side of the centre, so that end is the closest point from anywhere on the segment.
//! - `y1 = 0` (major axis): outside, or inside beyond the evolute's cusp
//!   (`y0 >= (e0^2 - e1^2)/e0`), the end of the major axis `x = (e0, 0)`. Inside, on the
//!   medial axis `y0 < (e0^2 - e1^2)/e0`, the two points
//!   `x0 = e0^2 y0/(e0^2 - e1^2)`, `x1 = +-e1 sqrt(1 - (x0/e0)^2)`; see below for the choice.
//!
//! Coordinates are scaled by `1/a` first (`e0 = 1`), so every quantity is of order one for
//! any size, and the work is a rotation, one reflection and a few Halley steps: no
//! allocation, no trigonometry beyond one `sin_cos`.
//!
//! # Gradient where the distance is not differentiable
//!
//! At a circle's centre and on an ellipse's inside medial axis there are several closest
//! points, and the signed distance is `max_x(-|p - x|)` over them: its directional derivative
//! is the largest of the pieces' `n_x . v`. Each returned normal is one piece's gradient, so
//! `n . v` never overestimates how fast `h` falls: a CBF row written with it is conservative.
//! The choice is deterministic: the side of the minor axis's positive direction
//! `(-sin phi, cos phi)` for points exactly on the major axis (the side of the point
//! otherwise), and the world `+x` direction at a circle's centre.

use super::Ellipse;
use nalgebra::{Point2, Vector2};

/// Where a point stands relative to a model's boundary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clearance {
    /// Signed distance to the boundary, m: positive outside, negative inside.
    pub distance_m: f64,
    /// The closest boundary point, world frame.
    pub closest: Point2<f64>,
    /// Unit gradient of the signed distance at the point (the outward normal at `closest`).
    pub normal: Vector2<f64>,
}

/// Semi-axes within this relative gap are a circle, solved in closed form.
const CIRCLE_TOLERANCE: f64 = 1e-12;

/// A coordinate (in units of `a`) below this is on the axis: ignoring it moves the closest
/// point by less than itself, and it keeps the squares in the iteration from underflowing.
const ON_AXIS: f64 = 1e-100;

/// Bound on the iterations; never reached for finite input (the worst case measured in the
/// tests is `WORST_ITERATIONS`). NaN input runs into it and gives NaN.
const MAX_ITERATIONS: u32 = 100;

/// The most iterations any test case needs; the tests check it.
#[cfg(test)]
const WORST_ITERATIONS: u32 = 4;

/// Clearance of `point` from the circle of radius `radius_m` about `center`, in closed form.
/// At the centre itself the normal is the world `+x` direction (any unit vector is a valid
/// sub-gradient there; see the module notes).
pub fn circle_clearance(center: &Point2<f64>, radius_m: f64, point: &Point2<f64>) -> Clearance {
    let v = point - center;
    let norm = v.x.hypot(v.y);
    let normal = if norm > 0.0 { v / norm } else { Vector2::x() };
    Clearance {
        distance_m: norm - radius_m,
        closest: center + normal * radius_m,
        normal,
    }
}

/// Exact signed distance from `point` to the boundary of `e`, its closest boundary point and
/// the distance's gradient (the outward normal there). Both semi-axes must be positive;
/// their order does not matter (the crate keeps `a_m >= b_m`; the other order is turned by a
/// quarter turn here). See the module notes for the method and for the choice of closest
/// point where there are two.
///
/// A circle (`a - b <= 1e-12 a`) is solved as the circle of radius `a`: the disc contains
/// the ellipse, so its signed distance is never larger than the ellipse's.
pub fn ellipse_clearance(e: &Ellipse, point: &Point2<f64>) -> Clearance {
    if e.b_m > e.a_m {
        let turned = Ellipse {
            a_m: e.b_m,
            b_m: e.a_m,
            phi_rad: e.phi_rad + std::f64::consts::FRAC_PI_2,
            ..*e
        };
        return ellipse_clearance(&turned, point);
    }
    let (a, b) = (e.a_m, e.b_m);
    if a - b <= CIRCLE_TOLERANCE * a {
        return circle_clearance(&e.center, a, point);
    }
    let (sin, cos) = e.phi_rad.sin_cos();
    let d = point - e.center;
    // Axes coordinates: u along the major axis, w along the minor.
    let u = d.x * cos + d.y * sin;
    let w = -d.x * sin + d.y * cos;
    let inv_a = 1.0 / a;
    let q = first_quadrant(u.abs() * inv_a, w.abs() * inv_a, b * inv_a);
    debug_assert!(q.iterations <= MAX_ITERATIONS);
    // Back to the point's quadrant (zero counts as positive: the documented choice on the
    // axes), then to the world frame.
    let s0 = if u < 0.0 { -1.0 } else { 1.0 };
    let s1 = if w < 0.0 { -1.0 } else { 1.0 };
    let (cu, cw) = (s0 * q.x0 * a, s1 * q.x1 * a);
    let (nu, nw) = (s0 * q.n0, s1 * q.n1);
    Clearance {
        distance_m: q.distance * a,
        closest: Point2::new(
            e.center.x + cu * cos - cw * sin,
            e.center.y + cu * sin + cw * cos,
        ),
        normal: Vector2::new(nu * cos - nw * sin, nu * sin + nw * cos),
    }
}

/// The answer in the first quadrant of the ellipse with semi-axes `(1, e1)`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Quadrant {
    /// Closest boundary point, `x0, x1 >= 0`.
    x0: f64,
    x1: f64,
    /// Unit outward normal at it.
    n0: f64,
    n1: f64,
    /// Signed distance.
    distance: f64,
    /// Evaluations of `F` (0 on the axes).
    iterations: u32,
}

/// The closest point of the ellipse `x0^2 + (x1/e1)^2 = 1` (`0 < e1 < 1`) to `(y0, y1)`,
/// `y0, y1 >= 0`, with the signed distance and the normal. The notation is the module's with
/// `e0 = 1`: `c_i = e_i y_i`, `d_0 = e0^2 - e1^2`, `d_1 = 0`, `r_i = c_i/(tau + d_i)`, so that
/// `r_i = x_i/e_i` and `S^2 = sum r_i^2`.
fn first_quadrant(y0: f64, y1: f64, e1: f64) -> Quadrant {
    let d = (1.0 - e1) * (1.0 + e1);
    // Divisions are most of the cost: one reciprocal, used three times.
    let inv_e1 = 1.0 / e1;
    let level = y0 * y0 + (y1 * inv_e1) * (y1 * inv_e1);
    let mut iterations = 0;
    let (x0, x1) = if y1 <= ON_AXIS {
        if y0 < d {
            // Inside, on the medial axis: two closest points, the one with x1 > 0.
            let x0 = y0 / d;
            (x0, e1 * ((1.0 - x0) * (1.0 + x0)).sqrt())
        } else {
            (1.0, 0.0)
        }
    } else if y0 <= ON_AXIS {
        (0.0, e1)
    } else {
        let (c0, c1) = (y0, e1 * y1);
        // The bounds of the module notes, and t = 0 (tau = e1^2), where F is the point's
        // level: a lower bound outside, an upper bound inside.
        let e1_sq = e1 * e1;
        let mut lo = c1.max(c0 - d).max(cusp_bound(c0, c1, d));
        // Overflows to +inf only for points 1e154 a away, still an upper bound.
        let mut hi = (c0 * c0 + c1 * c1).sqrt();
        if level > 1.0 {
            lo = lo.max(e1_sq);
        } else {
            hi = hi.min(e1_sq);
        }
        // From the left end, where Newton cannot overshoot and Halley goes at most twice as
        // far as Newton.
        let mut tau = lo;
        // Whether the bounds were evaluated: a step that leaves the bracket goes to an
        // untried bound first, and halves the bracket only after.
        let (mut lo_tried, mut hi_tried) = (false, false);
        let (r0, r1, s) = loop {
            iterations += 1;
            let (i0, i1) = (1.0 / (tau + d), 1.0 / tau);
            let (r0, r1) = (c0 * i0, c1 * i1);
            let q = r0 * r0 + r1 * r1;
            let s = q.sqrt();
            // psi = 1/S - 1 < 0 left of the root.
            if s > 1.0 {
                (lo, lo_tried) = (tau, true);
            } else if s < 1.0 {
                (hi, hi_tried) = (tau, true);
            }
            // Converged; or the bracket is empty or one float wide, which happens only when a
            // bound was off by rounding or `tau` is at the root to rounding.
            if (s - 1.0).abs() <= 4.0 * f64::EPSILON
                || hi - lo <= 2.0 * f64::EPSILON * hi
                || iterations >= MAX_ITERATIONS
            {
                break (r0, r1, s);
            }
            // Halley on psi. With Q = S^2, R = sum r_i^2/(tau + d_i) and
            // T = sum r_i^2/(tau + d_i)^2: psi' = R Q^(-3/2), psi'' = 3 Q^(-5/2) (R^2 - Q T)
            // (<= 0 by Cauchy-Schwarz: concave), and the step -2 psi psi'/(2 psi'^2 - psi psi'')
            // is 2 R Q (S - 1)/(2 R^2 + 3 (S - 1)(R^2 - Q T)). Newton's is Q (S - 1)/R: Halley
            // lengthens it from the left and shortens it from the right, where Newton
            // overshoots. Far left the denominator can vanish: Newton when Halley's step
            // would be more than twice Newton's.
            let (w0, w1) = (r0 * r0 * i0, r1 * r1 * i1);
            let (rr, tt) = (w0 + w1, w0 * i0 + w1 * i1);
            let den = 2.0 * rr * rr + 3.0 * (s - 1.0) * (rr * rr - q * tt);
            let step = if den > rr * rr {
                2.0 * rr * q * (s - 1.0) / den
            } else {
                q * (s - 1.0) / rr
            };
            if step.abs() <= 2.0 * f64::EPSILON * tau {
                break (r0, r1, s);
            }
            let next = tau + step;
            tau = if next > lo && next < hi {
                next
            } else if next >= hi && !hi_tried {
                // Past `hi` from the left happens only by rounding, when the root is `hi`
                // itself (a near-circle far away): try it rather than halve towards it.
                hi
            } else if next <= lo && !lo_tried {
                lo
            } else {
                0.5 * (lo + hi)
            };
        };
        // Onto L = 1 exactly: the iterate is already there to rounding.
        let inv_s = 1.0 / s;
        (r0 * inv_s, e1 * r1 * inv_s)
    };
    // The outward normal is along grad L = 2 (x0, x1/e1^2); scaled by e1/2 to stay of order 1.
    let (g0, g1) = (x0 * e1, x1 * inv_e1);
    let inv_g = 1.0 / (g0 * g0 + g1 * g1).sqrt();
    let (dy0, dy1) = (y0 - x0, y1 - x1);
    let gap = (dy0 * dy0 + dy1 * dy1).sqrt();
    Quadrant {
        x0,
        x1,
        n0: g0 * inv_g,
        n1: g1 * inv_g,
        distance: if level < 1.0 { -gap } else { gap },
        iterations,
    }
}

/// A lower bound on the root `tau` that is tight to a small factor near the evolute's cusp
/// (`c0 ~ d`, small `c1`: the closest point near the major end), where `psi` bends and Newton
/// from the bounds `c1` and `c0 - d` would creep by a factor of about 1.5 per step.
///
/// With `delta = c0 - d`, `1 - r0^2 = (tau - delta)(tau + d + c0)/(tau + d)^2`, and the last
/// factor decreases in `tau >= 0`, so it is at most `K = (d + c0)/d^2`. At the root,
/// `r1^2 = 1 - r0^2`, hence `g(tau) = tau^2 (tau - delta) >= T = c1^2/K`; `g` increases
/// where it is positive, so any `L > max(delta, 0)` with `g(L) <= T` is below the root.
fn cusp_bound(c0: f64, c1: f64, d: f64) -> f64 {
    let delta = c0 - d;
    let t = c1 * c1 * d * d / (d + c0);
    // Each case is the smaller of two terms; the cube root (the slow one) is needed only
    // when the other term exceeds |delta|, near the cusp itself.
    if delta <= 0.0 {
        // g(L) = L^3 + |delta| L^2 <= T/2 + T/2. If L = sqrt(T/(2|delta|)) <= |delta|, then
        // L^3 <= |delta| L^2 = T/2: that L is the smaller.
        let l = (0.5 * t / -delta).sqrt();
        if l <= -delta {
            l
        } else {
            l.min((0.5 * t).cbrt())
        }
    } else {
        // L = delta + s: g(L) = (delta + s)^2 s <= (2 delta^2 + 2 s^2) s <= T/2 + T/2. If
        // s = T/(4 delta^2) <= delta, then s^3 <= delta^2 s = T/4: that s is the smaller.
        let s = 0.25 * t / (delta * delta);
        delta
            + if s <= delta {
                s
            } else {
                s.min((0.25 * t).cbrt())
            }
    }
}

#[cfg(test)]
mod tests;
