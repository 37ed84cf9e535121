"""A hostile process on the platoon's domain: publishes forged, random and malformed messages on its topics.

    python -m tests.faults.forger SPEC.json

SPEC.json: {"namespace": "/platoon", "readers": {topic: n}, "budget": n, "burst": n, "seed": k, "flood": false,
"interval": s}.
It reads the run ID from the latched config, as an attacker could, and waits until every topic has its
``readers`` (so that everything it sends is live data to matched readers), then sends per topic ``budget``
messages drawn at random from the kinds below (and ``burst`` more states of another run on the first topic),
round robin and as fast as it can, waits until every reader has acknowledged every one, and prints
{topic: count} as JSON on one line. With ``"flood": true`` it goes on until the run's supervisor is gone (a flood
for the whole run) and prints the counts and the rate, pausing ``interval`` seconds (default 0) after each round.
Its writers are reliable and transient_local (as the platoon's readers request) with a history that holds all it
sends, so nothing it counts is lost on the way. Kinds, by topic type:

* states: another run's; this run's with a step far ahead, with NaN, with another sender (all of them without a tag);
  this run's next step 100 m ahead, exactly in the run's layout with the tag of another key (a forger that holds the
  run ID, the layout and the step sequence, but not the key); a genuine state heard on the topic, sent again (a
  replay); random bytes;
* disturbances: another run's, this run's with step 10^12, with a step out of sequence, random bytes;
* anything else (/diagnostics, /clock, config, poses): random bytes and truncated CDR.
"""

from __future__ import annotations

import json
import random
import re
import sys
import time
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from platoon_core.graph.authentication import RunKey
from platoon_core.graph.cdr import DisturbanceCodec, StateCodec
from platoon_msgs.msg import Disturbance, PlatoonConfig, VehicleState
from platoon_nodes import topics

FAR = 10**12


def random_bytes(rng: random.Random) -> bytes:
    """Garbage: random lengths, sometimes with a valid CDR encapsulation header in front.

    Never empty: Fast DDS does not deliver an empty payload at all (its writer waits for an acknowledgement that
    never comes), so it cannot reach, let alone harm, a reader.
    """
    body = rng.randbytes(rng.choice([1, 3, 7, 40, 76, 100, 300]))
    return (b"\x00\x01\x00\x00" + body) if rng.random() < 0.5 else body


def state_forgery(rng: random.Random, run: StateCodec, foreign: StateCodec, keyless: StateCodec, index: int, heard: list[bytes]) -> bytes:
    """One forged state; ``keyless`` makes the run's states as a forger without the key does: tagged with a key of its own."""
    values = (1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    kind = rng.randrange(7)
    if kind == 5:  # the next step after the last one heard, 100 m ahead
        step, position = run.decode(heard[-1])[1:3] if heard and run.belongs(heard[-1]) else (0, 0.0)
        return keyless.encode(0, index, step + 1, (position + 100.0, *values[1:]))
    if kind == 6 and heard:
        return heard[-1]
    if kind == 0:
        return foreign.encode(0, index, rng.randrange(10), values)
    if kind == 1:
        return run.encode(0, index, FAR + rng.randrange(FAR), values)
    if kind == 2:
        return run.encode(0, index, rng.randrange(5), (float("nan"), *values[1:]))
    if kind == 3:
        return run.encode(0, index + 1000, rng.randrange(5), values)
    return random_bytes(rng)


def disturbance_forgery(rng: random.Random, run: DisturbanceCodec, foreign: DisturbanceCodec, index: int) -> bytes:
    kind = rng.randrange(4)
    if kind == 0:
        return foreign.encode(0, index, 0, 10, 1.0)
    if kind == 1:
        return run.encode(0, index, FAR, FAR, 1.0)
    if kind == 2:
        return run.encode(0, index, 5, 2, 1.0)  # a segment that ends before it starts
    return random_bytes(rng)


def message_type(topic: str) -> Any:
    """The type the platoon uses on ``topic``: a writer of another type would never be matched."""
    if topic.endswith("/state"):
        return VehicleState
    if topic.endswith("/disturbance"):
        return Disturbance
    return {"diagnostics": DiagnosticArray, "clock": Clock, "poses": PoseArray}.get(topic.rsplit("/", 1)[-1], PlatoonConfig)


def profile(depth: int) -> QoSProfile:
    """Reliable, transient_local: what the platoon's readers request, so that every writer here matches them."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )


def main() -> int:
    spec = json.loads(Path(sys.argv[1]).read_text())
    namespace = spec["namespace"]
    rng = random.Random(spec.get("seed", 0))
    rclpy.init()
    node = rclpy.create_node("forger")
    latched = profile(1)
    configs: list[bytes] = []
    node.create_subscription(PlatoonConfig, topics.config_topic(namespace), configs.append, latched, raw=True)
    deadline = time.monotonic() + 60
    while not configs and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not configs:
        print("no config", flush=True)
        return 1
    run_id = deserialize_message(configs[0], PlatoonConfig).run_id
    states = (StateCodec(run_id), StateCodec("another"), StateCodec(run_id, RunKey.generate()))
    disturbances = (DisturbanceCodec(run_id), DisturbanceCodec("another"))
    # what the run's own writers published on each state topic, to be sent again
    heard: dict[str, list[bytes]] = {topic: [] for topic in spec["readers"] if topic.endswith("/state")}
    forged: set[bytes] = set()  # what this process sent, which its own readers hear too

    def listener(messages: list[bytes]) -> Any:
        return lambda data: None if data in forged else messages.append(data)

    for topic, messages in heard.items():
        node.create_subscription(VehicleState, topic, listener(messages), profile(100), raw=True)

    depth = spec["budget"] + spec.get("burst", 0)
    qos = profile(depth)
    publishers = {}
    for topic in spec["readers"]:
        publishers[topic] = node.create_publisher(message_type(topic), topic, qos)
    # its own listeners are matched readers too
    wanted = {topic: n + (topic in heard) for topic, n in spec["readers"].items()}
    while any(pub.get_subscription_count() < wanted[t] for t, pub in publishers.items()) and time.monotonic() < deadline:
        time.sleep(0.05)

    def forgery(topic: str) -> bytes:
        vehicle = re.search(r"/vehicle_(\d+)/", topic)
        index = int(vehicle.group(1)) if vehicle else 0
        if topic.endswith("/state"):
            rclpy.spin_once(node, timeout_sec=0)  # take what the run published meanwhile
            return state_forgery(rng, *states, index, heard[topic])
        if topic.endswith("/disturbance"):
            return disturbance_forgery(rng, *disturbances, index)
        return random_bytes(rng)

    sent = dict.fromkeys(publishers, 0)
    first = next(iter(publishers))
    foreign_state = states[1].encode(0, 3, 0, (0.0,) * 6)
    forged.add(foreign_state)
    for _ in range(spec.get("burst", 0)):
        publishers[first].publish(foreign_state)
        sent[first] += 1
    target = {topic: spec["budget"] + (spec.get("burst", 0) if topic == first else 0) for topic in publishers}
    flood, started, interval = spec.get("flood", False), time.monotonic(), float(spec.get("interval", 0.0))
    config_topic = topics.config_topic(namespace)
    rounds = 0
    while pending := [topic for topic in publishers if flood or sent[topic] < target[topic]]:
        rounds += 1
        if flood and rounds % 100 == 0 and node.count_publishers(config_topic) == 0:
            break  # the run is over
        if interval:
            time.sleep(interval)
        for topic in pending:
            message = forgery(topic)
            forged.add(message)
            try:
                publishers[topic].publish(message)
            except RuntimeError:  # a full KEEP_ALL reader stops acknowledging: the writer is slowed to its pace
                time.sleep(0.001)
                continue
            sent[topic] += 1
    if flood:
        seconds = time.monotonic() - started
        print(json.dumps({"sent": sent, "seconds": seconds, "per_second": sum(sent.values()) / seconds}), flush=True)
        return 0
    unacknowledged = [topic for topic, pub in publishers.items() if not pub.wait_for_all_acked(Duration(seconds=60))]
    print(json.dumps({"not acknowledged": unacknowledged, **sent} if unacknowledged else sent), flush=True)
    sys.stdin.read()  # stay (and so stay matched) until the test is done
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
