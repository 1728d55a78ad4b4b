//! The messages a recording adds to what the robot exchanges: markers for the obstacle models
//! and the other robots (`visualization_msgs`), the planned way (`nav_msgs/msg/Path`) and the
//! frames (`tf2_msgs/msg/TFMessage`); and a goal pose (`geometry_msgs/msg/PoseStamped`, as
//! RViz's "2D Goal Pose" sends it). Field order as in ROS 2 Humble and Jazzy (the same for
//! these types). Every top-level type implements [`CdrMessage`].

use crate::cdr::{CdrError, CdrMessage, CdrReader, CdrWriter};
use crate::msgs::{
    read_pose, read_vector3, write_pose, write_vector3, Header, Point, Pose, Vector3,
};

/// `builtin_interfaces/msg/Duration`: `sec` + `nanosec` × 1e-9 seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}

/// `std_msgs/msg/ColorRGBA`, each channel in [0, 1].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ColorRgba {
    pub r: f32,
    pub g: f32,
    pub b: f32,
    pub a: f32,
}

impl ColorRgba {
    pub const fn new(r: f32, g: f32, b: f32, a: f32) -> Self {
        Self { r, g, b, a }
    }
}

/// `sensor_msgs/msg/CompressedImage`: a marker's embedded texture (empty here).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CompressedImage {
    pub header: Header,
    pub format: String,
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/MeshFile`: a marker's embedded mesh (empty here).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeshFile {
    pub filename: String,
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/Marker`'s `type` values used here.
pub mod marker_type {
    pub const ARROW: i32 = 0;
    pub const CUBE: i32 = 1;
    pub const SPHERE: i32 = 2;
    pub const CYLINDER: i32 = 3;
    pub const LINE_STRIP: i32 = 4;
    pub const LINE_LIST: i32 = 5;
    pub const POINTS: i32 = 8;
    pub const TEXT_VIEW_FACING: i32 = 9;
}

/// `visualization_msgs/msg/Marker`'s `action` values.
pub mod marker_action {
    pub const ADD: i32 = 0;
    pub const DELETE: i32 = 2;
    pub const DELETEALL: i32 = 3;
}

/// `visualization_msgs/msg/Marker`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Marker {
    pub header: Header,
    pub ns: String,
    pub id: i32,
    /// One of [`marker_type`].
    pub kind: i32,
    /// One of [`marker_action`].
    pub action: i32,
    pub pose: Pose,
    pub scale: Vector3,
    pub color: ColorRgba,
    /// How long it stays without being replaced; zero: until replaced.
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub points: Vec<Point>,
    pub colors: Vec<ColorRgba>,
    pub texture_resource: String,
    pub texture: CompressedImage,
    /// `visualization_msgs/msg/UVCoordinate` `(u, v)` per vertex.
    pub uv_coordinates: Vec<[f32; 2]>,
    pub text: String,
    pub mesh_resource: String,
    pub mesh_file: MeshFile,
    pub mesh_use_embedded_materials: bool,
}

/// `visualization_msgs/msg/MarkerArray`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MarkerArray {
    pub markers: Vec<Marker>,
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// `nav_msgs/msg/Path`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Path {
    pub header: Header,
    pub poses: Vec<PoseStamped>,
}

/// `geometry_msgs/msg/Transform`: `child` in the parent frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: crate::msgs::Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`: `child_frame_id` in `header.frame_id`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}

fn write_color(w: &mut CdrWriter, c: &ColorRgba) {
    w.write_f32(c.r);
    w.write_f32(c.g);
    w.write_f32(c.b);
    w.write_f32(c.a);
}

fn read_color(r: &mut CdrReader<'_>, field: &'static str) -> Result<ColorRgba, CdrError> {
    Ok(ColorRgba {
        r: r.read_f32(field)?,
        g: r.read_f32(field)?,
        b: r.read_f32(field)?,
        a: r.read_f32(field)?,
    })
}

fn write_point(w: &mut CdrWriter, p: &Point) {
    w.write_f64(p.x);
    w.write_f64(p.y);
    w.write_f64(p.z);
}

fn read_point(r: &mut CdrReader<'_>, field: &'static str) -> Result<Point, CdrError> {
    Ok(Point {
        x: r.read_f64(field)?,
        y: r.read_f64(field)?,
        z: r.read_f64(field)?,
    })
}

fn write_marker(w: &mut CdrWriter, m: &Marker) {
    m.header.write(w);
    w.write_string(&m.ns);
    w.write_i32(m.id);
    w.write_i32(m.kind);
    w.write_i32(m.action);
    write_pose(w, &m.pose);
    write_vector3(w, &m.scale);
    write_color(w, &m.color);
    w.write_i32(m.lifetime.sec);
    w.write_u32(m.lifetime.nanosec);
    w.write_bool(m.frame_locked);
    w.write_len(m.points.len());
    for p in &m.points {
        write_point(w, p);
    }
    w.write_len(m.colors.len());
    for c in &m.colors {
        write_color(w, c);
    }
    w.write_string(&m.texture_resource);
    m.texture.header.write(w);
    w.write_string(&m.texture.format);
    w.write_u8_sequence(&m.texture.data);
    w.write_len(m.uv_coordinates.len());
    for [u, v] in &m.uv_coordinates {
        w.write_f32(*u);
        w.write_f32(*v);
    }
    w.write_string(&m.text);
    w.write_string(&m.mesh_resource);
    w.write_string(&m.mesh_file.filename);
    w.write_u8_sequence(&m.mesh_file.data);
    w.write_bool(m.mesh_use_embedded_materials);
}

fn read_marker(r: &mut CdrReader<'_>) -> Result<Marker, CdrError> {
    let header = Header::read(r)?;
    let ns = r.read_string("markers.ns")?;
    let id = r.read_i32("markers.id")?;
    let kind = r.read_i32("markers.type")?;
    let action = r.read_i32("markers.action")?;
    let pose = read_pose(r, ["markers.pose"; 7])?;
    let scale = read_vector3(r, ["markers.scale"; 3])?;
    let color = read_color(r, "markers.color")?;
    let lifetime = Duration {
        sec: r.read_i32("markers.lifetime.sec")?,
        nanosec: r.read_u32("markers.lifetime.nanosec")?,
    };
    let frame_locked = r.read_bool("markers.frame_locked")?;
    let n = r.read_len("markers.points", 24)?;
    let points = (0..n)
        .map(|_| read_point(r, "markers.points"))
        .collect::<Result<_, _>>()?;
    let n = r.read_len("markers.colors", 16)?;
    let colors = (0..n)
        .map(|_| read_color(r, "markers.colors"))
        .collect::<Result<_, _>>()?;
    let texture_resource = r.read_string("markers.texture_resource")?;
    let texture = CompressedImage {
        header: Header::read(r)?,
        format: r.read_string("markers.texture.format")?,
        data: r.read_u8_sequence("markers.texture.data")?,
    };
    let n = r.read_len("markers.uv_coordinates", 8)?;
    let uv_coordinates = (0..n)
        .map(|_| {
            Ok([
                r.read_f32("markers.uv_coordinates.u")?,
                r.read_f32("markers.uv_coordinates.v")?,
            ])
        })
        .collect::<Result<_, CdrError>>()?;
    Ok(Marker {
        header,
        ns,
        id,
        kind,
        action,
        pose,
        scale,
        color,
        lifetime,
        frame_locked,
        points,
        colors,
        texture_resource,
        texture,
        uv_coordinates,
        text: r.read_string("markers.text")?,
        mesh_resource: r.read_string("markers.mesh_resource")?,
        mesh_file: MeshFile {
            filename: r.read_string("markers.mesh_file.filename")?,
            data: r.read_u8_sequence("markers.mesh_file.data")?,
        },
        mesh_use_embedded_materials: r.read_bool("markers.mesh_use_embedded_materials")?,
    })
}

impl CdrMessage for MarkerArray {
    const TYPE_NAME: &'static str = "visualization_msgs/msg/MarkerArray";

    fn write(&self, w: &mut CdrWriter) {
        w.write_len(self.markers.len());
        for m in &self.markers {
            write_marker(w, m);
        }
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        // The smallest marker is far above 100 bytes; 100 bounds the count safely.
        let n = r.read_len("markers", 100)?;
        let markers = (0..n).map(|_| read_marker(r)).collect::<Result<_, _>>()?;
        Ok(Self { markers })
    }
}

/// A `geometry_msgs/msg/PoseStamped`: header, then pose. One codec for the message and for
/// the elements of `Path.poses`.
fn write_pose_stamped(w: &mut CdrWriter, p: &PoseStamped) {
    p.header.write(w);
    write_pose(w, &p.pose);
}

/// A `geometry_msgs/msg/PoseStamped`, the pose's seven fields named as for [`read_pose`].
fn read_pose_stamped(
    r: &mut CdrReader<'_>,
    pose: [&'static str; 7],
) -> Result<PoseStamped, CdrError> {
    Ok(PoseStamped {
        header: Header::read(r)?,
        pose: read_pose(r, pose)?,
    })
}

impl CdrMessage for PoseStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/PoseStamped";

    fn write(&self, w: &mut CdrWriter) {
        write_pose_stamped(w, self);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let [px, py, pz] = fields!("pose.position": x, y, z);
        let [qx, qy, qz, qw] = fields!("pose.orientation": x, y, z, w);
        read_pose_stamped(r, [px, py, pz, qx, qy, qz, qw])
    }
}

impl CdrMessage for Path {
    const TYPE_NAME: &'static str = "nav_msgs/msg/Path";

    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.write_len(self.poses.len());
        for p in &self.poses {
            write_pose_stamped(w, p);
        }
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let header = Header::read(r)?;
        // A stamped pose: 8 bytes of stamp, a string of at least 5 bytes, 56 of pose.
        let n = r.read_len("poses", 69)?;
        let poses = (0..n)
            .map(|_| read_pose_stamped(r, ["poses.pose"; 7]))
            .collect::<Result<_, _>>()?;
        Ok(Self { header, poses })
    }
}

impl CdrMessage for TfMessage {
    const TYPE_NAME: &'static str = "tf2_msgs/msg/TFMessage";

    fn write(&self, w: &mut CdrWriter) {
        w.write_len(self.transforms.len());
        for t in &self.transforms {
            t.header.write(w);
            w.write_string(&t.child_frame_id);
            write_vector3(w, &t.transform.translation);
            let q = &t.transform.rotation;
            w.write_f64(q.x);
            w.write_f64(q.y);
            w.write_f64(q.z);
            w.write_f64(q.w);
        }
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        // A stamp, two strings of at least 5 bytes, 56 bytes of transform.
        let n = r.read_len("transforms", 74)?;
        let transforms = (0..n)
            .map(|_| {
                let header = Header::read(r)?;
                let child_frame_id = r.read_string("transforms.child_frame_id")?;
                let translation = read_vector3(r, ["transforms.transform.translation"; 3])?;
                let rotation = crate::msgs::Quaternion {
                    x: r.read_f64("transforms.transform.rotation")?,
                    y: r.read_f64("transforms.transform.rotation")?,
                    z: r.read_f64("transforms.transform.rotation")?,
                    w: r.read_f64("transforms.transform.rotation")?,
                };
                Ok(TransformStamped {
                    header,
                    child_frame_id,
                    transform: Transform {
                        translation,
                        rotation,
                    },
                })
            })
            .collect::<Result<_, CdrError>>()?;
        Ok(Self { transforms })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::tests::{
        assert_prefixes_refused, assert_round_trip, f64_bits, header as any_header,
    };
    use crate::msgs::{Quaternion, Time};
    use proptest::prelude::*;

    fn pose_stamped() -> impl Strategy<Value = PoseStamped> {
        (any_header(), proptest::collection::vec(f64_bits(), 7)).prop_map(|(header, p)| {
            PoseStamped {
                header,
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
            }
        })
    }

    proptest! {
        #[test]
        fn poses_stamped_round_trip(pose in pose_stamped()) {
            let bytes = pose.encode();
            assert_round_trip::<PoseStamped>(&bytes)?;
            assert_prefixes_refused::<PoseStamped>(&bytes)?;
        }

        /// A stamped pose is a path's element: a one-pose path is the path's header and count,
        /// then the pose's bytes.
        #[test]
        fn a_pose_stamped_is_a_path_element(pose in pose_stamped()) {
            let path = Path {
                header: header("world"),
                poses: vec![pose.clone()],
            }
            .encode();
            // The path's header (8 + 4 + 6 bytes, 2 pad) and the count: 24 body bytes, a
            // multiple of 8, so the element's f64s are padded as in the message alone.
            prop_assert_eq!(&path[4 + 24..], &pose.encode()[4..]);
        }

        /// Arbitrary bytes, with and without a valid header, never panic the decoder.
        #[test]
        fn random_bytes_never_panic(
            valid_header in any::<bool>(),
            body in proptest::collection::vec(any::<u8>(), 0..200),
        ) {
            let mut bytes = if valid_header { vec![0, 1, 0, 0] } else { Vec::new() };
            bytes.extend_from_slice(&body);
            let _ = PoseStamped::decode(&bytes);
        }
    }

    #[test]
    fn pose_stamped_errors_name_the_field() {
        let bytes = PoseStamped {
            header: header("map"),
            pose: Pose::planar(1.0, 2.0, 0.5),
        }
        .encode();
        // 4 header, 16 up to the pose ("map" + NUL needs no padding), 6 f64 before w.
        assert_eq!(bytes.len(), 4 + 16 + 56);
        for (cut, want) in [
            (4 + 6, "header.stamp.nanosec"),
            (4 + 14, "header.frame_id"),
            (4 + 16 + 3, "pose.position.x"),
            (4 + 16 + 2 * 8, "pose.position.z"),
            (4 + 16 + 6 * 8 + 7, "pose.orientation.w"),
        ] {
            match PoseStamped::decode(&bytes[..cut]) {
                Err(CdrError::Truncated { field, .. } | CdrError::AbsurdLength { field, .. }) => {
                    assert_eq!(field, want, "{cut}-byte prefix");
                }
                other => panic!("{cut}-byte prefix: {other:?}"),
            }
        }
    }

    fn header(frame: &str) -> Header {
        Header {
            stamp: Time {
                sec: 12,
                nanosec: 345_000_000,
            },
            frame_id: frame.into(),
        }
    }

    fn round_trips<M: CdrMessage + PartialEq + std::fmt::Debug>(m: &M) {
        let bytes = m.encode();
        assert_eq!(&M::decode(&bytes).expect("decodes"), m);
        // Every strict prefix is refused, none panics.
        for cut in 0..bytes.len() {
            assert!(M::decode(&bytes[..cut]).is_err(), "prefix {cut} accepted");
        }
    }

    #[test]
    fn markers_paths_and_transforms_round_trip() {
        let marker = Marker {
            header: header("world"),
            ns: "models".into(),
            id: 3,
            kind: marker_type::LINE_STRIP,
            action: marker_action::ADD,
            pose: Pose {
                position: Point {
                    x: 1.0,
                    y: -2.0,
                    z: 0.0,
                },
                orientation: Quaternion::default(),
            },
            scale: Vector3 {
                x: 0.01,
                y: 0.0,
                z: 0.0,
            },
            color: ColorRgba::new(0.1, 0.2, 0.3, 1.0),
            lifetime: Duration {
                sec: 0,
                nanosec: 200_000_000,
            },
            frame_locked: true,
            points: vec![
                Point {
                    x: 0.5,
                    y: 0.25,
                    z: 0.0,
                };
                3
            ],
            colors: vec![ColorRgba::new(1.0, 0.0, 0.0, 0.5)],
            text: "h = 0.12 m".into(),
            ..Marker::default()
        };
        round_trips(&MarkerArray {
            markers: vec![marker.clone(), Marker::default()],
        });
        round_trips(&MarkerArray::default());
        round_trips(&Path {
            header: header("world"),
            poses: vec![
                PoseStamped {
                    header: header("world"),
                    pose: marker.pose,
                };
                2
            ],
        });
        round_trips(&TfMessage {
            transforms: vec![TransformStamped {
                header: header("world"),
                child_frame_id: "tb3_0/base_footprint".into(),
                transform: Transform {
                    translation: Vector3 {
                        x: 1.0,
                        y: 2.0,
                        z: 0.0,
                    },
                    rotation: Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.5f64.sin(),
                        w: 0.5f64.cos(),
                    },
                },
            }],
        });
    }

    /// A marker's layout, byte by byte up to its pose: a string is padded to the next `i32`,
    /// and the pose's `f64`s start on an 8-byte boundary of the body.
    #[test]
    fn a_marker_lays_out_as_xcdr1_says() {
        let array = MarkerArray {
            markers: vec![Marker {
                header: Header {
                    stamp: Time { sec: 1, nanosec: 2 },
                    frame_id: "w".into(),
                },
                ns: "ab".into(),
                id: 7,
                ..Marker::default()
            }],
        };
        let bytes = array.encode();
        let body = &bytes[4..];
        let want: &[u8] = &[
            1, 0, 0, 0, // markers: one
            1, 0, 0, 0, 2, 0, 0, 0, // stamp
            2, 0, 0, 0, b'w', 0, 0, 0, // frame_id "w" + NUL, padded to 4
            3, 0, 0, 0, b'a', b'b', 0, 0, // ns "ab" + NUL, padded
            7, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, // id, type, action
        ];
        assert_eq!(&body[..want.len()], want);
        // The pose's position.x at body offset 40, a multiple of 8: no padding needed.
        assert_eq!(&body[want.len()..want.len() + 8], &0f64.to_le_bytes());
    }
}
