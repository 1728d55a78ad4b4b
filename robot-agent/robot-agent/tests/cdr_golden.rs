//! The CDR codec against golden vectors from an independent serializer (rosbags; see
//! `tests/data/cdr/generate.py`, `generate_localisation.py` and `generate_ros_user.py`). Each
//! case decodes the committed bytes, compares every field with the committed JSON, then
//! encodes the JSON's values and expects the same bytes.

use std::path::PathBuf;

use robot_agent::ros2::cdr::{CdrError, CdrMessage};
use robot_agent::ros2::diagnostics::{DiagnosticArray, DiagnosticStatus, KeyValue};
use robot_agent::ros2::msgs::{
    Empty, Header, LaserScan, Odometry, Point, Pose, PoseWithCovariance, PoseWithCovarianceStamped,
    Quaternion, Time, Twist, TwistStamped, TwistWithCovariance, Vector3,
};
use robot_agent::ros2::viz::{PoseStamped, TfMessage, Transform, TransformStamped};
use serde_json::Value;

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/cdr")
}

/// The case's bytes and its JSON `value`, after checking the JSON's type name and length.
fn load(case: &str, type_name: &str) -> (Vec<u8>, Value) {
    let dir = data_dir();
    let hex = std::fs::read_to_string(dir.join(format!("{case}.hex"))).expect("hex file");
    let digits: Vec<u8> = hex.bytes().filter(|b| !b.is_ascii_whitespace()).collect();
    assert_eq!(digits.len() % 2, 0, "{case}.hex has an odd digit count");
    let bytes: Vec<u8> = digits
        .chunks(2)
        .map(|pair| {
            let text = std::str::from_utf8(pair).expect("hex digits are ASCII");
            u8::from_str_radix(text, 16).expect("hex digit pair")
        })
        .collect();
    let json = std::fs::read_to_string(dir.join(format!("{case}.json"))).expect("json file");
    let doc: Value = serde_json::from_str(&json).expect("json parses");
    assert_eq!(doc["type"], type_name, "{case}: type");
    assert_eq!(
        doc["len"].as_u64(),
        Some(bytes.len() as u64),
        "{case}: length"
    );
    (bytes, doc["value"].clone())
}

/// Floats are stored as decimal strings (shortest round trip in their own width), parsed here
/// with Rust's correctly rounded parsers; "NaN", "inf", "-inf" included.
fn f32_of(v: &Value) -> f32 {
    v.as_str()
        .expect("float as string")
        .parse()
        .expect("f32 text")
}

fn f64_of(v: &Value) -> f64 {
    v.as_str()
        .expect("float as string")
        .parse()
        .expect("f64 text")
}

fn f32s_of(v: &Value) -> Vec<f32> {
    v.as_array().expect("array").iter().map(f32_of).collect()
}

fn f64_36_of(v: &Value) -> [f64; 36] {
    let values: Vec<f64> = v.as_array().expect("array").iter().map(f64_of).collect();
    values.try_into().expect("36 values")
}

fn header_of(v: &Value) -> Header {
    Header {
        stamp: Time {
            sec: i32::try_from(v["stamp"]["sec"].as_i64().expect("sec")).expect("sec fits"),
            nanosec: u32::try_from(v["stamp"]["nanosec"].as_u64().expect("nanosec"))
                .expect("nanosec fits"),
        },
        frame_id: v["frame_id"].as_str().expect("frame_id").to_owned(),
    }
}

fn vector3_of(v: &Value) -> Vector3 {
    Vector3 {
        x: f64_of(&v["x"]),
        y: f64_of(&v["y"]),
        z: f64_of(&v["z"]),
    }
}

fn twist_of(v: &Value) -> Twist {
    Twist {
        linear: vector3_of(&v["linear"]),
        angular: vector3_of(&v["angular"]),
    }
}

fn laser_scan_of(v: &Value) -> LaserScan {
    LaserScan {
        header: header_of(&v["header"]),
        angle_min: f32_of(&v["angle_min"]),
        angle_max: f32_of(&v["angle_max"]),
        angle_increment: f32_of(&v["angle_increment"]),
        time_increment: f32_of(&v["time_increment"]),
        scan_time: f32_of(&v["scan_time"]),
        range_min: f32_of(&v["range_min"]),
        range_max: f32_of(&v["range_max"]),
        ranges: f32s_of(&v["ranges"]),
        intensities: f32s_of(&v["intensities"]),
    }
}

fn pose_with_covariance_of(v: &Value) -> PoseWithCovariance {
    let pose = &v["pose"];
    PoseWithCovariance {
        pose: Pose {
            position: Point {
                x: f64_of(&pose["position"]["x"]),
                y: f64_of(&pose["position"]["y"]),
                z: f64_of(&pose["position"]["z"]),
            },
            orientation: Quaternion {
                x: f64_of(&pose["orientation"]["x"]),
                y: f64_of(&pose["orientation"]["y"]),
                z: f64_of(&pose["orientation"]["z"]),
                w: f64_of(&pose["orientation"]["w"]),
            },
        },
        covariance: f64_36_of(&v["covariance"]),
    }
}

fn odometry_of(v: &Value) -> Odometry {
    Odometry {
        header: header_of(&v["header"]),
        child_frame_id: v["child_frame_id"].as_str().expect("child").to_owned(),
        pose: pose_with_covariance_of(&v["pose"]),
        twist: TwistWithCovariance {
            twist: twist_of(&v["twist"]["twist"]),
            covariance: f64_36_of(&v["twist"]["covariance"]),
        },
    }
}

fn twist_stamped_of(v: &Value) -> TwistStamped {
    TwistStamped {
        header: header_of(&v["header"]),
        twist: twist_of(&v["twist"]),
    }
}

// Field-by-field comparison, floats by bit pattern so NaN, -0.0 and the last ulp all count.

fn same_f32(a: f32, b: f32, field: &str) {
    assert_eq!(a.to_bits(), b.to_bits(), "{field}: {a} vs {b}");
}

fn same_f64(a: f64, b: f64, field: &str) {
    assert_eq!(a.to_bits(), b.to_bits(), "{field}: {a} vs {b}");
}

fn same_f32s(a: &[f32], b: &[f32], field: &str) {
    assert_eq!(a.len(), b.len(), "{field}: length");
    for (i, (&x, &y)) in a.iter().zip(b).enumerate() {
        same_f32(x, y, &format!("{field}[{i}]"));
    }
}

fn same_f64s(a: &[f64], b: &[f64], field: &str) {
    assert_eq!(a.len(), b.len(), "{field}: length");
    for (i, (&x, &y)) in a.iter().zip(b).enumerate() {
        same_f64(x, y, &format!("{field}[{i}]"));
    }
}

fn same_header(a: &Header, b: &Header, field: &str) {
    assert_eq!(a.stamp.sec, b.stamp.sec, "{field}.stamp.sec");
    assert_eq!(a.stamp.nanosec, b.stamp.nanosec, "{field}.stamp.nanosec");
    assert_eq!(a.frame_id, b.frame_id, "{field}.frame_id");
}

fn same_vector3(a: &Vector3, b: &Vector3, field: &str) {
    same_f64(a.x, b.x, &format!("{field}.x"));
    same_f64(a.y, b.y, &format!("{field}.y"));
    same_f64(a.z, b.z, &format!("{field}.z"));
}

fn same_twist(a: &Twist, b: &Twist, field: &str) {
    same_vector3(&a.linear, &b.linear, &format!("{field}linear"));
    same_vector3(&a.angular, &b.angular, &format!("{field}angular"));
}

fn check_laser_scan(case: &str) {
    let (bytes, value) = load(case, "sensor_msgs/msg/LaserScan");
    let expected = laser_scan_of(&value);
    let got = LaserScan::decode(&bytes).expect("golden scan decodes");
    same_header(&got.header, &expected.header, "header");
    same_f32(got.angle_min, expected.angle_min, "angle_min");
    same_f32(got.angle_max, expected.angle_max, "angle_max");
    same_f32(
        got.angle_increment,
        expected.angle_increment,
        "angle_increment",
    );
    same_f32(
        got.time_increment,
        expected.time_increment,
        "time_increment",
    );
    same_f32(got.scan_time, expected.scan_time, "scan_time");
    same_f32(got.range_min, expected.range_min, "range_min");
    same_f32(got.range_max, expected.range_max, "range_max");
    same_f32s(&got.ranges, &expected.ranges, "ranges");
    same_f32s(&got.intensities, &expected.intensities, "intensities");
    assert_eq!(expected.encode(), bytes, "{case}: encoded bytes");
}

fn check_twist_stamped(case: &str) {
    let (bytes, value) = load(case, "geometry_msgs/msg/TwistStamped");
    let expected = twist_stamped_of(&value);
    let got = TwistStamped::decode(&bytes).expect("golden TwistStamped decodes");
    same_header(&got.header, &expected.header, "header");
    same_twist(&got.twist, &expected.twist, "twist.");
    assert_eq!(expected.encode(), bytes, "{case}: encoded bytes");
}

#[test]
fn lds01_scan_with_zero_gaps() {
    check_laser_scan("laser_scan_lds01");
    let (bytes, _) = load("laser_scan_lds01", "sensor_msgs/msg/LaserScan");
    let scan = LaserScan::decode(&bytes).expect("decodes");
    assert_eq!(scan.ranges.len(), 360);
    assert_eq!(scan.intensities.len(), 360);
    assert!(scan.ranges.contains(&0.0), "the vector has no-echo beams");
}

#[test]
fn five_beam_scan_with_nan_and_no_intensities() {
    check_laser_scan("laser_scan_nan5");
    let (bytes, _) = load("laser_scan_nan5", "sensor_msgs/msg/LaserScan");
    let scan = LaserScan::decode(&bytes).expect("decodes");
    assert_eq!(scan.ranges.iter().filter(|r| r.is_nan()).count(), 2);
    assert!(scan.intensities.is_empty());
}

fn same_pose_with_covariance(got: &PoseWithCovariance, expected: &PoseWithCovariance) {
    let (p, e) = (&got.pose, &expected.pose);
    same_f64(p.position.x, e.position.x, "pose.pose.position.x");
    same_f64(p.position.y, e.position.y, "pose.pose.position.y");
    same_f64(p.position.z, e.position.z, "pose.pose.position.z");
    same_f64(p.orientation.x, e.orientation.x, "pose.pose.orientation.x");
    same_f64(p.orientation.y, e.orientation.y, "pose.pose.orientation.y");
    same_f64(p.orientation.z, e.orientation.z, "pose.pose.orientation.z");
    same_f64(p.orientation.w, e.orientation.w, "pose.pose.orientation.w");
    same_f64s(&got.covariance, &expected.covariance, "pose.covariance");
}

/// AMCL's `amcl_pose` in the `map` frame (no padding before the pose) and a namespaced frame
/// (two pad bytes), from `generate_localisation.py`.
#[test]
fn poses_with_covariance_stamped_as_amcl_publishes_them() {
    for case in [
        "pose_with_covariance_stamped_amcl",
        "pose_with_covariance_stamped_namespaced",
    ] {
        let (bytes, value) = load(case, PoseWithCovarianceStamped::TYPE_NAME);
        let expected = PoseWithCovarianceStamped {
            header: header_of(&value["header"]),
            pose: pose_with_covariance_of(&value["pose"]),
        };
        let got = PoseWithCovarianceStamped::decode(&bytes).expect("golden bytes decode");
        same_header(&got.header, &expected.header, "header");
        same_pose_with_covariance(&got.pose, &expected.pose);
        assert_eq!(expected.encode(), bytes, "{case}: encoded bytes");
        let cut = bytes.get(..bytes.len() - 1).expect("not empty");
        assert!(
            PoseWithCovarianceStamped::decode(cut).is_err(),
            "{case}: a truncated message decodes"
        );
    }
}

#[test]
fn odometry_with_rotation_and_covariance() {
    let (bytes, value) = load("odometry", "nav_msgs/msg/Odometry");
    let expected = odometry_of(&value);
    let got = Odometry::decode(&bytes).expect("golden Odometry decodes");
    same_header(&got.header, &expected.header, "header");
    assert_eq!(
        got.child_frame_id, expected.child_frame_id,
        "child_frame_id"
    );
    same_pose_with_covariance(&got.pose, &expected.pose);
    same_twist(&got.twist.twist, &expected.twist.twist, "twist.twist.");
    same_f64s(
        &got.twist.covariance,
        &expected.twist.covariance,
        "twist.covariance",
    );
    assert_eq!(expected.encode(), bytes, "odometry: encoded bytes");
}

#[test]
fn twist() {
    let (bytes, value) = load("twist", "geometry_msgs/msg/Twist");
    let expected = twist_of(&value);
    let got = Twist::decode(&bytes).expect("golden Twist decodes");
    same_twist(&got, &expected, "");
    assert_eq!(expected.encode(), bytes, "twist: encoded bytes");
}

#[test]
fn twist_stamped_with_empty_frame() {
    check_twist_stamped("twist_stamped_empty_frame");
}

#[test]
fn twist_stamped_with_frame() {
    check_twist_stamped("twist_stamped_base_link");
}

/// Each golden payload with its first byte pair changed to big-endian CDR is refused by name,
/// and every truncation of it is refused without a panic.
#[test]
fn golden_payloads_mangled() {
    for (case, ty) in [
        ("laser_scan_lds01", LaserScan::TYPE_NAME),
        ("odometry", Odometry::TYPE_NAME),
        ("twist", Twist::TYPE_NAME),
        ("twist_stamped_base_link", TwistStamped::TYPE_NAME),
    ] {
        let (mut bytes, _) = load(case, ty);
        for cut in 0..bytes.len() {
            let prefix = bytes.get(..cut).expect("in range");
            let refused = match ty {
                "sensor_msgs/msg/LaserScan" => LaserScan::decode(prefix).is_err(),
                "nav_msgs/msg/Odometry" => Odometry::decode(prefix).is_err(),
                "geometry_msgs/msg/Twist" => Twist::decode(prefix).is_err(),
                _ => TwistStamped::decode(prefix).is_err(),
            };
            assert!(refused, "{case}: {cut}-byte prefix accepted");
        }
        if let Some(id) = bytes.get_mut(1) {
            *id = 0;
        }
        let err = Twist::decode(&bytes).expect_err("big-endian refused");
        assert!(err.to_string().contains("big-endian"), "{err}");
    }
}

// What a ROS user's graph sends the agent and gets from it: TFMessage, PoseStamped (RViz's
// goals), Empty (cancels) and DiagnosticArray (`generate_ros_user.py`).

fn string_of(v: &Value) -> String {
    v.as_str().expect("a string").to_owned()
}

fn array_of(v: &Value) -> &[Value] {
    v.as_array().expect("an array")
}

fn quaternion_of(v: &Value) -> Quaternion {
    Quaternion {
        x: f64_of(&v["x"]),
        y: f64_of(&v["y"]),
        z: f64_of(&v["z"]),
        w: f64_of(&v["w"]),
    }
}

fn pose_of(v: &Value) -> Pose {
    let p = vector3_of(&v["position"]);
    Pose {
        position: Point {
            x: p.x,
            y: p.y,
            z: p.z,
        },
        orientation: quaternion_of(&v["orientation"]),
    }
}

fn tf_message_of(v: &Value) -> TfMessage {
    TfMessage {
        transforms: array_of(&v["transforms"])
            .iter()
            .map(|t| TransformStamped {
                header: header_of(&t["header"]),
                child_frame_id: string_of(&t["child_frame_id"]),
                transform: Transform {
                    translation: vector3_of(&t["transform"]["translation"]),
                    rotation: quaternion_of(&t["transform"]["rotation"]),
                },
            })
            .collect(),
    }
}

fn pose_stamped_of(v: &Value) -> PoseStamped {
    PoseStamped {
        header: header_of(&v["header"]),
        pose: pose_of(&v["pose"]),
    }
}

fn diagnostic_array_of(v: &Value) -> DiagnosticArray {
    DiagnosticArray {
        header: header_of(&v["header"]),
        status: array_of(&v["status"])
            .iter()
            .map(|s| DiagnosticStatus {
                level: u8::try_from(s["level"].as_u64().expect("level")).expect("level fits"),
                name: string_of(&s["name"]),
                message: string_of(&s["message"]),
                hardware_id: string_of(&s["hardware_id"]),
                values: array_of(&s["values"])
                    .iter()
                    .map(|kv| KeyValue {
                        key: string_of(&kv["key"]),
                        value: string_of(&kv["value"]),
                    })
                    .collect(),
            })
            .collect(),
    }
}

// Field-by-field comparison, floats by bit pattern so -0.0 and the last ulp count.

fn same_quaternion(a: &Quaternion, b: &Quaternion, field: &str) {
    same_f64(a.x, b.x, &format!("{field}.x"));
    same_f64(a.y, b.y, &format!("{field}.y"));
    same_f64(a.z, b.z, &format!("{field}.z"));
    same_f64(a.w, b.w, &format!("{field}.w"));
}

fn same_pose(a: &Pose, b: &Pose, field: &str) {
    same_f64(a.position.x, b.position.x, &format!("{field}.position.x"));
    same_f64(a.position.y, b.position.y, &format!("{field}.position.y"));
    same_f64(a.position.z, b.position.z, &format!("{field}.position.z"));
    same_quaternion(
        &a.orientation,
        &b.orientation,
        &format!("{field}.orientation"),
    );
}

/// Every strict prefix of a golden payload is refused (none panics).
fn prefixes_refused<M: CdrMessage>(case: &str, bytes: &[u8]) {
    for cut in 0..bytes.len() {
        let prefix = bytes.get(..cut).expect("in range");
        assert!(
            M::decode(prefix).is_err(),
            "{case}: {cut}-byte prefix accepted"
        );
    }
}

fn check_tf_message(case: &str) -> TfMessage {
    let (bytes, value) = load(case, TfMessage::TYPE_NAME);
    let expected = tf_message_of(&value);
    let got = TfMessage::decode(&bytes).expect("golden TFMessage decodes");
    assert_eq!(got.transforms.len(), expected.transforms.len(), "{case}");
    for (i, (g, e)) in got.transforms.iter().zip(&expected.transforms).enumerate() {
        same_header(&g.header, &e.header, &format!("transforms[{i}].header"));
        assert_eq!(
            g.child_frame_id, e.child_frame_id,
            "transforms[{i}].child_frame_id"
        );
        same_vector3(
            &g.transform.translation,
            &e.transform.translation,
            &format!("transforms[{i}].transform.translation"),
        );
        same_quaternion(
            &g.transform.rotation,
            &e.transform.rotation,
            &format!("transforms[{i}].transform.rotation"),
        );
    }
    assert_eq!(expected.encode(), bytes, "{case}: encoded bytes");
    prefixes_refused::<TfMessage>(case, &bytes);
    got
}

fn check_pose_stamped(case: &str) -> PoseStamped {
    let (bytes, value) = load(case, PoseStamped::TYPE_NAME);
    let expected = pose_stamped_of(&value);
    let got = PoseStamped::decode(&bytes).expect("golden PoseStamped decodes");
    same_header(&got.header, &expected.header, "header");
    same_pose(&got.pose, &expected.pose, "pose");
    assert_eq!(expected.encode(), bytes, "{case}: encoded bytes");
    prefixes_refused::<PoseStamped>(case, &bytes);
    got
}

fn check_diagnostic_array(case: &str) -> DiagnosticArray {
    let (bytes, value) = load(case, DiagnosticArray::TYPE_NAME);
    let expected = diagnostic_array_of(&value);
    let got = DiagnosticArray::decode(&bytes).expect("golden DiagnosticArray decodes");
    same_header(&got.header, &expected.header, "header");
    assert_eq!(got.status.len(), expected.status.len(), "{case}: status");
    for (i, (g, e)) in got.status.iter().zip(&expected.status).enumerate() {
        assert_eq!(g.level, e.level, "status[{i}].level");
        assert_eq!(g.name, e.name, "status[{i}].name");
        assert_eq!(g.message, e.message, "status[{i}].message");
        assert_eq!(g.hardware_id, e.hardware_id, "status[{i}].hardware_id");
        assert_eq!(g.values.len(), e.values.len(), "status[{i}].values");
        for (j, (gv, ev)) in g.values.iter().zip(&e.values).enumerate() {
            assert_eq!(gv.key, ev.key, "status[{i}].values[{j}].key");
            assert_eq!(gv.value, ev.value, "status[{i}].values[{j}].value");
        }
    }
    assert_eq!(expected.encode(), bytes, "{case}: encoded bytes");
    prefixes_refused::<DiagnosticArray>(case, &bytes);
    got
}

/// AMCL's map->odom: `odom` (5 bytes with its NUL) leaves 3 pad bytes before the f64s.
#[test]
fn tf_map_odom() {
    let tf = check_tf_message("tf_map_odom");
    let [t] = tf.transforms.as_slice() else {
        panic!("one transform: {tf:?}");
    };
    assert_eq!(
        (t.header.frame_id.as_str(), t.child_frame_id.as_str()),
        ("map", "odom")
    );
    assert!(t.transform.rotation.z != 0.0, "a yawed correction");
}

/// robot_state_publisher's /tf_static for a Burger: three fixed joints, frames of odd lengths.
#[test]
fn tf_static_tb3() {
    let tf = check_tf_message("tf_static_tb3");
    let children: Vec<&str> = tf
        .transforms
        .iter()
        .map(|t| t.child_frame_id.as_str())
        .collect();
    assert_eq!(children, ["base_link", "base_scan", "caster_back_link"]);
    let scan = &tf.transforms[1].transform.translation;
    assert_eq!((scan.x, scan.z), (-0.032, 0.172), "base_link->base_scan");
}

/// RViz's "2D Goal Pose": `map` (no padding before the pose), on the ground, yaw only.
#[test]
fn pose_stamped_rviz_goal() {
    let goal = check_pose_stamped("pose_stamped_rviz_goal");
    assert_eq!(goal.header.frame_id, "map");
    let q = goal.pose.orientation;
    assert_eq!((goal.pose.position.z, q.x, q.y), (0.0, 0.0, 0.0));
}

/// A namespaced odom frame: 11 bytes with its NUL, 1 pad byte before the pose.
#[test]
fn pose_stamped_odom_namespaced() {
    let pose = check_pose_stamped("pose_stamped_odom_namespaced");
    assert_eq!(pose.header.frame_id, "tb3_1/odom");
}

/// Two statuses (OK and WARN), an empty header frame and an empty value.
#[test]
fn diagnostic_array_agent() {
    let array = check_diagnostic_array("diagnostic_array_agent");
    let levels: Vec<u8> = array.status.iter().map(|s| s.level).collect();
    assert_eq!(levels, [DiagnosticStatus::OK, DiagnosticStatus::WARN]);
    assert!(array.header.frame_id.is_empty());
    assert!(array
        .status
        .iter()
        .flat_map(|s| &s.values)
        .any(|kv| kv.value.is_empty()));
}

#[test]
fn diagnostic_array_empty() {
    let array = check_diagnostic_array("diagnostic_array_empty");
    assert!(array.status.is_empty());
}

/// std_msgs/Empty is one byte after the header, the IDL's
/// `structure_needs_at_least_one_member`; without it the payload is refused, as rosbags
/// refuses it.
#[test]
fn empty() {
    let (bytes, value) = load("empty", Empty::TYPE_NAME);
    assert_eq!(bytes, [0, 1, 0, 0, 0]);
    let expected = Empty {
        structure_needs_at_least_one_member: u8::try_from(
            value["structure_needs_at_least_one_member"]
                .as_u64()
                .expect("the member"),
        )
        .expect("fits a byte"),
    };
    assert_eq!(Empty::decode(&bytes), Ok(expected));
    assert_eq!(expected.encode(), bytes);
    assert!(matches!(
        Empty::decode(&bytes[..4]),
        Err(CdrError::Truncated {
            field: "structure_needs_at_least_one_member",
            ..
        })
    ));
}
