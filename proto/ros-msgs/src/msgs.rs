//! The ROS 2 messages the agent exchanges with a TurtleBot3, as plain structs with their CDR
//! layout. Field names and order follow the ROS definitions (identical on Humble and Jazzy);
//! units are those of ROS: seconds, metres, radians, metres per second, radians per second.
//!
//! Each top-level type implements [`CdrMessage`], so [`CdrMessage::encode`] and
//! [`CdrMessage::decode`] are the one way in and out of bytes. Decode errors name the ROS field
//! path, e.g. `pose.pose.orientation.w`.

use crate::cdr::{CdrError, CdrMessage, CdrReader, CdrWriter};

/// `builtin_interfaces/msg/Time`: a ROS clock reading, `sec` + `nanosec` × 1e-9 seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Time {
    pub sec: i32,
    /// Below 1e9 when the sender follows ROS; not checked, as nothing here relies on it.
    pub nanosec: u32,
}

impl Time {
    /// A `Time` from nanoseconds since the clock's epoch (negative ones as 0, saturating at
    /// `i32::MAX` seconds).
    pub fn from_ns(ns: i64) -> Self {
        let ns = ns.max(0);
        Self {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the clock's epoch.
    pub fn as_ns(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

impl Header {
    /// Every message here has its header at the top, named `header`.
    pub(crate) fn write(&self, w: &mut CdrWriter) {
        w.write_i32(self.stamp.sec);
        w.write_u32(self.stamp.nanosec);
        w.write_string(&self.frame_id);
    }

    pub(crate) fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            stamp: Time {
                sec: r.read_i32("header.stamp.sec")?,
                nanosec: r.read_u32("header.stamp.nanosec")?,
            },
            frame_id: r.read_string("header.frame_id")?,
        })
    }
}

/// `std_msgs/msg/Empty`. Its `.msg` has no fields, but an IDL struct cannot be empty, so
/// rosidl gives it one `uint8 structure_needs_at_least_one_member`, and that byte is on the
/// wire: the body is one byte, 0 (as rosbags writes it; golden case `empty`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Empty {
    /// Written as 0 by ROS; kept as read, so that decoding and re-encoding gives the same bytes.
    pub structure_needs_at_least_one_member: u8,
}

impl CdrMessage for Empty {
    const TYPE_NAME: &'static str = "std_msgs/msg/Empty";

    fn write(&self, w: &mut CdrWriter) {
        w.write_u8(self.structure_needs_at_least_one_member);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            structure_needs_at_least_one_member: r
                .read_u8("structure_needs_at_least_one_member")?,
        })
    }
}

/// `sensor_msgs/msg/LaserScan`. Angles in radians, counter-clockwise from the frame's x axis;
/// ranges in metres, with drivers marking "no echo" as 0.0 (LDS-01) or NaN (LDS-02).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LaserScan {
    pub header: Header,
    /// Angle of the first beam, rad.
    pub angle_min: f32,
    /// Angle of the last beam, rad.
    pub angle_max: f32,
    /// Angle between beams, rad.
    pub angle_increment: f32,
    /// Time between beams, s.
    pub time_increment: f32,
    /// Time between scans, s.
    pub scan_time: f32,
    /// Shortest valid range, m.
    pub range_min: f32,
    /// Longest valid range, m.
    pub range_max: f32,
    /// One range per beam, m.
    pub ranges: Vec<f32>,
    /// One intensity per beam in device units, or empty.
    pub intensities: Vec<f32>,
}

impl CdrMessage for LaserScan {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/LaserScan";

    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.write_f32(self.angle_min);
        w.write_f32(self.angle_max);
        w.write_f32(self.angle_increment);
        w.write_f32(self.time_increment);
        w.write_f32(self.scan_time);
        w.write_f32(self.range_min);
        w.write_f32(self.range_max);
        w.write_f32_sequence(&self.ranges);
        w.write_f32_sequence(&self.intensities);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            angle_min: r.read_f32("angle_min")?,
            angle_max: r.read_f32("angle_max")?,
            angle_increment: r.read_f32("angle_increment")?,
            time_increment: r.read_f32("time_increment")?,
            scan_time: r.read_f32("scan_time")?,
            range_min: r.read_f32("range_min")?,
            range_max: r.read_f32("range_max")?,
            ranges: r.read_f32_sequence("ranges")?,
            intensities: r.read_f32_sequence("intensities")?,
        })
    }
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Point`, m.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`, in ROS order x, y, z, w; the default is the identity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

impl Quaternion {
    /// A rotation by `yaw_rad` about z.
    pub fn from_yaw(yaw_rad: f64) -> Self {
        let (sin, cos) = (0.5 * yaw_rad).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: sin,
            w: cos,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseWithCovariance`: row-major 6×6 covariance over x, y, z and the
/// rotations about x, y, z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        Self {
            pose: Pose::default(),
            covariance: [0.0; 36],
        }
    }
}

/// `geometry_msgs/msg/Twist`: `linear` in m/s, `angular` in rad/s, in the child frame. A
/// differential-drive base reads only `linear.x` and `angular.z`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

impl Pose {
    /// A pose on the ground: at `(x_m, y_m)`, turned by `yaw_rad`.
    pub fn planar(x_m: f64, y_m: f64, yaw_rad: f64) -> Self {
        Self {
            position: Point {
                x: x_m,
                y: y_m,
                z: 0.0,
            },
            orientation: Quaternion::from_yaw(yaw_rad),
        }
    }
}

impl Twist {
    /// A differential-drive base's command or velocity: `linear.x` and `angular.z`.
    pub fn planar(v_mps: f64, omega_radps: f64) -> Self {
        Self {
            linear: Vector3 {
                x: v_mps,
                ..Default::default()
            },
            angular: Vector3 {
                z: omega_radps,
                ..Default::default()
            },
        }
    }
}

/// `geometry_msgs/msg/TwistWithCovariance`: row-major 6×6 covariance, as for the pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: [f64; 36],
}

impl Default for TwistWithCovariance {
    fn default() -> Self {
        Self {
            twist: Twist::default(),
            covariance: [0.0; 36],
        }
    }
}

/// `nav_msgs/msg/Odometry`: the pose of `child_frame_id` in `header.frame_id`, and its twist
/// in `child_frame_id`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}

/// `geometry_msgs/msg/PoseWithCovarianceStamped`: what Nav2's AMCL publishes on `amcl_pose`,
/// the pose of the robot's `base_footprint` in `header.frame_id` (AMCL's `map`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PoseWithCovarianceStamped {
    pub header: Header,
    pub pose: PoseWithCovariance,
}

/// `geometry_msgs/msg/TwistStamped`: the `cmd_vel` type on Jazzy TurtleBot3s.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TwistStamped {
    pub header: Header,
    pub twist: Twist,
}

pub(crate) fn write_vector3(w: &mut CdrWriter, v: &Vector3) {
    w.write_f64(v.x);
    w.write_f64(v.y);
    w.write_f64(v.z);
}

pub(crate) fn read_vector3(
    r: &mut CdrReader<'_>,
    names: [&'static str; 3],
) -> Result<Vector3, CdrError> {
    let [x, y, z] = names;
    Ok(Vector3 {
        x: r.read_f64(x)?,
        y: r.read_f64(y)?,
        z: r.read_f64(z)?,
    })
}

fn write_twist(w: &mut CdrWriter, t: &Twist) {
    write_vector3(w, &t.linear);
    write_vector3(w, &t.angular);
}

fn read_twist(
    r: &mut CdrReader<'_>,
    linear: [&'static str; 3],
    angular: [&'static str; 3],
) -> Result<Twist, CdrError> {
    Ok(Twist {
        linear: read_vector3(r, linear)?,
        angular: read_vector3(r, angular)?,
    })
}

impl CdrMessage for Twist {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Twist";

    fn write(&self, w: &mut CdrWriter) {
        write_twist(w, self);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        read_twist(r, fields!("linear": x, y, z), fields!("angular": x, y, z))
    }
}

impl CdrMessage for TwistStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/TwistStamped";

    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        write_twist(w, &self.twist);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            twist: read_twist(
                r,
                fields!("twist.linear": x, y, z),
                fields!("twist.angular": x, y, z),
            )?,
        })
    }
}

/// A `geometry_msgs/msg/Pose`: position, then orientation.
pub(crate) fn write_pose(w: &mut CdrWriter, p: &Pose) {
    w.write_f64(p.position.x);
    w.write_f64(p.position.y);
    w.write_f64(p.position.z);
    w.write_f64(p.orientation.x);
    w.write_f64(p.orientation.y);
    w.write_f64(p.orientation.z);
    w.write_f64(p.orientation.w);
}

/// A `geometry_msgs/msg/Pose`, its seven fields named (`x, y, z` of the position, then `x, y,
/// z, w` of the orientation).
pub(crate) fn read_pose(r: &mut CdrReader<'_>, names: [&'static str; 7]) -> Result<Pose, CdrError> {
    let [px, py, pz, qx, qy, qz, qw] = names;
    Ok(Pose {
        position: Point {
            x: r.read_f64(px)?,
            y: r.read_f64(py)?,
            z: r.read_f64(pz)?,
        },
        orientation: Quaternion {
            x: r.read_f64(qx)?,
            y: r.read_f64(qy)?,
            z: r.read_f64(qz)?,
            w: r.read_f64(qw)?,
        },
    })
}

/// A `geometry_msgs/msg/PoseWithCovariance` named `pose` at the top of its message, as in
/// `Odometry` and `PoseWithCovarianceStamped`: both have the field paths `pose.pose.*` and
/// `pose.covariance`, so one codec serves both.
fn write_pose_with_covariance(w: &mut CdrWriter, pose: &PoseWithCovariance) {
    write_pose(w, &pose.pose);
    w.write_f64_array(&pose.covariance);
}

fn read_pose_with_covariance(r: &mut CdrReader<'_>) -> Result<PoseWithCovariance, CdrError> {
    let [px, py, pz] = fields!("pose.pose.position": x, y, z);
    let [qx, qy, qz, qw] = fields!("pose.pose.orientation": x, y, z, w);
    Ok(PoseWithCovariance {
        pose: read_pose(r, [px, py, pz, qx, qy, qz, qw])?,
        covariance: r.read_f64_array("pose.covariance")?,
    })
}

impl CdrMessage for Odometry {
    const TYPE_NAME: &'static str = "nav_msgs/msg/Odometry";

    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.write_string(&self.child_frame_id);
        write_pose_with_covariance(w, &self.pose);
        write_twist(w, &self.twist.twist);
        w.write_f64_array(&self.twist.covariance);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let header = Header::read(r)?;
        let child_frame_id = r.read_string("child_frame_id")?;
        let pose = read_pose_with_covariance(r)?;
        let twist = TwistWithCovariance {
            twist: read_twist(
                r,
                fields!("twist.twist.linear": x, y, z),
                fields!("twist.twist.angular": x, y, z),
            )?,
            covariance: r.read_f64_array("twist.covariance")?,
        };
        Ok(Self {
            header,
            child_frame_id,
            pose,
            twist,
        })
    }
}

impl CdrMessage for PoseWithCovarianceStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/PoseWithCovarianceStamped";

    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        write_pose_with_covariance(w, &self.pose);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            pose: read_pose_with_covariance(r)?,
        })
    }
}

/// The codec's tests; the strategies and checks marked `pub(crate)` serve the other modules'
/// tests too.
#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    pub(crate) fn header() -> impl Strategy<Value = Header> {
        (any::<i32>(), any::<u32>(), "[a-z_/0-9]{0,20}").prop_map(|(sec, nanosec, frame_id)| {
            Header {
                stamp: Time { sec, nanosec },
                frame_id,
            }
        })
    }

    /// Any bit pattern, NaNs included, so round trips are checked bit for bit.
    fn f32_bits() -> impl Strategy<Value = f32> {
        any::<u32>().prop_map(f32::from_bits)
    }

    pub(crate) fn f64_bits() -> impl Strategy<Value = f64> {
        any::<u64>().prop_map(f64::from_bits)
    }

    fn vector3() -> impl Strategy<Value = Vector3> {
        (f64_bits(), f64_bits(), f64_bits()).prop_map(|(x, y, z)| Vector3 { x, y, z })
    }

    fn twist() -> impl Strategy<Value = Twist> {
        (vector3(), vector3()).prop_map(|(linear, angular)| Twist { linear, angular })
    }

    fn covariance() -> impl Strategy<Value = [f64; 36]> {
        proptest::collection::vec(f64_bits(), 36).prop_map(|v| {
            let mut c = [0.0; 36];
            c.copy_from_slice(&v);
            c
        })
    }

    fn laser_scan() -> impl Strategy<Value = LaserScan> {
        (
            header(),
            proptest::collection::vec(f32_bits(), 7),
            proptest::collection::vec(f32_bits(), 0..50),
            proptest::collection::vec(f32_bits(), 0..50),
        )
            .prop_map(|(header, s, ranges, intensities)| LaserScan {
                header,
                angle_min: s[0],
                angle_max: s[1],
                angle_increment: s[2],
                time_increment: s[3],
                scan_time: s[4],
                range_min: s[5],
                range_max: s[6],
                ranges,
                intensities,
            })
    }

    fn pose_with_covariance() -> impl Strategy<Value = PoseWithCovariance> {
        (proptest::collection::vec(f64_bits(), 7), covariance()).prop_map(|(p, covariance)| {
            PoseWithCovariance {
                pose: Pose {
                    position: Point {
                        x: p[0],
                        y: p[1],
                        z: p[2],
                    },
                    orientation: Quaternion {
                        x: p[3],
                        y: p[4],
                        z: p[5],
                        w: p[6],
                    },
                },
                covariance,
            }
        })
    }

    fn odometry() -> impl Strategy<Value = Odometry> {
        (
            header(),
            "[a-z_]{0,20}",
            pose_with_covariance(),
            twist(),
            covariance(),
        )
            .prop_map(
                |(header, child_frame_id, pose, twist, twist_cov)| Odometry {
                    header,
                    child_frame_id,
                    pose,
                    twist: TwistWithCovariance {
                        twist,
                        covariance: twist_cov,
                    },
                },
            )
    }

    fn pose_with_covariance_stamped() -> impl Strategy<Value = PoseWithCovarianceStamped> {
        (header(), pose_with_covariance())
            .prop_map(|(header, pose)| PoseWithCovarianceStamped { header, pose })
    }

    fn twist_stamped() -> impl Strategy<Value = TwistStamped> {
        (header(), twist()).prop_map(|(header, twist)| TwistStamped { header, twist })
    }

    /// Decodes `bytes`, re-encodes, and expects the same bytes: a bit-exact round trip that
    /// holds for NaN payloads too, which `PartialEq` cannot show.
    pub(crate) fn assert_round_trip<M: CdrMessage>(bytes: &[u8]) -> Result<(), TestCaseError> {
        let decoded = M::decode(bytes);
        prop_assert!(decoded.is_ok(), "{:?}", decoded.err());
        if let Ok(msg) = decoded {
            prop_assert_eq!(msg.encode(), bytes);
        }
        Ok(())
    }

    /// Every strict prefix of a valid payload is refused: each byte of these messages belongs
    /// to a field, so no cut can look complete. Cuts are tried at every length.
    pub(crate) fn assert_prefixes_refused<M: CdrMessage>(
        bytes: &[u8],
    ) -> Result<(), TestCaseError> {
        for cut in 0..bytes.len() {
            let prefix = bytes.get(..cut).unwrap_or_default();
            prop_assert!(
                M::decode(prefix).is_err(),
                "prefix of {} bytes accepted",
                cut
            );
        }
        Ok(())
    }

    proptest! {
        #[test]
        fn laser_scans_round_trip(scan in laser_scan()) {
            let bytes = scan.encode();
            assert_round_trip::<LaserScan>(&bytes)?;
            assert_prefixes_refused::<LaserScan>(&bytes)?;
        }

        #[test]
        fn odometry_round_trips(odom in odometry()) {
            let bytes = odom.encode();
            assert_round_trip::<Odometry>(&bytes)?;
            assert_prefixes_refused::<Odometry>(&bytes)?;
        }

        #[test]
        fn poses_with_covariance_stamped_round_trip(pose in pose_with_covariance_stamped()) {
            let bytes = pose.encode();
            assert_round_trip::<PoseWithCovarianceStamped>(&bytes)?;
            assert_prefixes_refused::<PoseWithCovarianceStamped>(&bytes)?;
        }

        #[test]
        fn empties_round_trip(byte in any::<u8>()) {
            let bytes = Empty { structure_needs_at_least_one_member: byte }.encode();
            prop_assert_eq!(&bytes, &[0, 1, 0, 0, byte]);
            assert_round_trip::<Empty>(&bytes)?;
            assert_prefixes_refused::<Empty>(&bytes)?;
        }

        #[test]
        fn twists_round_trip(t in twist(), ts in twist_stamped()) {
            let bytes = t.encode();
            assert_round_trip::<Twist>(&bytes)?;
            assert_prefixes_refused::<Twist>(&bytes)?;
            let bytes = ts.encode();
            assert_round_trip::<TwistStamped>(&bytes)?;
            assert_prefixes_refused::<TwistStamped>(&bytes)?;
        }

        /// Arbitrary bytes, with and without a valid header, never panic any decoder.
        #[test]
        fn random_bytes_never_panic(
            valid_header in any::<bool>(),
            body in proptest::collection::vec(any::<u8>(), 0..400),
        ) {
            let mut bytes = if valid_header { vec![0, 1, 0, 0] } else { Vec::new() };
            bytes.extend_from_slice(&body);
            let _ = LaserScan::decode(&bytes);
            let _ = Odometry::decode(&bytes);
            let _ = Twist::decode(&bytes);
            let _ = TwistStamped::decode(&bytes);
            let _ = PoseWithCovarianceStamped::decode(&bytes);
            let _ = Empty::decode(&bytes);
        }

        /// A valid scan with one byte changed and cut anywhere never panics the decoder.
        #[test]
        fn corrupted_scans_never_panic(
            scan in laser_scan(),
            at in any::<prop::sample::Index>(),
            byte in any::<u8>(),
            cut in any::<prop::sample::Index>(),
        ) {
            let mut bytes = scan.encode();
            let i = at.index(bytes.len());
            if let Some(b) = bytes.get_mut(i) {
                *b = byte;
            }
            bytes.truncate(cut.index(bytes.len() + 1));
            let _ = LaserScan::decode(&bytes);
        }
    }

    #[test]
    fn errors_name_the_field() {
        let odom = Odometry {
            header: Header {
                stamp: Time::default(),
                frame_id: "odom".into(),
            },
            child_frame_id: "base_footprint".into(),
            ..Odometry::default()
        };
        let bytes = odom.encode();
        // Cut inside the orientation's w: 4 header + 40 up to the pose, 6 f64 before w.
        let cut = bytes.get(..4 + 40 + 6 * 8 + 3).expect("long enough");
        assert!(matches!(
            Odometry::decode(cut),
            Err(CdrError::Truncated {
                field: "pose.pose.orientation.w",
                ..
            })
        ));
        let mut long = bytes.clone();
        long.extend_from_slice(&[0; 4]);
        assert_eq!(
            Odometry::decode(&long),
            Err(CdrError::TrailingBytes { count: 4 })
        );
        long.truncate(bytes.len() + 3);
        assert!(Odometry::decode(&long).is_ok());
    }

    /// Empty's one byte is required (rosbags refuses a bare header too), and a writer's
    /// padding to a multiple of 4 after it is allowed.
    #[test]
    fn empty_needs_its_byte() {
        assert_eq!(Empty::default().encode(), [0, 1, 0, 0, 0]);
        assert_eq!(
            Empty::decode(&[0, 1, 0, 0]),
            Err(CdrError::Truncated {
                field: "structure_needs_at_least_one_member",
                offset: 0,
                needed: 1,
                available: 0,
            })
        );
        assert_eq!(
            Empty::decode(&[0, 1, 0, 3, 0, 0, 0, 0]),
            Ok(Empty::default())
        );
        assert_eq!(
            Empty::decode(&[0, 1, 0, 0, 0, 0, 0, 0, 0]),
            Err(CdrError::TrailingBytes { count: 4 })
        );
    }
}
