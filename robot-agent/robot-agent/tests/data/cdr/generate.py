#!/usr/bin/env python3
"""Golden CDR vectors for robot-agent's ROS 2 codec, made by an independent implementation.

The bytes come from rosbags' typestore (`serialize_cdr`, XCDR1 little-endian with the 4-byte
encapsulation header), so the Rust codec is checked against a serializer that shares no code
with it. Each case is written as `<case>.hex` (the serialized message, 32 bytes a line) and
`<case>.json` (the ROS type name, the byte count and every field value; floats as strings,
see float_text).

Regenerate (from this folder; the Rust tests read only the committed files, CI has no Python):

    python3 -m venv /tmp/rosbags-venv
    /tmp/rosbags-venv/bin/pip install rosbags==0.11.9 numpy
    /tmp/rosbags-venv/bin/python generate.py

The script also deserializes every vector back with rosbags and checks the round trip.

It also writes `type_hashes.json`: the RIHS01 type hash rosbags computes (`hash_rihs01`) for
each message type the agent speaks, on Jazzy. rmw_zenoh puts this hash in every data key, so
the Rust table in `src/ros2/graph.rs` is checked against this file.
"""

import json
import math
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore

HERE = Path(__file__).resolve().parent
TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types

Time = T["builtin_interfaces/msg/Time"]
Header = T["std_msgs/msg/Header"]
LaserScan = T["sensor_msgs/msg/LaserScan"]
Odometry = T["nav_msgs/msg/Odometry"]
Point = T["geometry_msgs/msg/Point"]
Quaternion = T["geometry_msgs/msg/Quaternion"]
Pose = T["geometry_msgs/msg/Pose"]
PoseWithCovariance = T["geometry_msgs/msg/PoseWithCovariance"]
Vector3 = T["geometry_msgs/msg/Vector3"]
Twist = T["geometry_msgs/msg/Twist"]
TwistWithCovariance = T["geometry_msgs/msg/TwistWithCovariance"]
TwistStamped = T["geometry_msgs/msg/TwistStamped"]


def lds01_scan():
    """360 beams as hls_lfcd_lds_driver publishes them: 0.0 where there was no echo."""
    inc = np.float32(2.0 * math.pi / 360.0)
    time_inc = np.float32(1.0 / (300.0 * 6.0))
    rng = np.random.default_rng(13)
    ranges = rng.uniform(0.12, 3.5, 360).astype(np.float32)
    ranges[rng.random(360) < 0.15] = 0.0
    ranges[100:120] = 0.0
    intensities = rng.integers(0, 4000, 360).astype(np.float32)
    return LaserScan(
        header=Header(stamp=Time(sec=1765800000, nanosec=123456789), frame_id="base_scan"),
        angle_min=np.float32(0.0),
        angle_max=np.float32(2.0 * math.pi) - inc,
        angle_increment=inc,
        time_increment=time_inc,
        scan_time=np.float32(360.0) * time_inc,
        range_min=np.float32(0.12),
        range_max=np.float32(3.5),
        ranges=ranges,
        intensities=intensities,
    )


def lds02_scan():
    """5 beams, NaN for empty bins, no intensities, odd angles and an odd frame length."""
    return LaserScan(
        header=Header(stamp=Time(sec=-2, nanosec=999999999), frame_id="tb3_1/base_scan"),
        angle_min=np.float32(-0.1),
        angle_max=np.float32(0.1),
        angle_increment=np.float32(0.05),
        time_increment=np.float32(0.0),
        scan_time=np.float32(0.2),
        range_min=np.float32(0.0),
        range_max=np.float32(100.0),
        ranges=np.array([0.5, math.nan, 1.25, math.nan, 7.9], dtype=np.float32),
        intensities=np.array([], dtype=np.float32),
    )


def odometry():
    """A tilted, yawed orientation and dense covariances so every slot is distinguishable."""
    roll, pitch, yaw = 0.01, -0.02, 2.5
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q = Quaternion(
        x=sr * cp * cy - cr * sp * sy,
        y=cr * sp * cy + sr * cp * sy,
        z=cr * cp * sy - sr * sp * cy,
        w=cr * cp * cy + sr * sp * sy,
    )
    pose_cov = np.array([(i + 1) * 0.001 if i % 7 == 0 else -i * 1e-6 for i in range(36)])
    twist_cov = np.array([1e-300 * i if i % 2 else 0.5 * i for i in range(36)])
    return Odometry(
        header=Header(stamp=Time(sec=1765800001, nanosec=5), frame_id="odom"),
        child_frame_id="base_footprint",
        pose=PoseWithCovariance(
            pose=Pose(position=Point(x=1.2345, y=-6.789, z=0.0), orientation=q),
            covariance=pose_cov,
        ),
        twist=TwistWithCovariance(
            twist=Twist(
                linear=Vector3(x=0.21, y=0.0, z=-0.0),
                angular=Vector3(x=0.0, y=0.0, z=-2.63),
            ),
            covariance=twist_cov,
        ),
    )


def twist():
    return Twist(linear=Vector3(x=0.22, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=-2.84))


def twist_stamped_empty_frame():
    """turtlebot3_node ignores the header; an empty frame gives 3 pad bytes before the f64s."""
    return TwistStamped(
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""),
        twist=Twist(linear=Vector3(x=0.1, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=0.5)),
    )


def twist_stamped_base_link():
    return TwistStamped(
        header=Header(stamp=Time(sec=1765800002, nanosec=500000000), frame_id="base_link"),
        twist=Twist(
            linear=Vector3(x=-0.05, y=1e-9, z=3.0),
            angular=Vector3(x=-1.0, y=2.0, z=math.pi),
        ),
    )


CASES = {
    "laser_scan_lds01": ("sensor_msgs/msg/LaserScan", lds01_scan),
    "laser_scan_nan5": ("sensor_msgs/msg/LaserScan", lds02_scan),
    "odometry": ("nav_msgs/msg/Odometry", odometry),
    "twist": ("geometry_msgs/msg/Twist", twist),
    "twist_stamped_empty_frame": ("geometry_msgs/msg/TwistStamped", twist_stamped_empty_frame),
    "twist_stamped_base_link": ("geometry_msgs/msg/TwistStamped", twist_stamped_base_link),
}


def float_text(value):
    """A float as the shortest decimal that parses back to the same value in its own width.

    Written as a string, not a JSON number, so the reader parses it with a correctly rounded
    parser of the right width; NaN and infinities become "NaN", "inf" and "-inf".
    """
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, np.float32):
        return str(value)
    return repr(float(value))


def to_json(value):
    """Field values as JSON: integers and strings as themselves, floats through float_text,
    messages as objects and sequences as arrays."""
    if hasattr(value, "__msgtype__"):
        # The fields as the type's definition lists them: rosbags' dataclasses also hold
        # `__msgtype__` and the type's constants (DiagnosticStatus.OK, ...) as fields.
        _, fields = TS.fielddefs[value.__msgtype__]
        return {name: to_json(getattr(value, name)) for name, _ in fields}
    if isinstance(value, (list, np.ndarray)):
        # Sequences of messages are lists, of numbers numpy arrays.
        return [to_json(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float_text(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, str):
        return value
    raise TypeError(f"unexpected field value {value!r}")


# The types whose RIHS01 hash goes into rmw_zenoh keys on Jazzy (Humble has no hashes).
HASHED_TYPES = [
    "sensor_msgs/msg/LaserScan",
    "nav_msgs/msg/Odometry",
    "geometry_msgs/msg/Twist",
    "geometry_msgs/msg/TwistStamped",
]


def write_type_hashes():
    """RIHS01 hashes for Stores.ROS2_JAZZY, one per type, into type_hashes.json."""
    hashes = {name: TS.hash_rihs01(name) for name in HASHED_TYPES}
    for name, digest in hashes.items():
        assert digest.startswith("RIHS01_") and len(digest) == 7 + 64, (name, digest)
        print(f"{name}: {digest}")
    doc = {"store": "ROS2_JAZZY", "rosbags": "0.11.9", "hashes": hashes}
    (HERE / "type_hashes.json").write_text(json.dumps(doc, indent=1) + "\n")


def main():
    write_type_hashes()
    for case, (msgtype, build) in CASES.items():
        msg = build()
        raw = bytes(TS.serialize_cdr(msg, msgtype))
        back = TS.deserialize_cdr(raw, msgtype)
        assert bytes(TS.serialize_cdr(back, msgtype)) == raw, case
        lines = [raw[i : i + 32].hex() for i in range(0, len(raw), 32)]
        (HERE / f"{case}.hex").write_text("\n".join(lines) + "\n")
        doc = {"type": msgtype, "len": len(raw), "value": to_json(msg)}
        (HERE / f"{case}.json").write_text(json.dumps(doc, indent=1) + "\n")
        print(f"{case}: {msgtype}, {len(raw)} bytes")


if __name__ == "__main__":
    main()
