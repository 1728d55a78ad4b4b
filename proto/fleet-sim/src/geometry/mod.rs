//! The true geometry of a simulated world: shapes, robot footprints, ray casts and distances.

use proto::choice::Choice;
use proto::{burger, waffle, Pose2};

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

/// What an obstacle's surface does to a LiDAR beam. World files: `material = "matte"` (the
/// default), `"dark"` or `"glass"` on an `[[obstacles]]` item. Contact and clearance do not
/// look at it: glass is as solid to a robot as any wall.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Material {
    /// Returns every beam within the LiDAR's window (everything before materials existed).
    #[default]
    Matte,
    /// A black surface of about 10% reflectance: returns a beam only within the LiDAR's
    /// dark range ([`crate::world::LidarSettings::dark_range_max`]); a beam that meets it
    /// farther off is absorbed and holds the model's "no return".
    Dark,
    /// Clear glass: the beam passes through it and returns from whatever lies behind, or
    /// from nothing.
    Glass,
}

impl Choice for Material {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (
            Self::Matte,
            "matte",
            "returns every beam within the LiDAR's window",
        ),
        (
            Self::Dark,
            "dark",
            "a black surface (~10% reflectance): returns only within the LiDAR's dark range",
        ),
        (
            Self::Glass,
            "glass",
            "the beam passes through; still solid to the robot",
        ),
    ];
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
fn norm(a: Vec2) -> f64 {
    a[0].hypot(a[1])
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
            Shape::Polygon { vertices } => polygon_contains(vertices, p),
        }
    }

    /// A circle holding the whole shape, `(center, radius_m)`: the shape's own circle, or for a
    /// polygon the circle about its bounding box's centre through its farthest vertex.
    pub fn bounding_circle(&self) -> (Vec2, f64) {
        match self {
            Shape::Circle { center, radius_m } => (*center, *radius_m),
            Shape::Polygon { vertices } => {
                let mut low = [f64::INFINITY; 2];
                let mut high = [f64::NEG_INFINITY; 2];
                for v in vertices {
                    for k in 0..2 {
                        low[k] = low[k].min(v[k]);
                        high[k] = high[k].max(v[k]);
                    }
                }
                let center = [0.5 * (low[0] + high[0]), 0.5 * (low[1] + high[1])];
                let radius_m = vertices
                    .iter()
                    .map(|&v| norm(sub(v, center)))
                    .fold(0.0, f64::max);
                (center, radius_m)
            }
        }
    }
}

/// Even-odd point-in-polygon test.
fn polygon_contains(vertices: &[Vec2], p: Vec2) -> bool {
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

/// The distance between two shapes: the smallest distance from a point of one to a point of
/// the other, so 0 when they touch, overlap or one holds the other.
pub fn shape_distance_m(a: &Shape, b: &Shape) -> f64 {
    shape_distance_capped_m(a, b, f64::INFINITY)
}

/// `min(shape_distance_m(a, b), cap_m)`. The bounding circles give a lower bound on the
/// distance; when it already reaches `cap_m` the exact distance is not computed. To find the
/// nearest of many shapes, pass the best distance found so far as `cap_m`.
///
/// Polygons may be non-convex (simple, either orientation): their distance is the smallest
/// segment-to-segment distance over all edge pairs, or 0 when a vertex of one lies inside the
/// other (containment). Allocates nothing.
pub fn shape_distance_capped_m(a: &Shape, b: &Shape, cap_m: f64) -> f64 {
    let (center_a, radius_a_m) = a.bounding_circle();
    let (center_b, radius_b_m) = b.bounding_circle();
    let lower_bound_m = norm(sub(center_a, center_b)) - radius_a_m - radius_b_m;
    if lower_bound_m >= cap_m {
        return cap_m;
    }
    let distance_m = match (a, b) {
        // For two circles the bound is the distance.
        (Shape::Circle { .. }, Shape::Circle { .. }) => lower_bound_m.max(0.0),
        (polygon @ Shape::Polygon { .. }, Shape::Circle { center, radius_m })
        | (Shape::Circle { center, radius_m }, polygon @ Shape::Polygon { .. }) => {
            (polygon.distance_m(*center) - radius_m).max(0.0)
        }
        (Shape::Polygon { vertices: va }, Shape::Polygon { vertices: vb }) => {
            // Disjoint bounding circles rule out containment.
            polygon_distance_m(va, vb, lower_bound_m <= 0.0)
        }
    };
    distance_m.min(cap_m)
}

fn polygon_distance_m(a: &[Vec2], b: &[Vec2], may_contain: bool) -> f64 {
    let (Some(&first_a), Some(&first_b)) = (a.first(), b.first()) else {
        return f64::INFINITY;
    };
    // With no boundary crossing, one simple polygon holds the other exactly when one vertex
    // of it does; with a crossing the edge pairs below give 0 anyway.
    if may_contain && (polygon_contains(b, first_a) || polygon_contains(a, first_b)) {
        return 0.0;
    }
    let mut best_m = f64::INFINITY;
    for i in 0..a.len() {
        let (a0, a1) = (a[i], a[(i + 1) % a.len()]);
        for j in 0..b.len() {
            let (b0, b1) = (b[j], b[(j + 1) % b.len()]);
            best_m = best_m.min(segment_segment_distance_m(a0, a1, b0, b1));
            if best_m <= 0.0 {
                return 0.0;
            }
        }
    }
    best_m
}

/// Distance between the segments `a0`-`a1` and `b0`-`b1`: 0 when they cross or touch.
pub fn segment_segment_distance_m(a0: Vec2, a1: Vec2, b0: Vec2, b1: Vec2) -> f64 {
    let (da, db) = (sub(a1, a0), sub(b1, b0));
    let opposite = |u: f64, w: f64| (u > 0.0 && w < 0.0) || (u < 0.0 && w > 0.0);
    // A proper crossing: each segment's ends strictly on both sides of the other's line.
    // Every other contact (an end on the other segment, collinear overlap) puts an end at
    // distance 0 from the other segment, which the point distances below find.
    if opposite(cross(da, sub(b0, a0)), cross(da, sub(b1, a0)))
        && opposite(cross(db, sub(a0, b0)), cross(db, sub(a1, b0)))
    {
        return 0.0;
    }
    segment_distance_m(a0, b0, b1)
        .min(segment_distance_m(a1, b0, b1))
        .min(segment_distance_m(b0, a0, a1))
        .min(segment_distance_m(b1, a0, a1))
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

/// Where the Waffle and Waffle Pi carry their LiDAR (`base_scan`) in the base frame: 6.4 cm
/// behind the wheel axis (`scan_joint` at x = -0.064 in `turtlebot3_waffle.urdf` and
/// `turtlebot3_waffle_pi.urdf`, ROBOTIS-GIT/turtlebot3). The Burger's is
/// [`proto::burger::ROBOT_FROM_SENSOR`].
pub const WAFFLE_ROBOT_FROM_SENSOR: Pose2 = waffle::ROBOT_FROM_SENSOR;

/// Heights above the floor, metres, from the collision geometry of ROBOTIS-GIT/turtlebot3's
/// `turtlebot3_description/urdf/turtlebot3_{burger,waffle,waffle_pi}.urdf` (main, ROS 2):
/// `base_link` sits 0.010 above `base_footprint` (the floor) in all three.
pub mod heights {
    /// The Burger's scan plane: `scan_joint` 0.172 above `base_link`.
    pub const BURGER_SCAN_PLANE_M: f64 = 0.010 + 0.172;
    /// The top of the Burger's body: `base_link`'s collision box, 0.143 high, centred 0.070
    /// above `base_link`. The wheels (radius 0.033, axles 0.023 above `base_link`) and the
    /// caster are lower still.
    pub const BURGER_BODY_TOP_M: f64 = 0.010 + 0.070 + 0.5 * 0.143;
    /// The Waffle's and Waffle Pi's scan plane: `scan_joint` 0.122 above `base_link`.
    pub const WAFFLE_SCAN_PLANE_M: f64 = 0.010 + 0.122;
    /// The top of their body: the collision box, 0.094 high, centred 0.047 above `base_link`.
    pub const WAFFLE_BODY_TOP_M: f64 = 0.010 + 0.047 + 0.5 * 0.094;
    /// The top of the Waffle's R200 camera: `camera_joint` 0.094 above `base_link`, its
    /// collision box (0.020 high) centred 0.007 above that.
    pub const WAFFLE_CAMERA_TOP_M: f64 = 0.010 + 0.094 + 0.007 + 0.5 * 0.020;
    /// The top of the Waffle Pi's camera: `camera_joint` 0.084 above `base_link`, its
    /// collision box (0.027 high) centred 0.013 above that.
    pub const WAFFLE_PI_CAMERA_TOP_M: f64 = 0.010 + 0.084 + 0.013 + 0.5 * 0.027;
}

/// The outline of every robot's body, in its own frame, and where it lies at a pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Footprint {
    /// The TurtleBot3 Burger's outline, [`proto::burger::OUTLINE_IN_ROBOT`]: body box behind the
    /// wheel axis plus the wheels.
    Burger,
    /// The TurtleBot3 Waffle's outline, [`proto::waffle::OUTLINE_IN_ROBOT`]: body box behind
    /// the wheel axis, the wheels, the R200 camera on the front.
    Waffle,
    /// The TurtleBot3 Waffle Pi's outline, [`proto::waffle::PI_OUTLINE_IN_ROBOT`]: the Waffle's
    /// body and wheels with the Raspberry Pi camera on the front.
    WafflePi,
    /// A disc about the wheel axis (the simpler model, kept for comparison).
    Disc { radius_m: f64 },
}

impl Footprint {
    /// The name a world file gives this footprint.
    pub fn name(&self) -> &'static str {
        match self {
            Footprint::Burger => "burger",
            Footprint::Waffle => "waffle",
            Footprint::WafflePi => "waffle-pi",
            Footprint::Disc { .. } => "disc",
        }
    }

    /// The body's outline in the robot frame (x forward from the wheel axis, y left), m; `None`
    /// for the disc.
    pub fn outline_in_robot(&self) -> Option<&'static [[f64; 2]]> {
        match self {
            Footprint::Burger => Some(&burger::OUTLINE_IN_ROBOT),
            Footprint::Waffle => Some(&waffle::OUTLINE_IN_ROBOT),
            Footprint::WafflePi => Some(&waffle::PI_OUTLINE_IN_ROBOT),
            Footprint::Disc { .. } => None,
        }
    }

    /// The body, in the world frame, of a robot whose wheel axis is at `world_from_robot`.
    pub fn body_at(&self, world_from_robot: &Pose2) -> Shape {
        match *self {
            Footprint::Burger | Footprint::Waffle | Footprint::WafflePi => Shape::Polygon {
                vertices: self
                    .outline_in_robot()
                    .unwrap_or(&[])
                    .iter()
                    .map(|&[x_m, y_m]| {
                        let (x, y) = world_from_robot.transform_point(x_m, y_m);
                        [x, y]
                    })
                    .collect(),
            },
            Footprint::Disc { radius_m } => Shape::Circle {
                center: [world_from_robot.x_m, world_from_robot.y_m],
                radius_m,
            },
        }
    }

    /// Where this robot carries its LiDAR (`base_scan`) in its base frame: the Burger's
    /// [`proto::burger::ROBOT_FROM_SENSOR`], the Waffles' [`WAFFLE_ROBOT_FROM_SENSOR`]; the
    /// disc, a generic robot, the Burger's.
    pub fn robot_from_sensor(&self) -> Pose2 {
        match self {
            Footprint::Waffle | Footprint::WafflePi => WAFFLE_ROBOT_FROM_SENSOR,
            Footprint::Burger | Footprint::Disc { .. } => burger::ROBOT_FROM_SENSOR,
        }
    }

    /// What another robot's LiDAR sees of a robot whose wheel axis is at `world_from_robot`,
    /// in the world frame: the section its scan plane cuts from the robot, when every robot
    /// of the world is of this footprint (so the plane is at the observer's own LiDAR
    /// height). `housing_radius_m` is the radius of the LiDAR's head
    /// ([`crate::world::LidarSettings::housing_radius`]).
    ///
    /// - **Burger**: the scan plane is 0.182 m above the floor
    ///   ([`heights::BURGER_SCAN_PLANE_M`]), 3 cm above the top of the body
    ///   ([`heights::BURGER_BODY_TOP_M`], 0.1515 m): it cuts only the other Burger's LiDAR
    ///   head, a circle of `housing_radius_m` about its `base_scan`.
    /// - **Waffle, Waffle Pi**: the plane is 0.132 m up ([`heights::WAFFLE_SCAN_PLANE_M`]),
    ///   above the body (0.104 m) and 11 mm above either camera (0.121 m and 0.1205 m): again
    ///   only the LiDAR head, about the Waffle's `base_scan` 6.4 cm behind the axis.
    /// - **Disc** (a generic robot): the whole disc, as [`Self::body_at`].
    ///
    /// Contact and clearance stay with [`Self::body_at`], the whole outline.
    pub fn scan_section_at(&self, world_from_robot: &Pose2, housing_radius_m: f64) -> Shape {
        match self {
            Footprint::Burger | Footprint::Waffle | Footprint::WafflePi => {
                let world_from_sensor = world_from_robot.compose(&self.robot_from_sensor());
                Shape::Circle {
                    center: [world_from_sensor.x_m, world_from_sensor.y_m],
                    radius_m: housing_radius_m,
                }
            }
            Footprint::Disc { .. } => self.body_at(world_from_robot),
        }
    }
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
mod tests;
