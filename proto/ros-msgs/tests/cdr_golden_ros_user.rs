//! The codecs of TFMessage, PoseStamped, DiagnosticArray and Empty against golden vectors from
//! an independent serializer (rosbags; see `generate_ros_user.py` next to the vectors). Each
//! case decodes the committed bytes, compares every field with the committed JSON, then
//! encodes the JSON's values and expects the same bytes.
//!
//! The vectors live in robot-agent's `tests/data/cdr/`, with the other golden CDR vectors
//! (one folder, one set of generators and one file layout for all of them), although these
//! codecs and their tests are this crate's.

use std::path::PathBuf;

use ros_msgs::cdr::{CdrError, CdrMessage};
use ros_msgs::diagnostics::{DiagnosticArray, DiagnosticStatus, KeyValue};
use ros_msgs::msgs::{Empty, Header, Point, Pose, Quaternion, Time, Vector3};
use ros_msgs::viz::{PoseStamped, TfMessage, Transform, TransformStamped};
use serde_json::Value;

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../robot-agent/robot-agent/tests/data/cdr")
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

/// Floats are stored as decimal strings (shortest round trip), parsed here with Rust's
/// correctly rounded parser.
fn f64_of(v: &Value) -> f64 {
    v.as_str()
        .expect("float as string")
        .parse()
        .expect("f64 text")
}

fn string_of(v: &Value) -> String {
    v.as_str().expect("a string").to_owned()
}

fn array_of(v: &Value) -> &[Value] {
    v.as_array().expect("an array")
}

fn header_of(v: &Value) -> Header {
    Header {
        stamp: Time {
            sec: i32::try_from(v["stamp"]["sec"].as_i64().expect("sec")).expect("sec fits"),
            nanosec: u32::try_from(v["stamp"]["nanosec"].as_u64().expect("nanosec"))
                .expect("nanosec fits"),
        },
        frame_id: string_of(&v["frame_id"]),
    }
}

fn vector3_of(v: &Value) -> Vector3 {
    Vector3 {
        x: f64_of(&v["x"]),
        y: f64_of(&v["y"]),
        z: f64_of(&v["z"]),
    }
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

fn same_f64(a: f64, b: f64, field: &str) {
    assert_eq!(a.to_bits(), b.to_bits(), "{field}: {a} vs {b}");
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
