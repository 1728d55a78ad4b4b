//! Ellipses (and circles, as ellipses with equal semi-axes) in the plane.

use nalgebra::{Point2, Vector2};
use std::f64::consts::{FRAC_PI_2, PI};

/// The set `{p : ((p - c) rotated by -phi) scaled by (1/a, 1/b) has norm <= 1}`.
///
/// Invariants kept by every constructor in this crate: `a_m >= b_m > 0` and
/// `phi_rad` in `(-pi/2, pi/2]` (an ellipse is symmetric under a half turn).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipse {
    pub center: Point2<f64>,
    /// Semi-major axis.
    pub a_m: f64,
    /// Semi-minor axis.
    pub b_m: f64,
    /// Angle of the major axis from the world +x axis.
    pub phi_rad: f64,
}

impl Ellipse {
    pub fn circle(center: Point2<f64>, radius_m: f64) -> Self {
        Self {
            center,
            a_m: radius_m,
            b_m: radius_m,
            phi_rad: 0.0,
        }
    }

    pub fn area_m2(&self) -> f64 {
        PI * self.a_m * self.b_m
    }

    /// Coordinates of `p` along the major and minor axes, relative to the centre.
    #[inline]
    pub fn to_axes(&self, p: &Point2<f64>) -> Vector2<f64> {
        self.frame().to_axes(p)
    }

    /// `(u/a)^2 + (w/b)^2`: below 1 inside, 1 on the boundary.
    #[inline]
    pub fn level(&self, p: &Point2<f64>) -> f64 {
        self.frame().level(p)
    }

    pub fn contains(&self, p: &Point2<f64>) -> bool {
        self.level(p) <= 1.0
    }

    /// The ellipse's axes with the trigonometry done once, for evaluating many points.
    #[inline]
    pub fn frame(&self) -> AxesFrame {
        let (sin, cos) = self.phi_rad.sin_cos();
        AxesFrame {
            center: self.center,
            cos,
            sin,
            inv_a: 1.0 / self.a_m,
            inv_b: 1.0 / self.b_m,
        }
    }

    /// The share of `points` inside, in [0, 1]; 1 for no points.
    pub fn coverage(&self, points: &[Point2<f64>]) -> f64 {
        if points.is_empty() {
            return 1.0;
        }
        let frame = self.frame();
        points.iter().filter(|p| frame.level(p) <= 1.0).count() as f64 / points.len() as f64
    }

    /// Both semi-axes widened by `d_m`, as eq. (12) does with `a + d_safe`, `b + d_safe`.
    pub fn inflated(&self, d_m: f64) -> Self {
        Self {
            a_m: self.a_m + d_m,
            b_m: self.b_m + d_m,
            ..*self
        }
    }

    /// Restores the invariants after semi-axes were set independently.
    pub(crate) fn normalized(mut self) -> Self {
        if self.b_m > self.a_m {
            std::mem::swap(&mut self.a_m, &mut self.b_m);
            self.phi_rad += FRAC_PI_2;
        }
        self.phi_rad = wrap_half_turn(self.phi_rad);
        self
    }

    /// The ellipse `{x : (x - c)^T (k S)^-1 (x - c) <= 1}` for a symmetric positive
    /// semi-definite 2x2 `S = [[sxx, sxy], [sxy, syy]]`: semi-axes `sqrt(k lambda)`, major axis
    /// along the eigenvector of the largest eigenvalue. This is eq. (7) with `k = 1.5` and `S`
    /// the covariance; degenerate `S` gives zero semi-axes, which callers clamp.
    pub fn from_scatter(center: Point2<f64>, sxx: f64, sxy: f64, syy: f64, k: f64) -> Self {
        let mean = 0.5 * (sxx + syy);
        let half_gap = (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt();
        let lambda_max = mean + half_gap;
        let lambda_min = (mean - half_gap).max(0.0);
        // Closed form of the major eigenvector's angle; atan2(0, 0) = 0 for a round scatter.
        let phi_rad = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        Self {
            center,
            a_m: (k * lambda_max).max(0.0).sqrt(),
            b_m: (k * lambda_min).sqrt(),
            phi_rad,
        }
        .normalized()
    }
}

/// An ellipse's centre, axis directions and semi-axes, ready to evaluate points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxesFrame {
    center: Point2<f64>,
    cos: f64,
    sin: f64,
    /// `1 / a_m` and `1 / b_m`: a level is evaluated for every point of a cluster, and two
    /// divisions per point were most of the cost.
    inv_a: f64,
    inv_b: f64,
}

impl AxesFrame {
    #[inline]
    pub fn to_axes(&self, p: &Point2<f64>) -> Vector2<f64> {
        let d = p - self.center;
        Vector2::new(
            d.x * self.cos + d.y * self.sin,
            -d.x * self.sin + d.y * self.cos,
        )
    }

    /// See [`Ellipse::level`]. The same arithmetic in the same order, so that both give the
    /// same value to the last bit.
    #[inline]
    pub fn level(&self, p: &Point2<f64>) -> f64 {
        let q = self.to_axes(p);
        (q.x * self.inv_a).powi(2) + (q.y * self.inv_b).powi(2)
    }
}

/// Maps an angle to `(-pi/2, pi/2]`.
pub fn wrap_half_turn(phi_rad: f64) -> f64 {
    if !phi_rad.is_finite() {
        return 0.0;
    }
    let mut phi = phi_rad.rem_euclid(PI); // [0, pi)
    if phi > FRAC_PI_2 {
        phi -= PI;
    }
    phi
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_scatter_of_an_axis_aligned_and_a_rotated_scatter() {
        let e = Ellipse::from_scatter(Point2::origin(), 4.0, 0.0, 1.0, 1.0);
        assert!((e.a_m - 2.0).abs() < 1e-12 && (e.b_m - 1.0).abs() < 1e-12);
        assert!(e.phi_rad.abs() < 1e-12);
        // Same scatter turned by 30 degrees.
        let t = 30f64.to_radians();
        let (s, c) = t.sin_cos();
        let (sxx, sxy, syy) = (4.0 * c * c + s * s, 3.0 * s * c, 4.0 * s * s + c * c);
        let e = Ellipse::from_scatter(Point2::origin(), sxx, sxy, syy, 1.0);
        assert!((e.a_m - 2.0).abs() < 1e-12 && (e.b_m - 1.0).abs() < 1e-12);
        assert!((e.phi_rad - t).abs() < 1e-12);
        assert!((e.level(&Point2::new(2.0 * c, 2.0 * s)) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn wrap_half_turn_range() {
        for (phi, want) in [(PI, 0.0), (-FRAC_PI_2, FRAC_PI_2), (0.75 * PI, -0.25 * PI)] {
            assert!((wrap_half_turn(phi) - want).abs() < 1e-12, "{phi}");
        }
        assert_eq!(wrap_half_turn(f64::NAN), 0.0);
    }
}
