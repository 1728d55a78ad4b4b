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
    let mut scratch = Vec::new();
    two_chains(&sorted, &mut scratch).to_vec()
}

/// The hull of points that a sensor at `viewpoint` saw in order of increasing bearing (counter-
/// clockwise), all within less than half a turn, as [`convex_hull`] would give it; `None` when
/// the points are not such a fan, for the caller to fall back on [`convex_hull`].
///
/// A LiDAR cluster is such a fan, already in order, so the sort, which is most of the cost of
/// [`convex_hull`] on a scan, is not needed. Why the sort can go: a projective map that sends
/// the viewpoint to infinity (and a line through it that misses the points to the line at
/// infinity) turns rays from the viewpoint into parallel lines and bearing order into
/// x-order, and keeps lines, convexity and the sign of every orientation test on the points'
/// side. The monotone chain's two passes over the fan in bearing order therefore make the
/// same tests on the same triples as over the image in x-order, and give its hull.
///
/// Only the start vertex differs from the sorted chain; it is rotated to the lowest-x (then
/// lowest-y) vertex so that both functions agree. Near-collinear runs (a flat wall) may keep
/// or drop a vertex differently, as any two orders of the same rounding would.
pub fn convex_hull_of_fan(
    fan: &[Point2<f64>],
    viewpoint: &Point2<f64>,
) -> Option<Vec<Point2<f64>>> {
    HullWorkspace::default().of_fan(fan, viewpoint)
}

/// The buffers of the hull passes, kept by a caller that takes one hull after another.
#[derive(Debug, Default)]
pub struct HullWorkspace {
    scratch: Vec<Point2<f64>>,
}

impl HullWorkspace {
    /// [`convex_hull_of_fan`] with this workspace's buffers; the hull comes out sized to fit.
    pub fn of_fan(
        &mut self,
        fan: &[Point2<f64>],
        viewpoint: &Point2<f64>,
    ) -> Option<Vec<Point2<f64>>> {
        let (first, rest) = fan.split_first()?;
        // Strictly increasing bearing within the open half-plane left of the first ray: then
        // no two points share a ray, so there are no duplicates, and the span is under half a
        // turn.
        let mut previous = first;
        for p in rest {
            if !(cross(viewpoint, previous, p) > 0.0 && cross(viewpoint, first, p) > 0.0) {
                return None;
            }
            previous = p;
        }
        let hull = two_chains(fan, &mut self.scratch);
        let lowest = (0..hull.len()).min_by(|&i, &j| {
            let (a, b) = (&hull[i], &hull[j]);
            a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y))
        })?;
        let mut rotated = Vec::with_capacity(hull.len());
        rotated.extend_from_slice(&hull[lowest..]);
        rotated.extend_from_slice(&hull[..lowest]);
        Some(rotated)
    }
}

/// Andrew's two passes over distinct finite points in x-order (or a fan in bearing order):
/// the counter-clockwise hull, without repeated or collinear vertices, as a slice of
/// `scratch`.
///
/// The first and last points are hull vertices, and the chord between them splits the rest:
/// only points right of it can be on the lower chain, only points left of it on the upper
/// one. Each pass takes only its side's points, which halves the stack work (the costly,
/// unpredictable part) at the price of one orientation test per point.
fn two_chains<'a>(ordered: &[Point2<f64>], scratch: &'a mut Vec<Point2<f64>>) -> &'a [Point2<f64>] {
    let n = ordered.len();
    if n < 3 {
        scratch.clear();
        scratch.extend_from_slice(ordered);
        return scratch;
    }
    let (first, last) = (&ordered[0], &ordered[n - 1]);
    let interior = &ordered[1..n - 1];
    // The two sides, then the stack, which never holds more than all points and `first` again.
    // Every slot is written before it is read, so the buffer only ever grows.
    let m = interior.len();
    if scratch.len() < 3 * m + 3 {
        scratch.resize(3 * m + 3, Point2::origin());
    }
    let (right, rest) = scratch.split_at_mut(m);
    let (left, stack) = rest.split_at_mut(m);
    // Split without branches: which side a noisy wall's point falls on is a coin toss.
    let (mut n_right, mut n_left) = (0, 0);
    for p in interior {
        let side = cross(first, last, p);
        right[n_right] = *p;
        left[n_left] = *p;
        n_right += usize::from(side < 0.0);
        n_left += usize::from(side > 0.0);
    }
    // Lower chain forwards, then upper chain backwards; `<= 0` drops collinear points. The
    // stack's height stays in a local rather than in a `Vec`'s length behind a reference.
    let mut height = 0;
    let mut chain = |p: &Point2<f64>, floor: usize| {
        while height >= floor + 2 && cross(&stack[height - 2], &stack[height - 1], p) <= 0.0 {
            height -= 1;
        }
        stack[height] = *p;
        height += 1;
        height
    };
    chain(first, 0);
    for p in &right[..n_right] {
        chain(p, 0);
    }
    // The last point of each chain is the first of the other.
    let floor = chain(last, 0) - 1;
    for p in left[..n_left].iter().rev() {
        chain(p, floor);
    }
    let closed = chain(first, floor);
    // All points collinear: the chains collapsed onto the two extremes (and `first` again).
    let vertices = if closed <= 3 { 2 } else { closed - 1 };
    &stack[..vertices]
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

    /// Points on random rays from `viewpoint`, in bearing order within `span_rad`.
    fn fan(
        viewpoint: Point2<f64>,
        start_rad: f64,
        span_rad: f64,
        raw: &[(f64, f64)],
    ) -> Vec<Point2<f64>> {
        let mut rays: Vec<(f64, f64)> = raw.to_vec();
        rays.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Rays closer than 1e-6 of the span could tie in the strict bearing test.
        rays.dedup_by(|a, b| a.0 - b.0 < 1e-6);
        rays.iter()
            .map(|&(t, r)| {
                let bearing = start_rad + t * span_rad;
                Point2::new(
                    viewpoint.x + r * bearing.cos(),
                    viewpoint.y + r * bearing.sin(),
                )
            })
            .collect()
    }

    #[test]
    fn fan_refuses_what_is_not_a_fan() {
        let o = Point2::origin();
        let pts = fan(o, 0.3, 1.0, &[(0.0, 1.0), (0.5, 2.0), (1.0, 1.5)]);
        assert!(convex_hull_of_fan(&pts, &o).is_some());
        let mut reversed = pts.clone();
        reversed.reverse();
        assert!(
            convex_hull_of_fan(&reversed, &o).is_none(),
            "clockwise order"
        );
        let wide = fan(o, 0.0, 3.3, &[(0.0, 1.0), (0.5, 2.0), (1.0, 1.5)]);
        assert!(
            convex_hull_of_fan(&wide, &o).is_none(),
            "more than half a turn"
        );
        let same_ray = [
            Point2::new(1.0, 1.0),
            Point2::new(2.0, 2.0),
            Point2::new(0.0, 3.0),
        ];
        assert!(
            convex_hull_of_fan(&same_ray, &o).is_none(),
            "two points on one ray"
        );
        assert!(convex_hull_of_fan(&[], &o).is_none());
    }

    proptest! {
        #[test]
        fn fan_hull_equals_sorted_hull(
            ox in -5.0f64..5.0, oy in -5.0f64..5.0,
            start_rad in -3.2f64..3.2, span_rad in 0.01f64..3.1,
            raw in prop::collection::vec((0.0f64..1.0, 0.12f64..8.0), 1..120)
        ) {
            let o = Point2::new(ox, oy);
            let pts = fan(o, start_rad, span_rad, &raw);
            let hull = convex_hull_of_fan(&pts, &o);
            prop_assert_eq!(hull, Some(convex_hull(&pts)));
        }
    }
}
