//! Barrier (eqs. 9 and 12) and Lyapunov (eq. 10) functions of the unicycle (eq. 8), with
//! their Lie derivatives in closed form.
//!
//! State `x = [X, Y, theta]`, `f(x) = [v cos theta, v sin theta, 0]`, `g(x) = [0, 0, 1]`, so
//! for any `h`: `L_f h = v (dh/dX cos theta + dh/dY sin theta)` and `L_g h = dh/dtheta`.

use crate::perception::Ellipse;
use nalgebra::Point2;
use proto::Pose2;

/// A barrier value and its Lie derivatives at one state: the CBF row is
/// `lf_h + lg_h * omega + c2 * h >= 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Barrier {
    pub h: f64,
    pub lf_h: f64,
    pub lg_h: f64,
}

/// Eq. (9) for a circle of radius `radius_m` (already including `d_safe`) at `center`:
/// `h = |p - c|^2 - R^2 + 2 v (cos theta, sin theta) . (p - c)`, in m^2.
pub fn cbf_circle(state: &Pose2, v_mps: f64, center: &Point2<f64>, radius_m: f64) -> Barrier {
    let (sin, cos) = state.theta_rad.sin_cos();
    let (dx, dy) = (state.x_m - center.x, state.y_m - center.y);
    let along = cos * dx + sin * dy;
    let across = -sin * dx + cos * dy;
    Barrier {
        h: dx * dx + dy * dy - radius_m * radius_m + 2.0 * v_mps * along,
        // dh/dX = 2 dx + 2 v cos, dh/dY = 2 dy + 2 v sin.
        lf_h: 2.0 * v_mps * along + 2.0 * v_mps * v_mps,
        lg_h: 2.0 * v_mps * across,
    }
}

/// Eq. (12) for an ellipse whose semi-axes already include `d_safe`; dimensionless.
///
/// In the ellipse frame, `xi` along the major axis and `eta` along the minor, with the
/// velocity `(xi_dot, eta_dot) = v (cos(theta - phi), sin(theta - phi))`:
/// `h = xi^2/A^2 + eta^2/B^2 + 2 xi xi_dot/A^2 + 2 eta eta_dot/B^2 - 1`.
pub fn cbf_ellipse(state: &Pose2, v_mps: f64, e: &Ellipse) -> Barrier {
    let (sp, cp) = e.phi_rad.sin_cos();
    let (dx, dy) = (state.x_m - e.center.x, state.y_m - e.center.y);
    let xi = dx * cp + dy * sp;
    let eta = -dx * sp + dy * cp;
    let (s_rel, c_rel) = (state.theta_rad - e.phi_rad).sin_cos();
    let (xi_dot, eta_dot) = (v_mps * c_rel, v_mps * s_rel);
    let (ia2, ib2) = (1.0 / (e.a_m * e.a_m), 1.0 / (e.b_m * e.b_m));
    Barrier {
        h: xi * xi * ia2 + eta * eta * ib2 + 2.0 * (xi * xi_dot * ia2 + eta * eta_dot * ib2) - 1.0,
        // dh/dxi = 2 (xi + xi_dot)/A^2 and dxi/dt = xi_dot along f; likewise for eta.
        lf_h: 2.0 * (xi + xi_dot) * xi_dot * ia2 + 2.0 * (eta + eta_dot) * eta_dot * ib2,
        // d(xi_dot)/dtheta = -eta_dot, d(eta_dot)/dtheta = xi_dot.
        lg_h: 2.0 * (-xi * eta_dot * ia2 + eta * xi_dot * ib2),
    }
}

/// Eq. (10) and its derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lyapunov {
    pub v: f64,
    pub lf_v: f64,
    /// Always 0: `V` does not depend on `theta`. Kept to make that visible.
    pub lg_v: f64,
}

/// `V = (X - X_goal)^2 + (Y - Y_goal)^2`.
pub fn clf(state: &Pose2, v_mps: f64, goal: [f64; 2]) -> Lyapunov {
    let (sin, cos) = state.theta_rad.sin_cos();
    let (dx, dy) = (state.x_m - goal[0], state.y_m - goal[1]);
    Lyapunov {
        v: dx * dx + dy * dy,
        lf_v: 2.0 * v_mps * (dx * cos + dy * sin),
        lg_v: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// d/dt h(x(t)) along xdot = f + g omega, by central differences of the exact flow of
    /// the unicycle over a tiny step (the barrier's v held fixed).
    fn numeric_hdot(h: impl Fn(&Pose2) -> f64, x: &Pose2, v: f64, omega: f64) -> f64 {
        let dt = 1e-6;
        let step = |s: f64| {
            Pose2::new(
                x.x_m + s * v * x.theta_rad.cos(),
                x.y_m + s * v * x.theta_rad.sin(),
                x.theta_rad + s * omega,
            )
        };
        (h(&step(dt)) - h(&step(-dt))) / (2.0 * dt)
    }

    proptest! {
        #[test]
        fn lie_derivatives_match_finite_differences(
            x in -2.0f64..2.0, y in -2.0f64..2.0, theta in -3.2f64..3.2,
            v in 0.0f64..0.3, omega in -3.0f64..3.0,
            cx in -2.0f64..2.0, cy in -2.0f64..2.0,
            a in 0.05f64..1.0, ratio in 0.05f64..1.0, phi in -1.6f64..1.6,
        ) {
            let state = Pose2::new(x, y, theta);
            let c = Point2::new(cx, cy);
            let circle = |s: &Pose2| cbf_circle(s, v, &c, a).h;
            let b = cbf_circle(&state, v, &c, a);
            let want = numeric_hdot(circle, &state, v, omega);
            prop_assert!((b.lf_h + b.lg_h * omega - want).abs() < 1e-5 * (1.0 + want.abs()), "circle {b:?} vs {want}");

            let e = Ellipse { center: c, a_m: a, b_m: a * ratio, phi_rad: phi };
            let ellipse = |s: &Pose2| cbf_ellipse(s, v, &e).h;
            let b = cbf_ellipse(&state, v, &e);
            let want = numeric_hdot(ellipse, &state, v, omega);
            prop_assert!((b.lf_h + b.lg_h * omega - want).abs() < 1e-5 * (1.0 + want.abs()), "ellipse {b:?} vs {want}");

            let goal = [cx, cy];
            let l = clf(&state, v, goal);
            let want = numeric_hdot(|s| clf(s, v, goal).v, &state, v, omega);
            prop_assert!((l.lf_v + l.lg_v * omega - want).abs() < 1e-5 * (1.0 + want.abs()));
        }

        #[test]
        fn circle_form_is_the_ellipse_form_times_r_squared(
            x in -2.0f64..2.0, y in -2.0f64..2.0, theta in -3.2f64..3.2,
            v in 0.0f64..0.3, r in 0.05f64..1.0, phi in -1.6f64..1.6,
        ) {
            let state = Pose2::new(x, y, theta);
            let c = Point2::new(0.3, -0.2);
            let circle = cbf_circle(&state, v, &c, r);
            let ellipse = cbf_ellipse(&state, v, &Ellipse { center: c, a_m: r, b_m: r, phi_rad: phi });
            let r2 = r * r;
            for (p, q) in [(circle.h, ellipse.h), (circle.lf_h, ellipse.lf_h), (circle.lg_h, ellipse.lg_h)] {
                prop_assert!((p - q * r2).abs() < 1e-9 * (1.0 + p.abs()), "{circle:?} {ellipse:?}");
            }
        }
    }
}
