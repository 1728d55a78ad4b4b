//! The five obstacle models of DESIGN section 5, fitted to one cluster.

use super::ellipse::Ellipse;
use super::mvee::minimum_area_ellipse;
use super::PerceptionError;
use nalgebra::Point2;
use serde::{Deserialize, Serialize};

/// Which shape stands for a cluster in the safety filter.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// The paper's circle baseline: centroid, radius to the farthest point.
    CircleCentroid,
    /// The minimum enclosing circle (Welzl).
    CircleMin,
    /// Eq. (7) exactly: covariance ellipse with `a = sqrt(1.5 lambda_max)`. Does not contain
    /// every point in general.
    EllipsePaper,
    /// The covariance ellipse scaled so that every point is inside.
    EllipseCover,
    /// The minimum-area enclosing ellipse of the hull, scaled so that every point is inside.
    /// The default: the smallest model that provably holds every point.
    #[default]
    EllipseMvee,
}

impl ModelKind {
    pub const ALL: [ModelKind; 5] = [
        ModelKind::CircleCentroid,
        ModelKind::CircleMin,
        ModelKind::EllipsePaper,
        ModelKind::EllipseCover,
        ModelKind::EllipseMvee,
    ];

    /// The name used on the command line, in files and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::CircleCentroid => "circle-centroid",
            ModelKind::CircleMin => "circle-min",
            ModelKind::EllipsePaper => "ellipse-paper",
            ModelKind::EllipseCover => "ellipse-cover",
            ModelKind::EllipseMvee => "ellipse-mvee",
        }
    }

    /// Whether the model is guaranteed to contain every point of its cluster.
    pub fn encloses_all_points(self) -> bool {
        !matches!(self, ModelKind::EllipsePaper)
    }
}

impl proto::choice::Choice for ModelKind {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (ModelKind::CircleCentroid, "circle-centroid", "The paper's circle baseline: centroid, radius to the farthest point"),
        (ModelKind::CircleMin, "circle-min", "The minimum enclosing circle (Welzl)"),
        (ModelKind::EllipsePaper, "ellipse-paper", "Eq. (7) exactly: covariance ellipse with `a = sqrt(1.5 lambda_max)`. Does not contain every point in general"),
        (ModelKind::EllipseCover, "ellipse-cover", "The covariance ellipse scaled so that every point is inside"),
        (ModelKind::EllipseMvee, "ellipse-mvee", "The minimum-area enclosing ellipse of the hull, scaled so that every point is inside. The default: the smallest model that provably holds every point"),
    ];
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ModelKind {
    type Err = PerceptionError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ModelKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| PerceptionError::UnknownModel(s.to_string()))
    }
}

/// Settings of the model fits.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelSettings {
    /// Smallest semi-axis any model reports, in metres. Default 0.01 m, the LDS-01's range
    /// noise: one point, two points, duplicates and a wall seen edge-on would otherwise give a
    /// zero semi-axis and a singular CBF.
    pub min_semi_axis_m: f64,
    /// Relative optimality gap at which the first-order MVEE iteration stops, when the Newton
    /// phase (which solves to 1e-6) gives up: points on a common conic. Default 1e-3, which
    /// bounds the area excess over the true minimum well below 1%.
    pub mvee_tolerance: f64,
    /// Iteration cap of each MVEE phase. Default 1000; hulls of LiDAR clusters need a few
    /// Newton steps, or tens of first-order ones.
    pub mvee_max_iterations: usize,
}

impl Default for ModelSettings {
    fn default() -> Self {
        Self {
            min_semi_axis_m: 0.01,
            mvee_tolerance: 1e-3,
            mvee_max_iterations: 1000,
        }
    }
}

impl ModelSettings {
    pub fn validate(&self) -> Result<(), PerceptionError> {
        super::positive_setting("min_semi_axis_m", self.min_semi_axis_m)?;
        super::positive_setting("mvee_tolerance", self.mvee_tolerance)
    }
}

/// One fitted model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObstacleModel {
    pub kind: ModelKind,
    pub ellipse: Ellipse,
    /// Share of the cluster's points inside `ellipse`, in [0, 1].
    pub coverage: f64,
}

/// Widening applied when scaling to cover, so that rounding in `level` never leaves the
/// farthest point a hair outside (1e-10 relative: 1e-11 m on a 10 cm obstacle).
const COVER_MARGIN: f64 = 1.0 + 1e-10;

/// Fits `kind` to a cluster. `hull` must be the convex hull of `points` (as
/// [`super::hull::convex_hull`] gives it); both must be finite. An empty cluster gives a
/// minimum-size circle at the origin with coverage 1.
pub fn fit_model(
    kind: ModelKind,
    points: &[Point2<f64>],
    hull: &[Point2<f64>],
    settings: &ModelSettings,
) -> ObstacleModel {
    let ellipse = match kind {
        ModelKind::CircleCentroid => circle_centroid(points, hull, settings),
        ModelKind::CircleMin => circle_min(hull, settings),
        ModelKind::EllipsePaper => ellipse_paper(points, settings),
        ModelKind::EllipseCover => ellipse_cover(points, hull, settings),
        ModelKind::EllipseMvee => ellipse_mvee(points, hull, settings),
    };
    ObstacleModel {
        kind,
        ellipse,
        coverage: ellipse.coverage(points),
    }
}

/// Mean and population covariance (divided by n: for points spread evenly along a wall of
/// length L it gives the variance L^2 / 12 that DESIGN's note on eq. (7) assumes).
///
/// One pass over the points, about the first of them rather than the origin, so that the
/// moments are of the cluster's own size and the cancellation in `E[d^2] - E[d]^2` costs a
/// few bits at most; two passes (mean, then deviations) cost twice the time in dependent
/// additions.
fn mean_and_covariance(points: &[Point2<f64>]) -> (Point2<f64>, (f64, f64, f64)) {
    let Some(origin) = points.first() else {
        return (Point2::origin(), (0.0, 0.0, 0.0));
    };
    let (mut sx, mut sy) = (0.0, 0.0);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p.x - origin.x, p.y - origin.y);
        sx += dx;
        sy += dy;
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let inv_n = 1.0 / points.len() as f64;
    let (mx, my) = (sx * inv_n, sy * inv_n);
    let covariance = (
        (sxx * inv_n - mx * mx).max(0.0),
        sxy * inv_n - mx * my,
        (syy * inv_n - my * my).max(0.0),
    );
    (Point2::new(origin.x + mx, origin.y + my), covariance)
}

/// Raises both semi-axes to at least `min_m`. Growing a semi-axis with the centre and
/// orientation fixed only enlarges the set, so coverage never drops.
fn clamp_axes(e: Ellipse, min_m: f64) -> Ellipse {
    Ellipse {
        a_m: if e.a_m.is_finite() {
            e.a_m.max(min_m)
        } else {
            min_m
        },
        b_m: if e.b_m.is_finite() {
            e.b_m.max(min_m)
        } else {
            min_m
        },
        ..e
    }
    .normalized()
}

/// Scales `shape` about its centre so that the farthest hull vertex lies on the boundary
/// (`grow_only`: never shrink). An ellipse is convex, so holding the hull's vertices is holding
/// every point of the cluster; `COVER_MARGIN` absorbs the rounding of points inside the hull,
/// and `fit_model` measures coverage over all points anyway. `shape`'s semi-axes must be
/// positive.
fn scaled_to_cover(shape: Ellipse, hull: &[Point2<f64>], grow_only: bool) -> Ellipse {
    let frame = shape.frame();
    let worst = hull.iter().map(|p| frame.level(p)).fold(0.0, f64::max);
    if !worst.is_finite() || (grow_only && worst <= 1.0) {
        return shape;
    }
    let k = worst.sqrt() * COVER_MARGIN;
    Ellipse {
        a_m: shape.a_m * k,
        b_m: shape.b_m * k,
        ..shape
    }
}

fn circle_centroid(points: &[Point2<f64>], hull: &[Point2<f64>], s: &ModelSettings) -> Ellipse {
    let unit = Ellipse::circle(mean_and_covariance(points).0, 1.0);
    clamp_axes(scaled_to_cover(unit, hull, false), s.min_semi_axis_m)
}

fn ellipse_paper(points: &[Point2<f64>], s: &ModelSettings) -> Ellipse {
    let (m, (sxx, sxy, syy)) = mean_and_covariance(points);
    clamp_axes(
        Ellipse::from_scatter(m, sxx, sxy, syy, 1.5),
        s.min_semi_axis_m,
    )
}

fn ellipse_cover(points: &[Point2<f64>], hull: &[Point2<f64>], s: &ModelSettings) -> Ellipse {
    let (m, (sxx, sxy, syy)) = mean_and_covariance(points);
    // Clamp first: a collinear cluster has a zero minor axis, which no scale can fix.
    let shape = clamp_axes(
        Ellipse::from_scatter(m, sxx, sxy, syy, 1.0),
        s.min_semi_axis_m,
    );
    clamp_axes(scaled_to_cover(shape, hull, false), s.min_semi_axis_m)
}

fn circle_min(hull: &[Point2<f64>], s: &ModelSettings) -> Ellipse {
    let (c, r) = welzl(hull);
    // Welzl's tolerance lets a vertex sit a hair outside; the cover step puts it back.
    clamp_axes(
        scaled_to_cover(Ellipse::circle(c, r.max(s.min_semi_axis_m)), hull, true),
        s.min_semi_axis_m,
    )
}

fn ellipse_mvee(points: &[Point2<f64>], hull: &[Point2<f64>], s: &ModelSettings) -> Ellipse {
    let cover = |e: Ellipse| clamp_axes(scaled_to_cover(e, hull, true), s.min_semi_axis_m);
    // With the minor axis clamped, the problem solved is "smallest ellipse with b >= min",
    // and for thin clusters its answer is close to the diameter segment given the minimum
    // minor axis, not to the clamped MVEE (which is longer than the segment). Both are
    // enclosing ellipses, and so are the two closed-form ones (which win only by the
    // solver's last digits, on round or symmetric clusters): the smallest of them is our
    // answer. A tie keeps the earlier candidate: on tiny clusters every candidate is the same
    // minimum circle, and the MVEE centre (affine-covariant) comes first.
    let smaller = |best: Ellipse, e: Ellipse| {
        if e.area_m2() < best.area_m2() {
            e
        } else {
            best
        }
    };
    let diameter = diameter_ellipse(hull, s.min_semi_axis_m);
    let solved = minimum_area_ellipse(hull, s.mvee_tolerance, s.mvee_max_iterations)
        .map(|(e, _)| cover(clamp_axes(e, s.min_semi_axis_m)));
    // Lower bounds skip the candidates that cannot win: covering only grows the segment, and
    // no circle holding both ends of the diameter (nor one of the minimum radius) is smaller
    // than the one on it. The margin is far above the rounding of either bound.
    let area_at_least = |bound_m2: f64, best: &Ellipse| bound_m2 * (1.0 - 1e-9) > best.area_m2();
    let mut best = match solved {
        Some(solved) if area_at_least(diameter.area_m2(), &solved) => solved,
        Some(solved) => smaller(solved, cover(diameter)),
        None => cover(diameter),
    };
    let circle_bound_m2 = std::f64::consts::PI * diameter.a_m * diameter.a_m;
    if !area_at_least(circle_bound_m2, &best) {
        best = smaller(best, circle_min(hull, s));
    }
    smaller(best, ellipse_cover(points, hull, s))
}

/// The ellipse on the two farthest hull vertices as major axis, with semi-minor axis
/// `b_m`: the degenerate minimum of a collinear cluster. Quadratic in the hull size, which
/// is small for LiDAR clusters.
fn diameter_ellipse(hull: &[Point2<f64>], b_m: f64) -> Ellipse {
    let mut best = (Point2::origin(), Point2::origin(), -1.0);
    for (i, p) in hull.iter().enumerate() {
        for q in &hull[i..] {
            let d2 = (q - p).norm_squared();
            if d2 > best.2 {
                best = (*p, *q, d2);
            }
        }
    }
    let (p, q, _) = best;
    let d = q - p;
    Ellipse {
        center: nalgebra::center(&p, &q),
        a_m: 0.5 * d.norm(),
        b_m,
        phi_rad: d.y.atan2(d.x),
    }
    .normalized()
}

/// Minimum enclosing circle of `points` (Welzl's algorithm in its iterative form).
///
/// Expected linear time needs a random order; a fixed-seed shuffle keeps the function pure and
/// its result reproducible.
pub fn welzl(points: &[Point2<f64>]) -> (Point2<f64>, f64) {
    let mut pts = points.to_vec();
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15 ^ pts.len() as u64;
    for i in (1..pts.len()).rev() {
        // xorshift64*
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        let r = state.wrapping_mul(0x2545_F491_4F6C_DD1D);
        pts.swap(i, (r % (i as u64 + 1)) as usize);
    }
    let inside = |c: &Point2<f64>, r: f64, p: &Point2<f64>| (p - c).norm() <= r * (1.0 + 1e-12);
    let Some(&first) = pts.first() else {
        return (Point2::origin(), 0.0);
    };
    let (mut c, mut r) = (first, 0.0);
    for i in 1..pts.len() {
        if inside(&c, r, &pts[i]) {
            continue;
        }
        (c, r) = (pts[i], 0.0);
        for j in 0..i {
            if inside(&c, r, &pts[j]) {
                continue;
            }
            c = nalgebra::center(&pts[i], &pts[j]);
            r = 0.5 * (pts[i] - pts[j]).norm();
            for k in 0..j {
                if !inside(&c, r, &pts[k]) {
                    (c, r) = circle_through(&pts[i], &pts[j], &pts[k]);
                }
            }
        }
    }
    (c, r)
}

/// The circle through three points; for (nearly) collinear points, the circle on the
/// farthest pair as diameter, which then contains the third.
fn circle_through(a: &Point2<f64>, b: &Point2<f64>, c: &Point2<f64>) -> (Point2<f64>, f64) {
    let (ab, ac) = (b - a, c - a);
    let d = 2.0 * (ab.x * ac.y - ab.y * ac.x);
    let scale = ab.norm_squared().max(ac.norm_squared());
    if d.abs() > 1e-12 * scale {
        let (ab2, ac2) = (ab.norm_squared(), ac.norm_squared());
        let ux = (ac.y * ab2 - ab.y * ac2) / d;
        let uy = (ab.x * ac2 - ac.x * ab2) / d;
        let center = Point2::new(a.x + ux, a.y + uy);
        let r = [a, b, c]
            .iter()
            .map(|p| (*p - center).norm())
            .fold(0.0, f64::max);
        return (center, r);
    }
    let pairs = [(a, b), (a, c), (b, c)];
    let (p, q) = pairs
        .iter()
        .max_by(|x, y| {
            (x.0 - x.1)
                .norm_squared()
                .total_cmp(&(y.0 - y.1).norm_squared())
        })
        .copied()
        .unwrap_or((a, b));
    (nalgebra::center(p, q), 0.5 * (p - q).norm())
}

#[cfg(test)]
mod tests {
    use super::super::hull::convex_hull;
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    const ENCLOSING: [ModelKind; 4] = [
        ModelKind::CircleCentroid,
        ModelKind::CircleMin,
        ModelKind::EllipseCover,
        ModelKind::EllipseMvee,
    ];

    fn fit(kind: ModelKind, pts: &[Point2<f64>]) -> ObstacleModel {
        fit_model(kind, pts, &convex_hull(pts), &ModelSettings::default())
    }

    fn to_points(raw: Vec<(f64, f64)>) -> Vec<Point2<f64>> {
        raw.into_iter().map(|(x, y)| Point2::new(x, y)).collect()
    }

    fn check_well_formed(m: &ObstacleModel, s: &ModelSettings) {
        let e = &m.ellipse;
        assert!(e.center.x.is_finite() && e.center.y.is_finite(), "{m:?}");
        assert!(e.a_m.is_finite() && e.b_m.is_finite(), "{m:?}");
        assert!(e.a_m >= e.b_m && e.b_m >= s.min_semi_axis_m, "{m:?}");
        assert!(
            e.phi_rad > -PI / 2.0 - 1e-12 && e.phi_rad <= PI / 2.0 + 1e-12,
            "{m:?}"
        );
        assert!((0.0..=1.0).contains(&m.coverage), "{m:?}");
    }

    /// An independent reference for the MVEE: plain Khachiyan (no away steps), run to a tight
    /// gap, then scaled to cover exactly.
    fn reference_mvee_area(pts: &[Point2<f64>]) -> f64 {
        use nalgebra::{Matrix3, Vector3};
        let n = pts.len();
        let z: Vec<Vector3<f64>> = pts.iter().map(|p| Vector3::new(p.x, p.y, 1.0)).collect();
        let mut u = vec![1.0 / n as f64; n];
        for _ in 0..200_000 {
            let mut x = Matrix3::zeros();
            for (zi, &ui) in z.iter().zip(&u) {
                x += zi * zi.transpose() * ui;
            }
            let xi = x.try_inverse().expect("points span the plane");
            let m: Vec<f64> = z.iter().map(|zi| zi.dot(&(xi * zi))).collect();
            let (j, mj) = m
                .iter()
                .copied()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .expect("non-empty");
            if mj <= 3.0 * (1.0 + 1e-9) {
                break;
            }
            let beta = (mj - 3.0) / (3.0 * (mj - 1.0));
            u.iter_mut().for_each(|w| *w *= 1.0 - beta);
            u[j] += beta;
        }
        let c = pts
            .iter()
            .zip(&u)
            .fold(nalgebra::Vector2::zeros(), |acc, (p, &w)| {
                acc + p.coords * w
            });
        let mut q = nalgebra::Matrix2::zeros();
        for (p, &w) in pts.iter().zip(&u) {
            q += p.coords * p.coords.transpose() * w;
        }
        q -= c * c.transpose();
        let a_inv = (q * 2.0).try_inverse().expect("full rank");
        let worst = pts
            .iter()
            .map(|p| {
                let d = p.coords - c;
                d.dot(&(a_inv * d))
            })
            .fold(0.0, f64::max);
        // Area of {d^T A^-1 d <= worst} = pi sqrt(det(A) worst^2).
        PI * ((q * 2.0).determinant() * worst * worst).sqrt()
    }

    fn spanning_area(pts: &[Point2<f64>]) -> f64 {
        let h = convex_hull(pts);
        if h.len() < 3 {
            return 0.0;
        }
        (0..h.len())
            .map(|i| {
                let (a, b) = (h[i], h[(i + 1) % h.len()]);
                a.x * b.y - b.x * a.y
            })
            .sum::<f64>()
            * 0.5
    }

    fn cluster_strategy() -> impl Strategy<Value = Vec<Point2<f64>>> {
        let random = prop::collection::vec((-0.5f64..0.5, -0.5f64..0.5), 1..60).prop_map(to_points);
        // A wall seen from the robot: points along a segment with range noise.
        let wall = (
            1usize..60,
            -PI..PI,
            0.05f64..1.5,
            0.0f64..0.01,
            -3.0f64..3.0,
            -3.0f64..3.0,
        )
            .prop_map(|(n, angle, len, noise, cx, cy)| {
                let (s, c) = angle.sin_cos();
                (0..n)
                    .map(|i| {
                        let t = if n == 1 {
                            0.0
                        } else {
                            i as f64 / (n - 1) as f64 - 0.5
                        } * len;
                        let off = noise * (((i * 7919) % 13) as f64 / 6.0 - 1.0);
                        Point2::new(cx + c * t - s * off, cy + s * t + c * off)
                    })
                    .collect()
            });
        let collinear = (2usize..30, -1.0f64..1.0, -1.0f64..1.0).prop_map(|(n, dx, dy)| {
            (0..n)
                .map(|i| Point2::new(i as f64 * dx, i as f64 * dy))
                .collect()
        });
        let duplicates = (1usize..10, -5.0f64..5.0, -5.0f64..5.0)
            .prop_map(|(n, x, y)| vec![Point2::new(x, y); n]);
        let tiny =
            prop::collection::vec((-1e-4f64..1e-4, -1e-4f64..1e-4), 1..20).prop_map(to_points);
        prop_oneof![random, wall, collinear, duplicates, tiny]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(crate::testing::proptest_cases(400)))]

        #[test]
        fn enclosing_models_hold_every_point(pts in cluster_strategy()) {
            let s = ModelSettings::default();
            for kind in ENCLOSING {
                let m = fit(kind, &pts);
                check_well_formed(&m, &s);
                prop_assert_eq!(m.coverage, 1.0, "{} left points out: {:?}", kind, m);
            }
            let paper = fit(ModelKind::EllipsePaper, &pts);
            check_well_formed(&paper, &s);
        }

        #[test]
        fn mvee_is_the_smallest_enclosing_model(pts in cluster_strategy()) {
            let mvee = fit(ModelKind::EllipseMvee, &pts).ellipse.area_m2();
            for kind in [ModelKind::CircleMin, ModelKind::EllipseCover, ModelKind::CircleCentroid] {
                let other = fit(kind, &pts).ellipse.area_m2();
                prop_assert!(mvee <= other, "{kind}: {other} < mvee {mvee}");
            }
        }

        #[test]
        fn mvee_area_within_one_percent_of_the_true_minimum(
            raw in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 3..40),
            squash in 0.02f64..1.0,
        ) {
            // Squashing makes thin clusters, where plain Khachiyan is slowest.
            let pts: Vec<_> = raw.into_iter().map(|(x, y)| Point2::new(x, y * squash)).collect();
            // Keep away from the axis clamp, which is a different (larger) problem.
            prop_assume!(spanning_area(&pts) > 1e-3);
            let got = fit(ModelKind::EllipseMvee, &pts).ellipse;
            prop_assume!(got.b_m > 2.0 * ModelSettings::default().min_semi_axis_m);
            let best = reference_mvee_area(&pts);
            prop_assert!(got.area_m2() <= best * 1.01, "mvee {} vs reference {}", got.area_m2(), best);
            prop_assert!(got.area_m2() >= best * (1.0 - 1e-4), "below the minimum: {} vs {}", got.area_m2(), best);
        }

        #[test]
        fn models_are_invariant_under_rotation_and_translation(
            pts in cluster_strategy(),
            angle in -PI..PI, tx in -10.0f64..10.0, ty in -10.0f64..10.0,
        ) {
            let (s, c) = angle.sin_cos();
            let moved: Vec<_> = pts
                .iter()
                .map(|p| Point2::new(c * p.x - s * p.y + tx, s * p.x + c * p.y + ty))
                .collect();
            for kind in ModelKind::ALL {
                let (e0, e1) = (fit(kind, &pts).ellipse, fit(kind, &moved).ellipse);
                let scale = e0.a_m.max(1e-3);
                let want = Point2::new(c * e0.center.x - s * e0.center.y + tx, s * e0.center.x + c * e0.center.y + ty);
                // The MVEE stops within a 1e-3 optimality gap, and rounding in another frame
                // takes it down a slightly different path. Near the optimum the area is flat in
                // the shape, so the area agrees tightly while the axes and centre can trade
                // off by more (2e-3 of `a` seen on thin walls): the area gets 2e-3, the shape 1e-2.
                let mvee = kind == ModelKind::EllipseMvee;
                let tol = if mvee { 1e-2 } else { 1e-6 };
                let area_tol = if mvee { 2e-3 } else { 1e-6 };
                let (a0, a1) = (e0.area_m2(), e1.area_m2());
                prop_assert!((a1 - a0).abs() <= area_tol * a0, "{kind} area {e0:?} {e1:?}");
                prop_assert!((e1.center - want).norm() <= tol * scale + 1e-9, "{kind} centre {e0:?} {e1:?}");
                prop_assert!((e1.a_m - e0.a_m).abs() <= tol * scale + 1e-9, "{kind} a {e0:?} {e1:?}");
                prop_assert!((e1.b_m - e0.b_m).abs() <= tol * scale + 1e-9, "{kind} b {e0:?} {e1:?}");
                if e0.a_m > 1.2 * e0.b_m {
                    let turn = super::super::ellipse::wrap_half_turn(e1.phi_rad - e0.phi_rad - angle);
                    prop_assert!(turn.abs() < 1e-3 + tol * 10.0, "{kind} phi {e0:?} {e1:?}");
                }
            }
        }

        #[test]
        fn no_model_panics_or_goes_nan_on_any_finite_input(
            raw in prop::collection::vec((-1e12f64..1e12, -1e12f64..1e12), 0..30),
            exp in -300i32..300,
        ) {
            let k = 10f64.powi(exp / 20);
            let pts: Vec<_> = raw.into_iter().map(|(x, y)| Point2::new(x * k, y * k)).collect();
            for kind in ModelKind::ALL {
                let m = fit(kind, &pts);
                prop_assert!(m.ellipse.center.x.is_finite() && m.ellipse.a_m.is_finite() && m.ellipse.b_m > 0.0, "{m:?}");
            }
        }

        #[test]
        fn welzl_is_the_minimum_over_all_pair_and_triple_circles(
            raw in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 2..12)
        ) {
            let pts = to_points(raw);
            let (_, r) = welzl(&pts);
            let encloses = |c: Point2<f64>, r: f64| pts.iter().all(|p| (p - c).norm() <= r * (1.0 + 1e-9) + 1e-12);
            let mut best = f64::INFINITY;
            for i in 0..pts.len() {
                for j in i + 1..pts.len() {
                    let c = nalgebra::center(&pts[i], &pts[j]);
                    let rr = 0.5 * (pts[i] - pts[j]).norm();
                    if encloses(c, rr) { best = best.min(rr); }
                    for k in j + 1..pts.len() {
                        let (c, rr) = circle_through(&pts[i], &pts[j], &pts[k]);
                        if encloses(c, rr) { best = best.min(rr); }
                    }
                }
            }
            prop_assert!((r - best).abs() <= 1e-9 * best.max(1.0), "welzl {r} vs brute force {best}");
        }
    }

    #[test]
    fn mvee_matches_closed_forms_for_triangles_and_rectangles() {
        // Triangle: the Steiner circumellipse, area 4 pi / (3 sqrt 3) times the triangle's.
        let tri = to_points(vec![(0.0, 0.0), (0.3, 0.02), (0.1, 0.12)]);
        let tri_area = 0.5 * (0.3 * 0.12 - 0.02 * 0.1);
        let want = 4.0 * PI / (3.0 * 3f64.sqrt()) * tri_area;
        let got = fit(ModelKind::EllipseMvee, &tri).ellipse.area_m2();
        assert!((got / want - 1.0).abs() < 0.01, "{got} vs {want}");
        // Rectangle w x h: semi-axes w/sqrt2, h/sqrt2, area pi w h / 2, turned with it.
        let (w, h, yaw) = (0.4f64, 0.1f64, 0.7f64);
        let (s, c) = yaw.sin_cos();
        let rect: Vec<_> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .iter()
            .map(|&(x, y): &(f64, f64)| {
                let (x, y) = (0.5 * w * x, 0.5 * h * y);
                Point2::new(c * x - s * y, s * x + c * y)
            })
            .collect();
        let e = fit(ModelKind::EllipseMvee, &rect).ellipse;
        assert!(
            (e.area_m2() / (PI * w * h / 2.0) - 1.0).abs() < 0.01,
            "{e:?}"
        );
        assert!((e.phi_rad - yaw).abs() < 1e-2, "{e:?}");
    }

    #[test]
    fn paper_ellipse_of_a_wall_is_eq7_and_leaves_the_ends_out() {
        // DESIGN's note: points evenly along a wall of length L give a = 0.354 L.
        let n = 1001;
        let wall: Vec<_> = (0..n)
            .map(|i| Point2::new(i as f64 / (n - 1) as f64 - 0.5, 0.0))
            .collect();
        let m = fit(ModelKind::EllipsePaper, &wall);
        assert!((m.ellipse.a_m - 0.354).abs() < 1e-3, "{m:?}");
        assert_eq!(m.ellipse.b_m, ModelSettings::default().min_semi_axis_m);
        assert!((m.coverage - 0.708).abs() < 0.01, "{m:?}");
    }

    #[test]
    fn degenerate_clusters_get_the_minimum_semi_axis() {
        let s = ModelSettings::default();
        let one = [Point2::new(1.0, 2.0)];
        for kind in ModelKind::ALL {
            let m = fit(kind, &one);
            assert_eq!(
                (m.ellipse.a_m, m.ellipse.b_m),
                (s.min_semi_axis_m, s.min_semi_axis_m),
                "{kind}"
            );
            assert_eq!(m.ellipse.center, one[0]);
        }
        let two = [Point2::new(0.0, 0.0), Point2::new(0.3, 0.4)];
        let m = fit(ModelKind::EllipseMvee, &two);
        assert!(
            (m.ellipse.a_m - 0.25).abs() < 1e-9 && m.ellipse.b_m == s.min_semi_axis_m,
            "{m:?}"
        );
        assert!((m.ellipse.phi_rad - 0.4f64.atan2(0.3)).abs() < 1e-12);
        let empty = fit(ModelKind::EllipseMvee, &[]);
        assert_eq!(empty.coverage, 1.0);
    }

    #[test]
    fn model_names_round_trip() {
        for kind in ModelKind::ALL {
            assert_eq!(kind.name().parse::<ModelKind>(), Ok(kind));
        }
        assert!("ellipse".parse::<ModelKind>().is_err());
    }
}
