"""Two ROS_DOMAIN_IDs do not see each other; the same one does (the control case)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

TALKER = textwrap.dedent(
    """
    import time, rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node("isolation_talker")
    pub = node.create_publisher(String, "/isolation_probe", 10)
    end = time.monotonic() + 20
    while time.monotonic() < end:
        pub.publish(String(data="hello"))
        rclpy.spin_once(node, timeout_sec=0.05)
    """
)
LISTENER = textwrap.dedent(
    """
    import sys, time, rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node("isolation_listener")
    got = []
    node.create_subscription(String, "/isolation_probe", got.append, 10)
    end = time.monotonic() + float(sys.argv[1])
    while time.monotonic() < end and not got:
        rclpy.spin_once(node, timeout_sec=0.05)
    print("received" if got else "nothing")
    """
)


def listen(domain: int, seconds: float) -> str:
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain)}
    return subprocess.run(
        [sys.executable, "-c", LISTENER, str(seconds)], env=env, capture_output=True, text=True, timeout=60
    ).stdout.strip()


def test_domains_isolate_runs() -> None:
    base = int(os.environ["ROS_DOMAIN_ID"])
    other = 101 + (base % 100)
    talker = subprocess.Popen([sys.executable, "-c", TALKER], env={**os.environ, "ROS_DOMAIN_ID": str(base)})
    try:
        assert listen(base, 15) == "received"
        assert listen(other, 5) == "nothing"
    finally:
        talker.kill()
        talker.wait()
