#!/usr/bin/env python3
"""Watch a live view (`planner-server serve --foxglove`) without Foxglove: connect as Foxglove
does, subscribe to every channel (or those whose topic matches --topics), and print how many
messages and bytes each delivered. For checking that the view works from another machine, and
for measuring what a subscribed client costs the planner (BENCHMARKS.md).

    python3 -m venv /tmp/fx && /tmp/fx/bin/pip install websockets
    /tmp/fx/bin/python deploy/foxglove/watch.py ws://127.0.0.1:8765 --seconds 20

Exits 0 when it received at least one message, 1 when none, 2 when it could not connect.
"""

import argparse
import asyncio
import json
import re
import struct
import sys
import time

try:
    import websockets
except ImportError:
    sys.exit("watch.py needs the `websockets` package: pip install websockets")


async def watch(url: str, seconds: float, topics: str) -> int:
    pattern = re.compile(topics)
    counts: dict[str, list[int]] = {}
    channels: dict[int, str] = {}
    subscriptions: dict[int, int] = {}
    try:
        ws = await websockets.connect(url, subprotocols=["foxglove.websocket.v1"], max_size=None)
    except (OSError, websockets.exceptions.InvalidHandshake) as e:
        print(f"cannot connect to {url}: {e}", file=sys.stderr)
        return 2
    deadline = time.monotonic() + seconds
    async with ws:
        while (left := deadline - time.monotonic()) > 0:
            try:
                message = await asyncio.wait_for(ws.recv(), timeout=left)
            except (asyncio.TimeoutError, websockets.exceptions.ConnectionClosed):
                break
            if isinstance(message, str):
                op = json.loads(message)
                if op.get("op") == "advertise":
                    new = []
                    for c in op["channels"]:
                        channels[c["id"]] = c["topic"]
                        if pattern.search(c["topic"]):
                            sub = len(subscriptions) + 1
                            subscriptions[sub] = c["id"]
                            new.append({"id": sub, "channelId": c["id"]})
                    if new:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                elif op.get("op") == "status":
                    print(f"server: {op.get('message')}", file=sys.stderr)
            elif message[:1] == b"\x01":
                sub, _time_ns = struct.unpack_from("<IQ", message, 1)
                topic = channels[subscriptions[sub]]
                c = counts.setdefault(topic, [0, 0])
                c[0] += 1
                c[1] += len(message) - 13
    total = sum(c[0] for c in counts.values())
    for topic, (n, size) in sorted(counts.items()):
        print(f"{topic:32} {n:8} messages {size / 1e6:10.2f} MB")
    print(f"{'total':32} {total:8} messages {sum(c[1] for c in counts.values()) / 1e6:10.2f} MB")
    return 0 if total else 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("url", nargs="?", default="ws://127.0.0.1:8765")
    parser.add_argument("--seconds", type=float, default=10.0, help="how long to watch")
    parser.add_argument("--topics", default="", help="a regular expression the topics match")
    args = parser.parse_args()
    sys.exit(asyncio.run(watch(args.url, args.seconds, args.topics)))


if __name__ == "__main__":
    main()
