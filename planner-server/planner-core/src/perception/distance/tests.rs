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
            let it = first_quadrant(q.x.abs() / e.a_m, q.y.abs() / e.a_m, e.b_m / e.a_m).iterations;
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
