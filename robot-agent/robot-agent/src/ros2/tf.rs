//! The robot's tf tree, as far as the fleet needs it: where the odometry frame sits in the
//! map (`map_frame` -> `odom_frame` on `/tf`, as AMCL and slam_toolbox publish it), and where
//! the LiDAR sits on the robot (`base_frame` to the scan's frame through `/tf_static`, as
//! robot_state_publisher publishes the URDF's fixed joints).
//!
//! A transform in a `TFMessage` is the child frame's pose in its parent (`parent_from_child`).
//! The static ones are kept by child frame, a tree as tf2 keeps it, and chained on demand
//! with the full 3D rotation, so that a tilted link on the way still puts the LiDAR where it
//! is; the result is then taken down to the plane (x, y, yaw), as the planner's mount is.
//!
//! Pure: no Zenoh, no clock.

use super::convert::{self, PoseRefusal};
use super::msgs::{Quaternion, Vector3};
use super::viz::{TfMessage, TransformStamped};
use proto::{wrap_angle, Pose2};
use std::collections::HashMap;

/// Chains longer than this are taken for a loop in a broken tree.
const MAX_CHAIN: usize = 64;

/// A frame name as tf2 compares them: without a leading `/` (ROS 1's habit).
pub fn frame_name(name: &str) -> &str {
    name.trim_start_matches('/')
}

/// A rigid transform: `p -> rotation * p + translation`, the rotation a unit quaternion.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Rigid {
    translation: [f64; 3],
    /// `(w, x, y, z)`.
    rotation: [f64; 4],
}

impl Rigid {
    const IDENTITY: Rigid = Rigid {
        translation: [0.0; 3],
        rotation: [1.0, 0.0, 0.0, 0.0],
    };

    /// A transform of a message, checked: finite, and a rotation (normalised).
    fn of(t: &TransformStamped) -> Result<Self, PoseRefusal> {
        let Vector3 { x, y, z } = t.transform.translation;
        let q = t.transform.rotation;
        for (name, v) in [
            ("transform.translation.x", x),
            ("transform.translation.y", y),
            ("transform.translation.z", z),
            ("transform.rotation.x", q.x),
            ("transform.rotation.y", q.y),
            ("transform.rotation.z", q.z),
            ("transform.rotation.w", q.w),
        ] {
            if !v.is_finite() {
                return Err(PoseRefusal::NotFinite(name));
            }
        }
        convert::check_rotation(&q)?;
        let n = (q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z).sqrt();
        Ok(Rigid {
            translation: [x, y, z],
            rotation: [q.w / n, q.x / n, q.y / n, q.z / n],
        })
    }

    /// `v` turned by the rotation.
    fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        let [w, x, y, z] = self.rotation;
        // v + 2 w (u x v) + 2 u x (u x v), u the quaternion's vector part.
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let u = [x, y, z];
        let t = cross(u, v).map(|c| 2.0 * c);
        let ut = cross(u, t);
        [
            v[0] + w * t[0] + ut[0],
            v[1] + w * t[1] + ut[1],
            v[2] + w * t[2] + ut[2],
        ]
    }

    /// `self * other`: `other` first, then `self` (`a_from_c = a_from_b * b_from_c`).
    fn then_from(&self, other: &Rigid) -> Rigid {
        let [w1, x1, y1, z1] = self.rotation;
        let [w2, x2, y2, z2] = other.rotation;
        let moved = self.rotate(other.translation);
        Rigid {
            translation: [
                moved[0] + self.translation[0],
                moved[1] + self.translation[1],
                moved[2] + self.translation[2],
            ],
            rotation: [
                w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            ],
        }
    }

    /// x, y and yaw.
    fn planar(&self) -> Pose2 {
        let [w, x, y, z] = self.rotation;
        let yaw = convert::yaw_rad(&Quaternion { x, y, z, w });
        Pose2::new(self.translation[0], self.translation[1], wrap_angle(yaw))
    }
}

/// `map_frame` -> `odom_frame` in a `/tf` message, the last one if it holds several: where
/// the odometry frame sits in the map. `None` when it holds none.
pub fn map_from_odom(
    msg: &TfMessage,
    map_frame: &str,
    odom_frame: &str,
) -> Option<Result<Pose2, PoseRefusal>> {
    msg.transforms
        .iter()
        .rev()
        .find(|t| {
            frame_name(&t.header.frame_id) == frame_name(map_frame)
                && frame_name(&t.child_frame_id) == frame_name(odom_frame)
        })
        .map(|t| Rigid::of(t).map(|r| r.planar()))
}

/// The static transforms seen, by child frame.
#[derive(Debug, Clone, Default)]
pub struct StaticTree {
    parent_from_child: HashMap<String, (String, Rigid)>,
}

impl StaticTree {
    /// Takes in a `/tf_static` message: each transform replaces the one of its child frame.
    /// Returns how many were taken, and the first refusal among the others.
    pub fn insert(&mut self, msg: &TfMessage) -> (usize, Option<PoseRefusal>) {
        let (mut taken, mut refused) = (0, None);
        for t in &msg.transforms {
            match Rigid::of(t) {
                Ok(r) => {
                    let parent = frame_name(&t.header.frame_id).to_owned();
                    let child = frame_name(&t.child_frame_id).to_owned();
                    self.parent_from_child.insert(child, (parent, r));
                    taken += 1;
                }
                Err(e) => {
                    refused.get_or_insert(e);
                }
            }
        }
        (taken, refused)
    }

    /// Where `frame` sits in `base` (`base_from_frame`) in the plane, when the static
    /// transforms chain from one to the other; `None` when they do not.
    pub fn planar(&self, base: &str, frame: &str) -> Option<Pose2> {
        let base = frame_name(base);
        let mut frame = frame_name(frame);
        let mut acc = Rigid::IDENTITY;
        for _ in 0..MAX_CHAIN {
            if frame == base {
                return Some(acc.planar());
            }
            let (parent, parent_from_frame) = self.parent_from_child.get(frame)?;
            acc = parent_from_frame.then_from(&acc);
            frame = parent;
        }
        None
    }

    pub fn is_empty(&self) -> bool {
        self.parent_from_child.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2::msgs::{Header, Quaternion, Vector3};
    use crate::ros2::viz::Transform;

    fn tf(parent: &str, child: &str, xyz: [f64; 3], q: Quaternion) -> TransformStamped {
        TransformStamped {
            header: Header {
                frame_id: parent.into(),
                ..Default::default()
            },
            child_frame_id: child.into(),
            transform: Transform {
                translation: Vector3 {
                    x: xyz[0],
                    y: xyz[1],
                    z: xyz[2],
                },
                rotation: q,
            },
        }
    }

    fn about_x(angle: f64) -> Quaternion {
        Quaternion {
            x: (angle / 2.0).sin(),
            y: 0.0,
            z: 0.0,
            w: (angle / 2.0).cos(),
        }
    }

    /// As turtlebot3_description's URDF for the Burger gives them.
    fn burger_static() -> TfMessage {
        TfMessage {
            transforms: vec![
                tf(
                    "base_footprint",
                    "base_link",
                    [0.0, 0.0, 0.010],
                    Quaternion::default(),
                ),
                tf(
                    "base_link",
                    "base_scan",
                    [-0.032, 0.0, 0.172],
                    Quaternion::default(),
                ),
                tf(
                    "base_link",
                    "caster_back_link",
                    [-0.081, 0.0, -0.004],
                    about_x(-1.57),
                ),
            ],
        }
    }

    fn close(a: Pose2, b: Pose2) {
        assert!(
            (a.x_m - b.x_m).abs() < 1e-9
                && (a.y_m - b.y_m).abs() < 1e-9
                && wrap_angle(a.theta_rad - b.theta_rad).abs() < 1e-9,
            "{a:?} != {b:?}"
        );
    }

    #[test]
    fn the_burgers_lidar_is_found_through_base_link() {
        let mut tree = StaticTree::default();
        assert_eq!(tree.insert(&burger_static()), (3, None));
        close(
            tree.planar("base_footprint", "base_scan").expect("chained"),
            Pose2::new(-0.032, 0.0, 0.0),
        );
        // With ROS 1's leading slash, and from base_link itself.
        close(
            tree.planar("/base_footprint", "/base_scan")
                .expect("chained"),
            Pose2::new(-0.032, 0.0, 0.0),
        );
        close(
            tree.planar("base_link", "base_scan").expect("chained"),
            Pose2::new(-0.032, 0.0, 0.0),
        );
        assert_eq!(tree.planar("base_footprint", "imu_link"), None);
        assert_eq!(
            tree.planar("base_scan", "base_footprint"),
            None,
            "up the tree only"
        );
    }

    #[test]
    fn a_turned_and_tilted_chain_puts_the_lidar_where_it_is() {
        // A link turned 90 degrees about z, 0.1 m ahead; on it a mast rolled upside down
        // (180 degrees about x), 0.2 m up; on the mast the LiDAR, 0.05 m along the mast's y
        // and turned 90 degrees about the mast's z. Worked by hand: the mast's y is the
        // link's -y, which is the base's +x, so the LiDAR is at (0.1 + 0.05, 0); its x axis
        // is the mast's y, so it faces the base's +x: yaw 0.
        let quarter = Quaternion {
            x: 0.0,
            y: 0.0,
            z: std::f64::consts::FRAC_PI_4.sin(),
            w: std::f64::consts::FRAC_PI_4.cos(),
        };
        let flip = about_x(std::f64::consts::PI);
        let msg = TfMessage {
            transforms: vec![
                tf("base_footprint", "link", [0.1, 0.0, 0.0], quarter),
                tf("link", "mast", [0.0, 0.0, 0.2], flip),
                tf("mast", "laser", [0.0, 0.05, 0.0], quarter),
            ],
        };
        let mut tree = StaticTree::default();
        tree.insert(&msg);
        let mount = tree.planar("base_footprint", "laser").expect("chained");
        close(mount, Pose2::new(0.15, 0.0, 0.0));
    }

    #[test]
    fn map_to_odom_is_read_and_a_broken_transform_refused() {
        let yawed = |a: f64| Quaternion {
            x: 0.0,
            y: 0.0,
            z: (a / 2.0).sin(),
            w: (a / 2.0).cos(),
        };
        let msg = TfMessage {
            transforms: vec![
                tf("odom", "base_footprint", [5.0, 5.0, 0.0], yawed(1.0)),
                tf("map", "odom", [1.5, -0.25, 0.0], yawed(0.3)),
            ],
        };
        let pose = map_from_odom(&msg, "map", "odom")
            .expect("there")
            .expect("valid");
        close(pose, Pose2::new(1.5, -0.25, 0.3));
        assert!(map_from_odom(&msg, "tb3_1/map", "tb3_1/odom").is_none());
        let broken = TfMessage {
            transforms: vec![tf(
                "map",
                "odom",
                [f64::NAN, 0.0, 0.0],
                Quaternion::default(),
            )],
        };
        assert!(matches!(
            map_from_odom(&broken, "map", "odom"),
            Some(Err(PoseRefusal::NotFinite("transform.translation.x")))
        ));
        let mut tree = StaticTree::default();
        let (taken, refused) = tree.insert(&broken);
        assert_eq!(taken, 0);
        assert!(refused.is_some() && tree.is_empty());
    }

    #[test]
    fn a_loop_in_a_broken_tree_ends() {
        let mut tree = StaticTree::default();
        tree.insert(&TfMessage {
            transforms: vec![
                tf("a", "b", [0.0; 3], Quaternion::default()),
                tf("b", "a", [0.0; 3], Quaternion::default()),
            ],
        });
        assert_eq!(tree.planar("base_footprint", "a"), None);
    }
}
