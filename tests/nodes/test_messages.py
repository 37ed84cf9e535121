"""Every platoon message crosses between two real processes with every field intact."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from platoon_msgs.msg import Disturbance, PlatoonConfig, VehicleState

PUBLISHER = textwrap.dedent(
    """
    import sys, time, rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
    from platoon_msgs.msg import VehicleState, Disturbance, PlatoonConfig
    sys.path.insert(0, sys.argv[1])
    from test_messages import samples
    rclpy.init()
    node = rclpy.create_node("roundtrip_publisher")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pubs = [(node.create_publisher(type(m), "/roundtrip/" + type(m).__name__, qos), m) for m in samples()]
    for pub, msg in pubs:
        pub.publish(msg)
    end = time.monotonic() + 30
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    """
)


def samples() -> list[object]:
    """One message of each type with every field set to a distinctive value."""
    state = VehicleState(
        run_id="run-abc",
        index=7,
        step=123456789012,
        position=-1.25e3,
        velocity=3.5,
        acceleration=-0.125,
        control_force=42.0,
        disturbance=1e-9,
        spacing_error=-7.75,
    )
    state.header.stamp.sec, state.header.stamp.nanosec = 12, 345
    state.header.frame_id = "platoon"
    disturbance = Disturbance(run_id="run-abc", index=3, step=10, last_step=17, force=-2.5)
    disturbance.header.frame_id = "platoon"
    config = PlatoonConfig(
        run_id="run-abc",
        software_version="platoon test",
        num_vehicles=3,
        hp=0.5,
        hd=0.2,
        r=[3.0, 2.0, 1.0],
        a=[1.0, 1.5, 2.0],
        m=[1.0, 1.1, 1.2],
        spacing=[5.0, 6.0, 7.0],
        mode="lockstep",
        dt=0.05,
        duration=10.0,
        num_steps=200,
        leader="step:speed=1",
        disturbance="pulse:vehicle=2",
        seed=99,
        window=8,
        delay_ms=2.5,
        loss=0.1,
    )
    config.started.sec, config.started.nanosec = 1_765_000_000, 987_654_321
    return [state, disturbance, config]


def fields(msg: object) -> dict[str, object]:
    out: dict[str, object] = {}
    for name in msg.get_fields_and_field_types():  # type: ignore[attr-defined]
        value = getattr(msg, name)
        out[name] = fields(value) if hasattr(value, "get_fields_and_field_types") else (list(value) if hasattr(value, "tolist") else value)
    return out


def test_every_message_type_round_trips_between_processes(tmp_path) -> None:
    publisher = subprocess.Popen([sys.executable, "-c", PUBLISHER, __file__.rsplit("/", 1)[0]])
    rclpy.init()
    try:
        node = rclpy.create_node("roundtrip_subscriber")
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        received: dict[str, object] = {}
        for msg in samples():
            name = type(msg).__name__
            node.create_subscription(type(msg), f"/roundtrip/{name}", lambda m, n=name: received.__setitem__(n, m), qos)
        deadline = time.monotonic() + 30
        while len(received) < 3 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        for msg in samples():
            name = type(msg).__name__
            assert name in received, f"{name} never arrived"
            assert fields(received[name]) == fields(msg)
    finally:
        rclpy.shutdown()
        publisher.kill()
        publisher.wait()


def test_the_type_hashes_bags_record_are_those_rmw_announces(tmp_path) -> None:
    """A bag's type_description_hash (rosbags' computation) equals the RIHS01 hash the middleware gives each type."""
    import importlib

    from platoon_core.bag.writer import type_description_hash
    from platoon_core.graph.contract import CONFIG_TYPE, DIAGNOSTICS_TYPE, DISTURBANCE_TYPE, POSES_TYPE, STATE_TYPE

    rclpy.init()
    try:
        node = rclpy.create_node("type_hashes")
        for n, msgtype in enumerate((CONFIG_TYPE, STATE_TYPE, DISTURBANCE_TYPE, DIAGNOSTICS_TYPE, POSES_TYPE, "rosgraph_msgs/msg/Clock")):
            package, _, name = msgtype.split("/")
            node.create_publisher(getattr(importlib.import_module(f"{package}.msg"), name), f"/type_hash_{n}", 1)
            (endpoint,) = node.get_publishers_info_by_topic(f"/type_hash_{n}")
            assert str(endpoint.topic_type_hash) == type_description_hash(msgtype), msgtype
        node.destroy_node()
    finally:
        rclpy.shutdown()
