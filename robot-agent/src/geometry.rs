//! The true geometry of a simulated world: shapes, ray casts and distances.

/// A point or vector in the world frame, in metres.
pub type Vec2 = [f64; 2];

/// One solid body.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    Circle {
        center: Vec2,
        radius_m: f64,
    },
    /// A simple polygon, vertices in order (either orientation).
    Polygon {
        vertices: Vec<Vec2>,
    },
}

fn sub(a: Vec2, b: Vec2) -> Vec2 {
    [a[0] - b[0], a[1] - b[1]]
}
fn dot(a: Vec2, b: Vec2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}
fn cross(a: Vec2, b: Vec2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

impl Shape {
    /// The distance along the ray `origin + t * dir` (`dir` a unit vector) to the first point
    /// of the boundary with `t > 0`, if any.
    pub fn ray_hit_m(&self, origin: Vec2, dir: Vec2) -> Option<f64> {
        match self {
            Shape::Circle { center, radius_m } => {
                let oc = sub(origin, *center);
                let b = dot(oc, dir);
                let c = dot(oc, oc) - radius_m * radius_m;
                let disc = b * b - c;
                if disc < 0.0 {
                    return None;
                }
                let s = disc.sqrt();
                [-b - s, -b + s].into_iter().find(|&t| t > 0.0)
            }
            Shape::Polygon { vertices } => {
                let n = vertices.len();
                let mut best: Option<f64> = None;
                for i in 0..n {
                    let (a, b) = (vertices[i], vertices[(i + 1) % n]);
                    let e = sub(b, a);
                    let denom = cross(dir, e);
                    if denom.abs() < 1e-15 {
                        continue; // parallel: a grazing ray sees the neighbouring edges
                    }
                    let ao = sub(a, origin);
                    let t = cross(ao, e) / denom;
                    let s = cross(ao, dir) / denom;
                    if t > 0.0 && (0.0..=1.0).contains(&s) && best.is_none_or(|bt| t < bt) {
                        best = Some(t);
                    }
                }
                best
            }
        }
    }

    /// Distance from `p` to the shape: 0 inside, else the distance to the boundary.
    pub fn distance_m(&self, p: Vec2) -> f64 {
        match self {
            Shape::Circle { center, radius_m } => {
                let d = sub(p, *center);
                (dot(d, d).sqrt() - radius_m).max(0.0)
            }
            Shape::Polygon { vertices } => {
                if self.contains(p) {
                    return 0.0;
                }
                let n = vertices.len();
                (0..n)
                    .map(|i| segment_distance_m(p, vertices[i], vertices[(i + 1) % n]))
                    .fold(f64::INFINITY, f64::min)
            }
        }
    }

    /// Whether `p` is inside (even-odd rule for polygons; boundary counts as inside for circles).
    pub fn contains(&self, p: Vec2) -> bool {
        match self {
            Shape::Circle { center, radius_m } => {
                let d = sub(p, *center);
                dot(d, d) <= radius_m * radius_m
            }
            Shape::Polygon { vertices } => {
                let n = vertices.len();
                let mut inside = false;
                for i in 0..n {
                    let (a, b) = (vertices[i], vertices[(i + 1) % n]);
                    if (a[1] > p[1]) != (b[1] > p[1]) {
                        let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                        if p[0] < x {
                            inside = !inside;
                        }
                    }
                }
                inside
            }
        }
    }
}

/// Distance from `p` to the segment `a`-`b`.
pub fn segment_distance_m(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let ab = sub(b, a);
    let len2 = dot(ab, ab);
    let t = if len2 > 0.0 {
        (dot(sub(p, a), ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + t * ab[0], a[1] + t * ab[1]];
    let d = sub(p, q);
    dot(d, d).sqrt()
}

/// The corners of a `size` rectangle centred at `center` and turned by `yaw_rad`,
/// counter-clockwise.
pub fn rect_vertices(center: Vec2, size: Vec2, yaw_rad: f64) -> Vec<Vec2> {
    let (s, c) = yaw_rad.sin_cos();
    let (hx, hy) = (0.5 * size[0], 0.5 * size[1]);
    [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
        .iter()
        .map(|&(x, y)| [center[0] + c * x - s * y, center[1] + s * x + c * y])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_hits_square_and_circle_at_the_near_side() {
        let sq = Shape::Polygon {
            vertices: rect_vertices([2.0, 0.0], [1.0, 1.0], 0.0),
        };
        let t = sq.ray_hit_m([0.0, 0.0], [1.0, 0.0]).expect("hit");
        assert!((t - 1.5).abs() < 1e-12);
        assert!(sq.ray_hit_m([0.0, 0.0], [-1.0, 0.0]).is_none());
        let c = Shape::Circle {
            center: [0.0, 3.0],
            radius_m: 0.5,
        };
        let t = c.ray_hit_m([0.0, 0.0], [0.0, 1.0]).expect("hit");
        assert!((t - 2.5).abs() < 1e-12);
        // From inside, the ray meets the far side.
        let t = c.ray_hit_m([0.0, 3.0], [1.0, 0.0]).expect("hit");
        assert!((t - 0.5).abs() < 1e-12);
    }

    #[test]
    fn distances_and_containment() {
        let sq = Shape::Polygon {
            vertices: rect_vertices([0.0, 0.0], [2.0, 2.0], 0.3),
        };
        assert!(sq.contains([0.1, 0.1]));
        assert_eq!(sq.distance_m([0.1, 0.1]), 0.0);
        let axis = Shape::Polygon {
            vertices: rect_vertices([0.0, 0.0], [2.0, 2.0], 0.0),
        };
        assert!((axis.distance_m([3.0, 0.0]) - 2.0).abs() < 1e-12);
        assert!((axis.distance_m([2.0, 2.0]) - 2f64.sqrt()).abs() < 1e-12);
    }
}
