"""A test subscriber in its own process: receives raw messages on given topics until it has them all.

    python -m tests.nodes.listener SPEC.json OUT.pickle

SPEC.json: {"topics": {name: {"type": "pkg/msg/Name", "qos": {...}}}, "count": n, "timeout": s}.
OUT.pickle: a list of (topic, monotonic receive time, bytes), in arrival order.
"""

from __future__ import annotations

import json
import pickle
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor

from platoon_nodes.replay import message_class, recorded_profile


def main() -> int:
    spec = json.loads(Path(sys.argv[1]).read_text())
    received: list[tuple[str, float, bytes]] = []
    rclpy.init()
    node = rclpy.create_node("listener")
    for name, info in spec["topics"].items():
        node.create_subscription(
            message_class(info["type"]),
            name,
            lambda data, name=name: received.append((name, time.monotonic(), data)),
            recorded_profile(info["qos"]),
            raw=True,
        )
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print("ready", flush=True)
    deadline = time.monotonic() + spec["timeout"]
    while len(received) < spec["count"] and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    with open(sys.argv[2], "wb") as out:
        pickle.dump(received, out)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
