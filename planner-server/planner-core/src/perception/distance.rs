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
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn ellipse(x: f64, y: f64, a: f64, b: f64, phi: f64) -> Ellipse {
        Ellipse {
            center: Point2::new(x, y),
            a_m: a,
            b_m: b,
            phi_rad: phi,
        }
    }

    /// World point with axes coordinates `(u, w)`.
    fn from_axes(e: &Ellipse, u: f64, w: f64) -> Point2<f64> {
        let (s, c) = e.phi_rad.sin_cos();
        Point2::new(e.center.x + u * c - w * s, e.center.y + u * s + w * c)
    }

    /// Boundary point of parameter `theta`, world frame.
    fn boundary(e: &Ellipse, theta: f64) -> Point2<f64> {
        from_axes(e, e.a_m * theta.cos(), e.b_m * theta.sin())
    }

    /// Unsigned distance to the boundary by brute force, independent of the code under test:
    /// 20k parameter samples, then golden-section search around the best one.
    fn sampled_distance(e: &Ellipse, p: &Point2<f64>) -> f64 {
        let n = 20_000;
        let step = 2.0 * PI / n as f64;
        let f = |theta: f64| (boundary(e, theta) - p).norm();
        let best = (0..n)
            .map(|i| i as f64 * step)
            .min_by(|s, t| f(*s).total_cmp(&f(*t)))
            .unwrap_or(0.0);
        let (mut lo, mut hi) = (best - step, best + step);
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut m1, mut m2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        let (mut f1, mut f2) = (f(m1), f(m2));
        while hi - lo > 1e-15 {
            if f1 < f2 {
                hi = m2;
                (m2, f2) = (m1, f1);
                m1 = hi - g * (hi - lo);
                f1 = f(m1);
            } else {
                lo = m1;
                (m1, f1) = (m2, f2);
                m2 = lo + g * (hi - lo);
                f2 = f(m2);
            }
        }
        f(best).min(f1).min(f2)
    }

    fn assert_close(got: f64, want: f64, what: &str) {
        assert!((got - want).abs() < 1e-12, "{what}: {got} vs {want}");
    }

    fn assert_clearance(c: &Clearance, distance: f64, closest: [f64; 2], normal: [f64; 2]) {
        assert_close(c.distance_m, distance, "distance");
        assert_close(c.closest.x, closest[0], "closest x");
        assert_close(c.closest.y, closest[1], "closest y");
        assert_close(c.normal.x, normal[0], "normal x");
        assert_close(c.normal.y, normal[1], "normal y");
    }

    #[test]
    fn hand_worked_axis_points() {
        let e = ellipse(0.0, 0.0, 2.0, 1.0, 0.0);
        let c = |x: f64, y: f64| ellipse_clearance(&e, &Point2::new(x, y));
        // Outside on both axes and both sides.
        assert_clearance(&c(3.0, 0.0), 1.0, [2.0, 0.0], [1.0, 0.0]);
        assert_clearance(&c(-3.0, 0.0), 1.0, [-2.0, 0.0], [-1.0, 0.0]);
        assert_clearance(&c(0.0, 3.0), 2.0, [0.0, 1.0], [0.0, 1.0]);
        assert_clearance(&c(0.0, -1.5), 0.5, [0.0, -1.0], [0.0, -1.0]);
        // Inside on the minor axis: the nearer end of it.
        assert_clearance(&c(0.0, 0.5), -0.5, [0.0, 1.0], [0.0, 1.0]);
        assert_clearance(&c(0.0, -0.25), -0.75, [0.0, -1.0], [0.0, -1.0]);
        // Inside on the major axis beyond the cusp (a^2 - b^2)/a = 1.5: the major end.
        assert_clearance(&c(1.9, 0.0), -0.1, [2.0, 0.0], [1.0, 0.0]);
        assert_clearance(&c(-1.6, 0.0), -0.4, [-2.0, 0.0], [-1.0, 0.0]);
        // On the medial axis at 0.75: x0 = a^2 y0/(a^2 - b^2) = 1, x1 = b sqrt(1 - 1/4),
        // on the +minor side; the normal is along (x0/a^2, x1/b^2) = (1/4, sqrt(3)/2).
        let x1 = 0.75f64.sqrt();
        let n = Vector2::new(0.25, x1).normalize();
        assert_clearance(
            &c(0.75, 0.0),
            -(0.25f64.powi(2) + 0.75).sqrt(),
            [1.0, x1],
            [n.x, n.y],
        );
        // On the boundary.
        assert_clearance(&c(2.0, 0.0), 0.0, [2.0, 0.0], [1.0, 0.0]);
        assert_clearance(&c(0.0, -1.0), 0.0, [0.0, -1.0], [0.0, -1.0]);
        // The centre: the minor end on its positive side.
        assert_clearance(&c(0.0, 0.0), -1.0, [0.0, 1.0], [0.0, 1.0]);
    }

    #[test]
    fn the_centre_of_a_thin_rotated_wall_is_b_inside() {
        // A 3 m wall as a 1.5 m x 1.5 mm ellipse.
        let phi = 0.3;
        let e = ellipse(1.0, 2.0, 1.5, 1.5e-3, phi);
        let c = ellipse_clearance(&e, &e.center);
        let minor = Vector2::new(-phi.sin(), phi.cos());
        assert_close(c.distance_m, -1.5e-3, "distance");
        assert!((c.closest - (e.center + 1.5e-3 * minor)).norm() < 1e-12);
        assert!((c.normal - minor).norm() < 1e-12);
        // 10 cm beyond a tip, on the axis.
        let tip = from_axes(&e, 1.6, 0.0);
        let c = ellipse_clearance(&e, &tip);
        assert_close(c.distance_m, 0.1, "beyond the tip");
        assert!((c.closest - from_axes(&e, 1.5, 0.0)).norm() < 1e-12);
        // Off the tip, the exact distance is the brute force's.
        let p = from_axes(&e, 1.45, 0.05);
        let c = ellipse_clearance(&e, &p);
        assert!((c.distance_m - sampled_distance(&e, &p)).abs() < 1e-12);
    }

    #[test]
    fn offsets_along_the_normal_give_their_length() {
        // Outside a convex set, x + delta n has distance delta for every delta > 0.
        for (a, b) in [(2.0, 1.0), (1.5, 1.5e-3), (1.0, 1e-4)] {
            let e = ellipse(-0.5, 0.25, a, b, -1.1);
            for k in 0..64 {
                let theta = 0.1 + k as f64 * (2.0 * PI / 64.0);
                let (ct, st) = (theta.cos(), theta.sin());
                let x = from_axes(&e, a * ct, b * st);
                let (s, c) = e.phi_rad.sin_cos();
                let (nu, nw) = (ct / a, st / b);
                let n = Vector2::new(nu * c - nw * s, nu * s + nw * c).normalize();
                // Inside, x - delta n is at -delta while delta is below the radius of
                // curvature (b^2/a = 1e-8 m at the sharpest tip here).
                let inside = ellipse_clearance(&e, &(x - 1e-9 * n));
                assert!(
                    (inside.distance_m + 1e-9).abs() < 1e-12,
                    "{a} {b} {theta}: {inside:?}"
                );
                assert!((inside.closest - x).norm() < 1e-9, "{a} {b} {theta}");
                for delta in [0.0, 1e-9, 1e-3, 1.0, 100.0] {
                    let got = ellipse_clearance(&e, &(x + delta * n));
                    let tol = 1e-12 * (1.0 + delta);
                    assert!(
                        (got.distance_m - delta).abs() < tol,
                        "{a} {b} {theta} {delta}: {got:?}"
                    );
                    assert!((got.closest - x).norm() < 1e-9, "{a} {b} {theta} {delta}");
                    assert!((got.normal - n).norm() < 1e-9, "{a} {b} {theta} {delta}");
                }
            }
        }
    }

    #[test]
    fn semi_axes_in_either_order() {
        let e = ellipse(0.5, -1.0, 0.4, 1.3, 0.2);
        let turned = ellipse(0.5, -1.0, 1.3, 0.4, 0.2 + FRAC_PI_2);
        for p in [
            Point2::new(0.0, 0.0),
            Point2::new(0.6, -1.1),
            Point2::new(2.0, 1.0),
        ] {
            let (c, t) = (ellipse_clearance(&e, &p), ellipse_clearance(&turned, &p));
            assert!((c.distance_m - t.distance_m).abs() < 1e-12, "{c:?} {t:?}");
            assert!((c.closest - t.closest).norm() < 1e-12, "{c:?} {t:?}");
            assert!((c.distance_m.abs() - sampled_distance(&turned, &p)).abs() < 1e-12);
        }
    }

    #[test]
    fn non_finite_points_give_non_finite_distances_not_a_hang() {
        let e = ellipse(0.0, 0.0, 2.0, 1.0, 0.3);
        for p in [Point2::new(f64::NAN, 0.0), Point2::new(f64::INFINITY, 1.0)] {
            assert!(!ellipse_clearance(&e, &p).distance_m.is_finite(), "{p}");
            assert!(
                !circle_clearance(&e.center, 1.0, &p).distance_m.is_finite(),
                "{p}"
            );
        }
    }

    #[test]
    fn circles_in_closed_form() {
        let center = Point2::new(1.0, 1.0);
        let c = circle_clearance(&center, 0.5, &Point2::new(2.0, 1.0));
        assert_clearance(&c, 0.5, [1.5, 1.0], [1.0, 0.0]);
        let c = circle_clearance(&center, 0.5, &Point2::new(1.0, 0.8));
        assert_clearance(&c, -0.3, [1.0, 0.5], [0.0, -1.0]);
        // The centre: the documented +x choice.
        let c = circle_clearance(&center, 0.5, &center);
        assert_clearance(&c, -0.5, [1.5, 1.0], [1.0, 0.0]);
        // An ellipse with a == b takes the same path, whatever its angle.
        let e = ellipse(1.0, 1.0, 0.5, 0.5, 0.7);
        let p = Point2::new(1.3, 1.4);
        assert_eq!(
            ellipse_clearance(&e, &p),
            circle_clearance(&center, 0.5, &p)
        );
        // A near-circle beyond the short-cut agrees with the circle to its gap.
        let e = ellipse(1.0, 1.0, 0.5, 0.5 * (1.0 - 1e-9), 0.7);
        let got = ellipse_clearance(&e, &p);
        assert!((got.distance_m - circle_clearance(&center, 0.5, &p).distance_m).abs() < 1e-9);
        assert!((got.distance_m - sampled_distance(&e, &p)).abs() < 1e-12);
    }

    #[test]
    fn iterations_are_few_everywhere() {
        // A dense sweep of the first quadrant for axis ratios up to 1e4: linear and
        // logarithmic grids (near the axes, the boundary, the evolute's cusp, far away).
        let mut values: Vec<f64> = (0..=400).map(|i| i as f64 * 0.01).collect();
        values.extend((0..=300).map(|i| 10f64.powf(-12.0 + i as f64 * 0.05)));
        let mut worst = (0, 0.0, 0.0, 0.0);
        for e1 in [0.999_999, 0.9, 0.5, 0.1, 1e-2, 1e-3, 1e-4] {
            let d = (1.0 - e1) * (1.0 + e1);
            let mut ys: Vec<f64> = values.clone();
            // Around the cusp of the evolute, d, and the major end, 1.
            ys.extend(
                values
                    .iter()
                    .flat_map(|v| [d + v * 1e-3, d - v * 1e-3, 1.0 - v * 1e-3]),
            );
            let y1s: Vec<f64> = values
                .iter()
                .flat_map(|v| [*v, v * e1, e1 - v * e1 * 1e-3])
                .collect();
            for &y0 in &ys {
                for &y1 in &y1s {
                    if y0 < 0.0 || y1 < 0.0 {
                        continue;
                    }
                    let q = first_quadrant(y0, y1, e1);
                    if q.iterations > worst.0 {
                        worst = (q.iterations, e1, y0, y1);
                    }
                }
            }
        }
        println!("worst iterations (count, e1, y0, y1): {worst:?}");
        assert!(worst.0 <= WORST_ITERATIONS, "{worst:?}");
    }

    /// A measurement, not a check: `cargo test --release -p planner-server --lib
    /// safety::distance -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn timing() {
        let walls = [
            ellipse(0.3, -0.2, 1.5, 1.5e-3, 0.4),
            ellipse(0.3, -0.2, 0.3, 0.1, -1.2),
            ellipse(0.3, -0.2, 0.2, 0.18, 0.1),
        ];
        for e in &walls {
            // Points around the robot's working range: 1024 of them on a spiral.
            let points: Vec<Point2<f64>> = (0..1024)
                .map(|i| {
                    let r = 0.01 + 2.0 * i as f64 / 1024.0;
                    let t = i as f64 * 2.399;
                    Point2::new(0.3 + r * t.cos(), -0.2 + r * t.sin())
                })
                .collect();
            let rounds = 2000;
            let start = std::time::Instant::now();
            let mut sum = 0.0;
            for _ in 0..rounds {
                for p in &points {
                    sum += std::hint::black_box(ellipse_clearance(
                        std::hint::black_box(e),
                        std::hint::black_box(p),
                    ))
                    .distance_m;
                }
            }
            let ns = start.elapsed().as_nanos() as f64 / (rounds * points.len()) as f64;
            let (worst, total) = points.iter().fold((0, 0), |(w, t), p| {
                let q = e.to_axes(p);
                let it =
                    first_quadrant(q.x.abs() / e.a_m, q.y.abs() / e.a_m, e.b_m / e.a_m).iterations;
                (w.max(it), t + it)
            });
            println!(
                "a {} b {}: {ns:.1} ns per point, iterations mean {:.2} max {worst} ({sum})",
                e.a_m,
                e.b_m,
                total as f64 / points.len() as f64
            );
        }
    }

    /// An ellipse with axis ratio up to 1e4 and a point in one of six regimes, given by
    /// axes coordinates.
    fn case() -> impl Strategy<Value = (Ellipse, Point2<f64>)> {
        (
            (-5.0f64..5.0, -5.0f64..5.0, 0.01f64..3.0, 0.0f64..4.0),
            -FRAC_PI_2..FRAC_PI_2,
            0usize..6,
            (0.0f64..2.0 * PI, 0.0f64..1.0, 0.0f64..1.0, any::<bool>()),
        )
            .prop_map(|((x, y, a, log_ratio), phi, mode, (theta, s, k, flip))| {
                let e = ellipse(x, y, a, a / 10f64.powf(log_ratio), phi);
                let (a, b) = (e.a_m, e.b_m);
                let sign = if flip { -1.0 } else { 1.0 };
                let (ct, st) = (theta.cos(), theta.sin());
                let (u, w) = match mode {
                    // Inside, from the centre to the boundary.
                    0 => (s * a * ct, s * b * st),
                    // Within 1e-9 a to 0.1 a of the boundary along its normal, either side.
                    1 => {
                        let n = Vector2::new(ct / a, st / b).normalize();
                        let delta = sign * a * 10f64.powf(-9.0 + 8.0 * k);
                        (a * ct + delta * n.x, b * st + delta * n.y)
                    }
                    // Far: up to 100 times the size.
                    2 => {
                        let f = 1.0 + 10f64.powf(2.0 * k);
                        (f * a * ct, f * a * st)
                    }
                    // Anywhere in a box of twice the size.
                    3 => (2.0 * a * (2.0 * s - 1.0), 2.0 * a * (2.0 * k - 1.0)),
                    // On an axis.
                    4 if flip => (1.5 * a * (2.0 * s - 1.0), 0.0),
                    4 => (0.0, 1.5 * b * (2.0 * s - 1.0)),
                    // Just off the medial axis, inside.
                    _ => (
                        (a * a - b * b) / a * (2.0 * s - 1.0),
                        sign * b * 10f64.powf(-9.0 + 8.0 * k),
                    ),
                };
                (e, from_axes(&e, u, w))
            })
    }

    /// Distance from `p` to the inside medial axis, the set where the signed distance is
    /// not smooth, in axes coordinates (an independent formula).
    fn distance_to_medial_axis(e: &Ellipse, p: &Point2<f64>) -> f64 {
        let q = e.to_axes(p);
        let half = (e.a_m * e.a_m - e.b_m * e.b_m) / e.a_m;
        (q.x.abs() - half).max(0.0).hypot(q.y)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(crate::testing::proptest_cases(500)))]

        #[test]
        fn matches_dense_boundary_sampling((e, p) in case()) {
            let c = ellipse_clearance(&e, &p);
            let sampled = sampled_distance(&e, &p);
            prop_assert!(c.distance_m.abs() <= sampled + 1e-9, "{c:?} sampled {sampled}");
            prop_assert!(sampled - c.distance_m.abs() <= 1e-6, "{c:?} sampled {sampled}");
            // The sign is the level's, away from the boundary.
            if c.distance_m.abs() > 1e-9 {
                prop_assert_eq!(c.distance_m < 0.0, e.level(&p) < 1.0, "{:?}", c);
            }
            // The closest point is that far away.
            prop_assert!(((c.closest - p).norm() - c.distance_m.abs()).abs() < 1e-12 * (1.0 + sampled));
        }

        #[test]
        fn the_closest_point_is_on_the_ellipse((e, p) in case()) {
            let c = ellipse_clearance(&e, &p);
            prop_assert!((e.level(&c.closest) - 1.0).abs() < 1e-9, "{c:?} level {}", e.level(&c.closest));
            prop_assert!((c.normal.norm() - 1.0).abs() < 1e-12);
            // The normal is the boundary's: along grad level at the closest point. About the
            // origin, and within the rounding of the closest point: at a thin tip the
            // normal turns by a/b^2 per metre.
            let p = Point2::origin() + (p - e.center);
            let e = Ellipse { center: Point2::origin(), ..e };
            let c = ellipse_clearance(&e, &p);
            let q = e.to_axes(&c.closest);
            let (s, cs) = e.phi_rad.sin_cos();
            let (gu, gw) = (q.x / (e.a_m * e.a_m), q.y / (e.b_m * e.b_m));
            let g = Vector2::new(gu * cs - gw * s, gu * s + gw * cs).normalize();
            let tol = 1e-9 + 1e-15 * (e.a_m / e.b_m).powi(2);
            prop_assert!((c.normal - g).norm() < tol, "{c:?} vs {g:?}");
        }

        #[test]
        fn the_gradient_matches_finite_differences((e, p) in case()) {
            // About the origin, so that the steps are not lost to the centre's rounding.
            let p = Point2::origin() + (p - e.center);
            let e = Ellipse { center: Point2::origin(), ..e };
            // The distance's derivatives vary on the scale of the distance to the medial
            // axis near it, and of the ellipse around a thin tip.
            let m = distance_to_medial_axis(&e, &p);
            if m <= 1e-5 * e.a_m {
                return Ok(());
            }
            let h = 1e-3 * m.min(e.a_m);
            let f = |dx: f64, dy: f64| ellipse_clearance(&e, &(p + Vector2::new(dx, dy))).distance_m;
            let fd = Vector2::new(f(h, 0.0) - f(-h, 0.0), f(0.0, h) - f(0.0, -h)) / (2.0 * h);
            let c = ellipse_clearance(&e, &p);
            prop_assert!((c.normal - fd).norm() < 1e-5, "{c:?} fd {fd:?} h {h}");
        }

        #[test]
        fn a_disc_of_the_clearance_stays_off_the_ellipse((e, p) in case()) {
            // Outside, the disc of radius `distance_m` is off the ellipse (the barrier's
            // guarantee); inside, the disc of radius `-distance_m` is within it.
            let c = ellipse_clearance(&e, &p);
            let r = c.distance_m.abs();
            let outside = c.distance_m >= 0.0;
            let n = 3600;
            // The disc touches the boundary where the normal through the point meets it.
            let touching = p - c.distance_m * c.normal;
            for q in (0..n)
                .map(|i| {
                    let t = i as f64 * (2.0 * PI / n as f64);
                    p + r * Vector2::new(t.cos(), t.sin())
                })
                .chain([touching])
            {
                let level = e.level(&q);
                if outside {
                    prop_assert!(level >= 1.0 - 1e-9, "{c:?}: {q} at level {level}");
                } else {
                    prop_assert!(level <= 1.0 + 1e-9, "{c:?}: {q} at level {level}");
                }
            }
        }
    }
}
