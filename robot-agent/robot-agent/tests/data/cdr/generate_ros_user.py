#!/usr/bin/env python3
"""Golden CDR vectors for the messages a ROS 2 user sees next to the agent, made by rosbags as
generate.py's are.

`tf2_msgs/msg/TFMessage` (AMCL's map->odom on /tf, robot_state_publisher's /tf_static),
`geometry_msgs/msg/PoseStamped` (RViz's "2D Goal Pose"), `diagnostic_msgs/msg/DiagnosticArray`
(/diagnostics) and `std_msgs/msg/Empty`. The cases, the file layout (`<case>.hex`,
`<case>.json`) and the float text are generate.py's, whose helpers this script imports. The
Rust tests that read them are `tests/cdr_golden.rs`'s, beside the other vectors' tests.

It also writes `type_hashes_ros_user.json`: the RIHS01 hash rosbags computes for each of the
four types on Jazzy (checked by `jazzy_table_matches_rosbags` in src/ros2/graph.rs).

Regenerate (from this folder; the Rust tests read only the committed files, CI has no Python):

    python3 -m venv /tmp/rosbags-venv
    /tmp/rosbags-venv/bin/pip install rosbags==0.11.9 numpy
    /tmp/rosbags-venv/bin/python generate_ros_user.py

The script deserializes every vector back with rosbags and checks the round trip.
"""

import json
import math

import numpy as np

from generate import HERE, TS, T, Header, Point, Pose, Quaternion, Time, Vector3
from generate import to_json

Transform = T["geometry_msgs/msg/Transform"]
TransformStamped = T["geometry_msgs/msg/TransformStamped"]
TFMessage = T["tf2_msgs/msg/TFMessage"]
PoseStamped = T["geometry_msgs/msg/PoseStamped"]
KeyValue = T["diagnostic_msgs/msg/KeyValue"]
DiagnosticStatus = T["diagnostic_msgs/msg/DiagnosticStatus"]
DiagnosticArray = T["diagnostic_msgs/msg/DiagnosticArray"]
Empty = T["std_msgs/msg/Empty"]


def yawed(yaw):
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def rolled(roll):
    return Quaternion(x=math.sin(roll / 2), y=0.0, z=0.0, w=math.cos(roll / 2))


def tf_map_odom():
    """AMCL's map->odom: stamped with the scan's time plus its transform_tolerance, a small
    drift correction (`map` is 4 bytes with its NUL, `odom` 5: 3 pad bytes before the f64s)."""
    return TFMessage(
        transforms=[
            TransformStamped(
                header=Header(stamp=Time(sec=1765800004, nanosec=250000000), frame_id="map"),
                child_frame_id="odom",
                transform=Transform(
                    translation=Vector3(x=0.0432, y=-0.0178, z=0.0),
                    rotation=yawed(-0.4137),
                ),
            )
        ]
    )


def tf_static_tb3():
    """robot_state_publisher's /tf_static for a TurtleBot3 Burger (turtlebot3_burger.urdf),
    every transform with the same start-up stamp. Frames of 15, 10 and 17 bytes with their
    NUL, so the field after a frame follows 1, 2 or 3 pad bytes.

    The third transform is the caster: the wheel joints are `continuous`, so
    robot_state_publisher sends them on /tf with the joint angle, not on /tf_static; the
    caster's fixed joint has the wheels' rpy (-1.57 0 0), a rotation about x."""

    def fixed(parent, child, x, y, z, rotation):
        return TransformStamped(
            header=Header(stamp=Time(sec=1765799990, nanosec=123456000), frame_id=parent),
            child_frame_id=child,
            transform=Transform(translation=Vector3(x=x, y=y, z=z), rotation=rotation),
        )

    return TFMessage(
        transforms=[
            fixed("base_footprint", "base_link", 0.0, 0.0, 0.010, yawed(0.0)),
            fixed("base_link", "base_scan", -0.032, 0.0, 0.172, yawed(0.0)),
            fixed("base_link", "caster_back_link", -0.081, 0.0, -0.004, rolled(-1.57)),
        ]
    )


def pose_stamped_rviz_goal():
    """RViz's "2D Goal Pose": the fixed frame `map`, the clicked point on the ground (Ogre
    floats, widened to f64), z 0, the dragged heading as a yaw-only quaternion."""
    x, y = float(np.float32(1.9827)), float(np.float32(-0.4875))
    return PoseStamped(
        header=Header(stamp=Time(sec=1765800005, nanosec=987654321), frame_id="map"),
        pose=Pose(position=Point(x=x, y=y, z=0.0), orientation=yawed(2.3562)),
    )


def pose_stamped_odom_namespaced():
    """A namespaced odom frame (11 bytes with its NUL: 1 pad byte before the f64s)."""
    return PoseStamped(
        header=Header(stamp=Time(sec=-3, nanosec=1), frame_id="tb3_1/odom"),
        pose=Pose(
            position=Point(x=-12.75, y=0.3, z=1e-12),
            orientation=Quaternion(x=0.0, y=0.0, z=-0.28, w=math.sqrt(1 - 0.28**2)),
        ),
    )


def diagnostic_array_agent():
    """Two statuses as diagnostic_updater publishes them: an empty header frame, levels OK and
    WARN, key/values with one empty value; the second level byte follows an unaligned
    string end, so the padding after it varies."""
    return DiagnosticArray(
        header=Header(stamp=Time(sec=1765800006, nanosec=500), frame_id=""),
        status=[
            DiagnosticStatus(
                level=DiagnosticStatus.OK,
                name="robot_agent: planner",
                message="QP solved",
                hardware_id="tb3_1",
                values=[
                    KeyValue(key="solve_ms", value="1.27"),
                    KeyValue(key="active_constraints", value="3"),
                    KeyValue(key="h_min_m", value="0.184"),
                ],
            ),
            DiagnosticStatus(
                level=DiagnosticStatus.WARN,
                name="robot_agent: lidar",
                message="scan late",
                hardware_id="LDS-02",
                values=[
                    KeyValue(key="scan_age_ms", value="212"),
                    KeyValue(key="last_error", value=""),
                ],
            ),
        ],
    )


def diagnostic_array_empty():
    return DiagnosticArray(
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""),
        status=[],
    )


def empty():
    """No fields in the .msg, but the IDL gives it one `uint8
    structure_needs_at_least_one_member`, which rosbags serializes: one byte."""
    return Empty()


CASES = {
    "tf_map_odom": ("tf2_msgs/msg/TFMessage", tf_map_odom),
    "tf_static_tb3": ("tf2_msgs/msg/TFMessage", tf_static_tb3),
    "pose_stamped_rviz_goal": ("geometry_msgs/msg/PoseStamped", pose_stamped_rviz_goal),
    "pose_stamped_odom_namespaced": (
        "geometry_msgs/msg/PoseStamped",
        pose_stamped_odom_namespaced,
    ),
    "diagnostic_array_agent": ("diagnostic_msgs/msg/DiagnosticArray", diagnostic_array_agent),
    "diagnostic_array_empty": ("diagnostic_msgs/msg/DiagnosticArray", diagnostic_array_empty),
    "empty": ("std_msgs/msg/Empty", empty),
}

HASHED_TYPES = [
    "geometry_msgs/msg/PoseStamped",
    "tf2_msgs/msg/TFMessage",
    "diagnostic_msgs/msg/DiagnosticArray",
    "std_msgs/msg/Empty",
]


def write_type_hashes():
    """RIHS01 hashes for Stores.ROS2_JAZZY, one per type, into type_hashes_ros_user.json."""
    hashes = {name: TS.hash_rihs01(name) for name in HASHED_TYPES}
    for name, digest in hashes.items():
        assert digest.startswith("RIHS01_") and len(digest) == 7 + 64, (name, digest)
        print(f"{name}: {digest}")
    doc = {"store": "ROS2_JAZZY", "rosbags": "0.11.9", "hashes": hashes}
    (HERE / "type_hashes_ros_user.json").write_text(json.dumps(doc, indent=1) + "\n")


def main():
    write_type_hashes()
    for case, (msgtype, build) in CASES.items():
        msg = build()
        raw = bytes(TS.serialize_cdr(msg, msgtype))
        back = TS.deserialize_cdr(raw, msgtype)
        assert bytes(TS.serialize_cdr(back, msgtype)) == raw, case
        assert to_json(back) == to_json(msg), case
        lines = [raw[i : i + 32].hex() for i in range(0, len(raw), 32)]
        (HERE / f"{case}.hex").write_text("\n".join(lines) + "\n")
        doc = {"type": msgtype, "len": len(raw), "value": to_json(msg)}
        (HERE / f"{case}.json").write_text(json.dumps(doc, indent=1) + "\n")
        print(f"{case}: {msgtype}, {len(raw)} bytes")


if __name__ == "__main__":
    main()
