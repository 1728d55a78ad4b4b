#!/usr/bin/env python3
"""Reads a recording with the `mcap` package and decodes every ROS 2 message with
`mcap-ros2-support`, an implementation that shares no code with this project's writer and
decodes CDR by the schema text in the file. Prints what it found as JSON, for
`tests/recording.rs` to compare with the run:

    {"profile": ..., "topics": {topic: {"count", "schema", "schema_encoding",
     "message_encoding"}}, "models": {robot: [models per step]},
     "cmd_vel": {robot: [[v, omega], ...]}, "scan_beams": {robot: [beams per step]},
     "decision_models": {robot: [models per step]}}

Set up (what .ci/run does):

    python3 -m venv /tmp/mcap-venv
    /tmp/mcap-venv/bin/pip install mcap==1.6.0 mcap-ros2-support==0.6.0
"""

import json
import sys
from collections import defaultdict

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path):
    factory = DecoderFactory()
    decoders = {}
    topics = {}
    models = defaultdict(list)
    decision_models = defaultdict(list)
    cmd_vel = defaultdict(list)
    scan_beams = defaultdict(list)
    with open(path, "rb") as f:
        reader = make_reader(f)
        profile = reader.get_header().profile
        for schema, channel, message in reader.iter_messages():
            entry = topics.setdefault(
                channel.topic,
                {
                    "count": 0,
                    "schema": schema.name,
                    "schema_encoding": schema.encoding,
                    "message_encoding": channel.message_encoding,
                },
            )
            entry["count"] += 1
            robot = channel.topic.strip("/").split("/")[0]
            if channel.message_encoding == "json":
                value = json.loads(message.data)
                if channel.topic.endswith("/decision"):
                    decision_models[robot].append(len(value["models"]))
                continue
            if schema.id not in decoders:
                decoders[schema.id] = factory.decoder_for(channel.message_encoding, schema)
            decoded = decoders[schema.id](message.data)
            if channel.topic.endswith("/obstacles"):
                models[robot].append(sum(1 for m in decoded.markers if m.ns == "models"))
            elif channel.topic.endswith("/cmd_vel"):
                cmd_vel[robot].append([decoded.linear.x, decoded.angular.z])
            elif channel.topic.endswith("/scan"):
                scan_beams[robot].append(len(decoded.ranges))
    json.dump(
        {
            "profile": profile,
            "topics": topics,
            "models": models,
            "decision_models": decision_models,
            "cmd_vel": cmd_vel,
            "scan_beams": scan_beams,
        },
        sys.stdout,
    )


if __name__ == "__main__":
    main(sys.argv[1])
