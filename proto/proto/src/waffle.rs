//! The TurtleBot3 Waffle and Waffle Pi seen from above: their outlines, beside the Burger's
//! ([`crate::burger::OUTLINE_IN_ROBOT`]), so that the simulator's contact test and the
//! planner's footprint use one copy.
//!
//! Source: ROBOTIS's `turtlebot3_description` (ROBOTIS-GIT/turtlebot3),
//! `urdf/turtlebot3_waffle.urdf.xacro` and `urdf/turtlebot3_waffle_pi.urdf.xacro`, read the
//! way the Burger's outline was read from `turtlebot3_burger.urdf.xacro`. `base_footprint` is
//! the wheel axis on the floor; `base_link` sits 1 cm above it with no offset in x or y.
//!
//! - **Body**: `base_link`'s collision box, size 0.266 x 0.266 m, origin x = -0.064 m: x from
//!   -0.197 to 0.069, y within +-0.133.
//! - **Wheels**: `wheel_left_joint` / `wheel_right_joint` at y = +-0.144, x = 0; collision
//!   cylinders of radius 0.033 m and length (width) 0.018 m: x within +-0.033, y from 0.135 to
//!   0.153 (outer faces). The 2 mm between the body's side and a wheel's inner face is filled
//!   in, as the Burger's 1 mm is: nothing fits there.
//! - **Casters**: `caster_back_left_joint` / `caster_back_right_joint` at (-0.177, +-0.064),
//!   boxes 0.030 m long: x from -0.192 to -0.162, inside the body.
//! - **LiDAR**: `base_scan` at x = -0.064, its collision cylinder (radius 0.055, centre 0.015
//!   ahead) inside the body.
//! - **Camera, Waffle** (RealSense R200): `camera_joint` at (0.064, -0.065), collision box
//!   0.012 x 0.132 m at (0.003, 0.065) from it: x from 0.061 to 0.073, y within +-0.066, 4 mm
//!   out of the body's front.
//! - **Camera, Waffle Pi** (Raspberry Pi camera): `camera_joint` at (0.073, -0.011), collision
//!   box 0.015 x 0.030 m at (0.005, 0.011) from it: x from 0.0705 to 0.0855, y within
//!   +-0.015; the 1.5 mm gap to the body's front is filled in.
//!
//! Overall 0.306 m wide (the e-manual's 306 mm); 0.270 m (Waffle) and 0.2825 m (Waffle Pi)
//! long against the e-manual's 281 mm, whose extra length is in the visual meshes, not in
//! the collision geometry. The smallest disc about a point of the x axis over either outline
//! is the body box's circumscribed circle: centre 0.064 m behind the axis, radius
//! 0.133 * sqrt(2) = 0.1881 m; the wheels (0.1812 m from that centre) and the cameras stay
//! inside it.

use crate::Pose2;

/// Where the Waffle and the Waffle Pi carry their LiDAR (`base_scan`) in the base frame: 6.4 cm
/// behind the wheel axis, facing forward (`scan_joint` origin `-0.064 0 0.122` in
/// `turtlebot3_description/urdf/turtlebot3_waffle.urdf` and `turtlebot3_waffle_pi.urdf`). The
/// Burger's is [`crate::burger::ROBOT_FROM_SENSOR`].
pub const ROBOT_FROM_SENSOR: Pose2 = Pose2::new(-0.064, 0.0, 0.0);

/// The published limits of the Waffle and the Waffle Pi, 0.26 m/s and 1.82 rad/s: the
/// e-manual's specifications (ROBOTIS-GIT/emanual `docs/en/platform/turtlebot3/specifications.md`)
/// and `turtlebot3_teleop` (`WAFFLE_MAX_LIN_VEL`, `WAFFLE_MAX_ANG_VEL`). The ROS 2 firmware
/// clamps a little higher (OpenCR `turtlebot3_ros2/src/turtlebot3/turtlebot3.cpp`: 77 rpm wheels
/// of radius 0.033 m, about 0.266 m/s, over a turning radius of 0.1435 m, about 1.854 rad/s);
/// the published figures are the ones the Burger's limits follow too.
pub const MAX_LINEAR_MPS: f64 = 0.26;
pub const MAX_ANGULAR_RADPS: f64 = 1.82;

/// The TurtleBot3 Waffle's outline in its base frame (x forward from the wheel axis, y to the
/// left), metres, counter-clockwise from the camera's front right corner: body box, wheels,
/// and the R200 camera on the front.
pub const OUTLINE_IN_ROBOT: [[f64; 2]; 16] = [
    [0.073, -0.066],
    [0.073, 0.066],
    [0.069, 0.066],
    [0.069, 0.133],
    [0.033, 0.133],
    [0.033, 0.153],
    [-0.033, 0.153],
    [-0.033, 0.133],
    [-0.197, 0.133],
    [-0.197, -0.133],
    [-0.033, -0.133],
    [-0.033, -0.153],
    [0.033, -0.153],
    [0.033, -0.133],
    [0.069, -0.133],
    [0.069, -0.066],
];

/// The TurtleBot3 Waffle Pi's outline, as [`OUTLINE_IN_ROBOT`] but with the Raspberry Pi
/// camera on the front: the same body and wheels.
pub const PI_OUTLINE_IN_ROBOT: [[f64; 2]; 16] = [
    [0.0855, -0.015],
    [0.0855, 0.015],
    [0.069, 0.015],
    [0.069, 0.133],
    [0.033, 0.133],
    [0.033, 0.153],
    [-0.033, 0.153],
    [-0.033, 0.133],
    [-0.197, 0.133],
    [-0.197, -0.133],
    [-0.033, -0.133],
    [-0.033, -0.153],
    [0.033, -0.153],
    [0.033, -0.133],
    [0.069, -0.133],
    [0.069, -0.015],
];

#[cfg(test)]
mod tests {
    use super::*;

    /// Twice the signed area (shoelace): positive for a counter-clockwise outline.
    fn twice_area_m2(outline: &[[f64; 2]]) -> f64 {
        (0..outline.len())
            .map(|i| {
                let (p, q) = (outline[i], outline[(i + 1) % outline.len()]);
                p[0] * q[1] - q[0] * p[1]
            })
            .sum()
    }

    #[test]
    fn the_outlines_are_counter_clockwise_and_as_wide_as_the_e_manual_says() {
        for outline in [OUTLINE_IN_ROBOT, PI_OUTLINE_IN_ROBOT] {
            assert!(twice_area_m2(&outline) > 0.0);
            let (low, high) = outline
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p[1]), hi.max(p[1]))
                });
            assert!((high - low - 0.306).abs() < 1e-12, "{}", high - low);
            // Every edge is axis-aligned: the outline is boxes, as the URDF's are.
            for i in 0..outline.len() {
                let (p, q) = (outline[i], outline[(i + 1) % outline.len()]);
                assert!(p[0] == q[0] || p[1] == q[1], "{p:?} {q:?}");
            }
        }
        // The body and the wheels are shared; only the camera differs.
        assert_eq!(OUTLINE_IN_ROBOT[3..15], PI_OUTLINE_IN_ROBOT[3..15]);
    }
}
