//! `ros2msg` schemas: each message's `.msg` definition with every type it uses, as rosbag2's
//! "complete message definition" (rosbag2 `docs/message_definition_encoding.md`): the top-level
//! definition first, then each dependency once, behind a line of 80 `=` and `MSG: pkg/msg/Type`.
//! MCAP readers (Foxglove, `ros2 bag`, the `mcap` Python package) decode CDR with it, so a field
//! list here must match its codec in [`crate::msgs`] and [`crate::viz`] field for field
//! (checked by decoding recorded bytes with the schema in another implementation's reader:
//! `tests/tests/recording.rs`).
//!
//! Definitions name every non-primitive type in full (`geometry_msgs/Pose`, not `Pose`), which
//! the `.msg` grammar allows and spares readers resolving names by package.

/// The `.msg` definition of `type_name` (`pkg/msg/Type`), without its dependencies.
pub fn definition(type_name: &str) -> Option<&'static str> {
    Some(match type_name {
        "builtin_interfaces/msg/Time" => "int32 sec\nuint32 nanosec\n",
        "builtin_interfaces/msg/Duration" => "int32 sec\nuint32 nanosec\n",
        "std_msgs/msg/Header" => "builtin_interfaces/Time stamp\nstring frame_id\n",
        // No fields: the one byte on the wire is the IDL's, not the .msg's (see msgs::Empty).
        "std_msgs/msg/Empty" => "",
        "std_msgs/msg/ColorRGBA" => "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
        "geometry_msgs/msg/Vector3" => "float64 x\nfloat64 y\nfloat64 z\n",
        "geometry_msgs/msg/Point" => "float64 x\nfloat64 y\nfloat64 z\n",
        "geometry_msgs/msg/Quaternion" => "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
        "geometry_msgs/msg/Pose" => {
            "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
        }
        "geometry_msgs/msg/PoseStamped" => "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
        "geometry_msgs/msg/PoseWithCovariance" => {
            "geometry_msgs/Pose pose\nfloat64[36] covariance\n"
        }
        "geometry_msgs/msg/PoseWithCovarianceStamped" => {
            "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n"
        }
        "geometry_msgs/msg/Twist" => {
            "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n"
        }
        "geometry_msgs/msg/TwistStamped" => "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
        "geometry_msgs/msg/TwistWithCovariance" => {
            "geometry_msgs/Twist twist\nfloat64[36] covariance\n"
        }
        "geometry_msgs/msg/Transform" => {
            "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
        }
        "geometry_msgs/msg/TransformStamped" => {
            "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n"
        }
        "sensor_msgs/msg/LaserScan" => concat!(
            "std_msgs/Header header\n",
            "float32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\n",
            "float32 time_increment\nfloat32 scan_time\n",
            "float32 range_min\nfloat32 range_max\n",
            "float32[] ranges\nfloat32[] intensities\n",
        ),
        "sensor_msgs/msg/CompressedImage" => {
            "std_msgs/Header header\nstring format\nuint8[] data\n"
        }
        "nav_msgs/msg/Odometry" => concat!(
            "std_msgs/Header header\nstring child_frame_id\n",
            "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
        ),
        "nav_msgs/msg/Path" => "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
        "tf2_msgs/msg/TFMessage" => "geometry_msgs/TransformStamped[] transforms\n",
        "visualization_msgs/msg/UVCoordinate" => "float32 u\nfloat32 v\n",
        "visualization_msgs/msg/MeshFile" => "string filename\nuint8[] data\n",
        "visualization_msgs/msg/MarkerArray" => "visualization_msgs/Marker[] markers\n",
        "visualization_msgs/msg/Marker" => concat!(
            "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\n",
            "int32 LINE_STRIP=4\nint32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\n",
            "int32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\n",
            "int32 TRIANGLE_LIST=11\n",
            "int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n",
            "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n",
            "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n",
            "builtin_interfaces/Duration lifetime\nbool frame_locked\n",
            "geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\n",
            "string texture_resource\nsensor_msgs/CompressedImage texture\n",
            "visualization_msgs/UVCoordinate[] uv_coordinates\n",
            "string text\nstring mesh_resource\nvisualization_msgs/MeshFile mesh_file\n",
            "bool mesh_use_embedded_materials\n",
        ),
        "diagnostic_msgs/msg/KeyValue" => "string key\nstring value\n",
        "diagnostic_msgs/msg/DiagnosticStatus" => concat!(
            "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\n",
            "byte level\nstring name\nstring message\nstring hardware_id\n",
            "diagnostic_msgs/KeyValue[] values\n",
        ),
        "diagnostic_msgs/msg/DiagnosticArray" => {
            "std_msgs/Header header\ndiagnostic_msgs/DiagnosticStatus[] status\n"
        }
        _ => return None,
    })
}

/// The types a definition's fields use (`pkg/msg/Type`), in field order. Constants and
/// primitive fields name none.
fn field_types(definition: &str) -> impl Iterator<Item = String> + '_ {
    definition.lines().filter_map(|line| {
        let line = line.split('#').next().unwrap_or("").trim();
        let (ty, rest) = line.split_once(' ')?;
        if rest.contains('=') {
            return None;
        }
        let base = ty.split('[').next().unwrap_or(ty);
        let (package, name) = base.split_once('/')?;
        Some(format!("{package}/msg/{name}"))
    })
}

/// The complete `ros2msg` schema of `type_name`, or `None` for a type not defined here (or
/// one of whose dependencies is not).
pub fn ros2msg(type_name: &str) -> Option<String> {
    let mut text = definition(type_name)?.to_owned();
    let mut done = vec![type_name.to_owned()];
    let mut pending: Vec<String> = field_types(definition(type_name)?).collect();
    pending.reverse();
    while let Some(dep) = pending.pop() {
        if done.contains(&dep) {
            continue;
        }
        let def = definition(&dep)?;
        text.push_str(&"=".repeat(80));
        text.push_str("\nMSG: ");
        text.push_str(&dep);
        text.push('\n');
        text.push_str(def);
        let mut inner: Vec<String> = field_types(def).collect();
        inner.reverse();
        pending.extend(inner);
        done.push(dep);
    }
    Some(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cdr::CdrMessage;
    use crate::{diagnostics, msgs, viz};

    /// Every message with a codec has a complete schema.
    #[test]
    fn every_codec_has_a_complete_schema() {
        for name in [
            msgs::LaserScan::TYPE_NAME,
            msgs::Odometry::TYPE_NAME,
            msgs::Twist::TYPE_NAME,
            msgs::TwistStamped::TYPE_NAME,
            msgs::PoseWithCovarianceStamped::TYPE_NAME,
            msgs::Empty::TYPE_NAME,
            viz::MarkerArray::TYPE_NAME,
            viz::Path::TYPE_NAME,
            viz::PoseStamped::TYPE_NAME,
            viz::TfMessage::TYPE_NAME,
            diagnostics::DiagnosticArray::TYPE_NAME,
        ] {
            let schema = ros2msg(name).unwrap_or_else(|| panic!("{name} has a schema"));
            // Each dependency once.
            let deps: Vec<&str> = schema
                .lines()
                .filter_map(|l| l.strip_prefix("MSG: "))
                .collect();
            let mut unique = deps.clone();
            unique.sort_unstable();
            unique.dedup();
            assert_eq!(deps.len(), unique.len(), "{name}: {deps:?}");
        }
    }

    #[test]
    fn a_schema_lists_its_dependencies_once_each_in_the_order_first_used() {
        let schema = ros2msg("nav_msgs/msg/Path").expect("defined");
        let deps: Vec<&str> = schema
            .lines()
            .filter_map(|l| l.strip_prefix("MSG: "))
            .collect();
        assert_eq!(
            deps,
            [
                "std_msgs/msg/Header",
                "builtin_interfaces/msg/Time",
                "geometry_msgs/msg/PoseStamped",
                "geometry_msgs/msg/Pose",
                "geometry_msgs/msg/Point",
                "geometry_msgs/msg/Quaternion",
            ]
        );
        assert!(schema.starts_with("std_msgs/Header header\n"));
        assert!(schema.contains(&format!("\n{}\nMSG: std_msgs/msg/Header\n", "=".repeat(80))));
        assert_eq!(ros2msg("nav_msgs/msg/Nothing"), None);
    }
}
