#!/usr/bin/env python3
"""Captures the fuzzer's postcard seeds (corpus/frames) from a live fleet on loopback.

A planner (`planner-server serve`) and a simulated robot (`robot-agent run --driver sim
--world paper`) run as zenoh clients of this script's peer session; it records every frame
on the fleet's keys for a while (scans, odometry, commands, goals, telemetry), sets a goal as
an operator would (with a heading, then a cancel, which the planner answers with a goal
event), queries the planner's status, and keeps a few of each kind.

Run it after a wire version bump (the fuzz test then says "a seed refused"):

    python3 -m venv /tmp/zv && /tmp/zv/bin/pip install eclipse-zenoh==1.10.2
    cargo build --release -p planner-server -p robot-agent
    /tmp/zv/bin/python tests/fuzz/corpus/capture.py --bin target/release
"""
import argparse
import collections
import os
import struct
import subprocess
import sys
import time

import zenoh

HERE = os.path.dirname(os.path.abspath(__file__))

# The wire version the frames are written in (proto::msg::PROTOCOL_VERSION), for the nominal
# commands this script sends itself.
PROTOCOL_VERSION = 11


def varint(n):
    """postcard's unsigned integer: LEB128."""
    out = bytearray()
    while True:
        byte = n & 0x7F
        n >>= 7
        if n:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def nominal_frame(robot, seq, v_mps, omega_radps):
    """postcard((PROTOCOL_VERSION, Message::Nominal(NominalCommand))): variant 6."""
    name = robot.encode()
    return (varint(PROTOCOL_VERSION) + varint(6) + varint(len(name)) + name + varint(seq)
            + struct.pack("<dd", v_mps, omega_radps))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", required=True, help="folder holding planner-server and robot-agent")
    ap.add_argument("--out", default=os.path.join(HERE, "frames"), help="where the frames go (default: %(default)s)")
    ap.add_argument("--port", type=int, default=17999, help="loopback TCP port of the capturing peer")
    ap.add_argument("--seconds", type=float, default=20.0, help="how long to record")
    args = ap.parse_args()

    endpoint = f"tcp/127.0.0.1:{args.port}"
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", f'["{endpoint}"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    frames = collections.defaultdict(list)
    # A second robot runs in filter mode (its scans carry a nominal): its frames are kept as
    # their own kinds, `filter-scan` and so on.
    def kind_of(key):
        parts = str(key).split("/")
        return ("filter-" if "tb3_1" in parts else "") + parts[-1]
    sub = session.declare_subscriber("capture/**", lambda s: frames[kind_of(s.key_expr)].append(bytes(s.payload.to_bytes())))

    flags = ["--prefix", "capture", "-m", "client", "-e", endpoint, "--no-multicast-scouting"]
    planner = subprocess.Popen([os.path.join(args.bin, "planner-server"), "serve", "--id", "p1", *flags], stderr=subprocess.DEVNULL)
    agent = subprocess.Popen([os.path.join(args.bin, "robot-agent"), "run", "--driver", "sim", "--world", "paper", "--robot", "tb3_0", *flags], stderr=subprocess.DEVNULL)
    filtered = subprocess.Popen([os.path.join(args.bin, "robot-agent"), "run", "--driver", "sim", "--world", "three", "--robot", "tb3_1", "--agent-mode", "filter", *flags], stderr=subprocess.DEVNULL)
    statuses = []
    try:
        start = time.time()
        goal_set = cancelled = False
        seq = 0
        while time.time() - start < args.seconds:
            # A teleop's nominal for the filter-mode robot, ten times a second for 2 s.
            for _ in range(20):
                seq += 1
                session.put("capture/tb3_1/nominal", nominal_frame("tb3_1", seq, 0.12, 0.3 * ((seq // 20) % 3 - 1)))
                time.sleep(0.1)
            if not goal_set and time.time() - start > args.seconds / 3:
                subprocess.run([os.path.join(args.bin, "planner-server"), "goal", "tb3_0", "0.5", "1.0", "--theta", "1.2", *flags], check=True, stdout=subprocess.DEVNULL)
                goal_set = True
            if not cancelled and time.time() - start > 2 * args.seconds / 3:
                subprocess.run([os.path.join(args.bin, "planner-server"), "goal", "tb3_0", "--cancel", *flags], check=True, stdout=subprocess.DEVNULL)
                cancelled = True
            for reply in session.get("capture/planner/*/status", timeout=2.0):
                if reply.ok is not None:
                    statuses.append(bytes(reply.ok.payload.to_bytes()))
    finally:
        for p in (filtered, agent, planner):
            p.terminate()
            p.wait(timeout=10)
    sub.undeclare()
    session.close()
    frames["status"] = statuses

    os.makedirs(args.out, exist_ok=True)
    for old in os.listdir(args.out):
        if old.endswith(".bin"):
            os.remove(os.path.join(args.out, old))
    for kind, items in sorted(frames.items()):
        n = len(items)
        if n == 0:
            continue
        many = kind in ("scan", "telemetry", "filter-scan")
        picks = sorted({0, 1, n // 3, n // 2, 2 * n // 3, n - 1} if many else {0, n // 2, n - 1})
        for j, k in enumerate(picks):
            with open(os.path.join(args.out, f"{kind}-{j}.bin"), "wb") as f:
                f.write(items[k])
        print(f"{kind}: {n} captured, {len(picks)} kept", file=sys.stderr)
    missing = {"scan", "odom", "cmd", "goal", "goal_event", "telemetry", "status", "filter-scan", "filter-cmd", "filter-nominal"} - {k for k, v in frames.items() if v}
    if missing:
        sys.exit(f"no {', '.join(sorted(missing))} frames captured: did the planner drive the robot?")


if __name__ == "__main__":
    main()
