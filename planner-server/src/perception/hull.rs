//! Convex hull by Andrew's monotone chain.

use nalgebra::Point2;

/// Twice the signed area of triangle (o, a, b): positive when o -> a -> b turns left.
#[inline]
pub fn cross(o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

/// The hull's vertices in counter-clockwise order, starting from the lowest-x (then lowest-y)
/// point, without repeated or collinear vertices.
///
/// Degenerate inputs give degenerate hulls rather than errors: no points gives none, identical
/// points give one vertex, collinear points give the two extreme points. Non-finite points are
/// ignored.
pub fn convex_hull(points: &[Point2<f64>]) -> Vec<Point2<f64>> {
    let mut sorted: Vec<Point2<f64>> = points
        .iter()
        .copied()
        .filter(|p| p.x.is_finite() && p.y.is_finite())
        .collect();
    // A stable sort: LiDAR clusters arrive in beam order, which is a few monotone runs in x,
    // and the stable sort merges runs in linear time.
    sorted.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    sorted.dedup();
    if sorted.len() < 3 {
        return sorted;
    }
    let mut hull: Vec<Point2<f64>> = Vec::with_capacity(2 * sorted.len());
    // Lower chain left to right, then upper chain right to left; `<= 0` drops collinear points.
    let chain = |hull: &mut Vec<Point2<f64>>, p: &Point2<f64>, floor: usize| {
        while hull.len() >= floor + 2
            && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0
        {
            hull.pop();
        }
        hull.push(*p);
    };
    for p in &sorted {
        chain(&mut hull, p, 0);
    }
    // The last point of each chain is the first of the other.
    hull.pop();
    let floor = hull.len();
    for p in sorted.iter().rev() {
        chain(&mut hull, p, floor);
    }
    hull.pop();
    if hull.len() < 3 {
        // All points were collinear: the chains collapsed onto the two extremes.
        hull.truncate(2);
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn square_with_interior_and_edge_points() {
        let pts: Vec<_> = [
            (0.0, 0.0),
            (1.0, 0.0),
            (1.0, 1.0),
            (0.0, 1.0),
            (0.5, 0.5),
            (0.5, 0.0),
            (1.0, 0.5),
        ]
        .iter()
        .map(|&(x, y)| Point2::new(x, y))
        .collect();
        let hull = convex_hull(&pts);
        assert_eq!(
            hull,
            vec![
                Point2::new(0.0, 0.0),
                Point2::new(1.0, 0.0),
                Point2::new(1.0, 1.0),
                Point2::new(0.0, 1.0)
            ]
        );
    }

    #[test]
    fn degenerate_inputs() {
        assert!(convex_hull(&[]).is_empty());
        let p = Point2::new(1.0, 2.0);
        assert_eq!(convex_hull(&[p, p, p]), vec![p]);
        let line: Vec<_> = (0..5)
            .map(|i| Point2::new(i as f64, 2.0 * i as f64))
            .collect();
        assert_eq!(convex_hull(&line), vec![line[0], line[4]]);
    }

    proptest! {
        #[test]
        fn hull_is_convex_ccw_and_contains_every_point(
            raw in prop::collection::vec((-10.0f64..10.0, -10.0f64..10.0), 3..80)
        ) {
            let pts: Vec<_> = raw.into_iter().map(|(x, y)| Point2::new(x, y)).collect();
            let hull = convex_hull(&pts);
            let h = hull.len();
            prop_assume!(h >= 3);
            for i in 0..h {
                let (a, b, c) = (&hull[i], &hull[(i + 1) % h], &hull[(i + 2) % h]);
                prop_assert!(cross(a, b, c) > 0.0, "not strictly convex at {}", i);
                for p in &pts {
                    // Every point on the inner side of every edge, up to rounding.
                    prop_assert!(cross(a, b, p) >= -1e-9);
                }
            }
        }
    }
}
