"""Forged and malformed messages on the platoon's topics are rejected, counted and reported, never used."""

from __future__ import annotations

import sys
from pathlib import Path

from tests.helpers import HETEROGENEOUS, held_run

#: Publishes, latched (transient_local, so that every late subscriber gets them), five bad states on
#: vehicle 2's topic: another run's, a non-finite one, one claiming to be vehicle 4, one from far ahead, garbage.
#: It says "ready" only once the three readers of that topic (vehicles 1 and 3, the recorder) hold all five:
#: discovery is asynchronous, and a forgery that arrives after the run has ended proves nothing.
INJECTOR = r"""
import sys, time, rclpy
from rclpy.duration import Duration
from platoon_core.graph.cdr import StateCodec
from platoon_msgs.msg import VehicleState
from platoon_nodes import topics
rclpy.init()
node = rclpy.create_node("injector")
pub = node.create_publisher(VehicleState, "/platoon/vehicle_2/state", topics.stream_qos(50))
ours, foreign = StateCodec("victim"), StateCodec("attack")
values = (1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
pub.publish(foreign.encode(0, 2, 1, values))
pub.publish(ours.encode(0, 2, 1, (float("nan"),) + values[1:]))
pub.publish(ours.encode(0, 4, 1, values))
pub.publish(ours.encode(0, 2, 10**6, values))
pub.publish(b"\x00\x01\x00\x00garbage")
deadline = time.monotonic() + 60
while pub.get_subscription_count() < 3 and time.monotonic() < deadline:
    time.sleep(0.05)
acked = pub.wait_for_all_acked(Duration(seconds=30))
print("ready" if acked and pub.get_subscription_count() == 3 else f"not ready: {pub.get_subscription_count()} readers", flush=True)
sys.stdin.read()
"""


def test_injected_states_are_rejected_and_the_run_equals_the_reference(tmp_path: Path) -> None:
    common = [*HETEROGENEOUS, "--disturbance", "pulse:vehicle=2,force=1,start=0.2,width=0.3", "--duration", "100"]

    def ready(line: str) -> None:
        assert line.strip() == "ready", line

    run, out = held_run(tmp_path, common, [sys.executable, "-c", INJECTOR], ready)
    reports = run.diagnostics()
    # vehicles 1 and 3 subscribe to vehicle 2's state: each rejects all five forgeries
    assert reports["/platoon/vehicle_1"]["rejected"] == "5"
    assert reports["/platoon/vehicle_3"]["rejected"] == "5"
    assert reports["/platoon/vehicle_2"]["rejected"] == "0"
    assert run.metadata["custom_data"]["rejected_messages"] == "5", "the recorder rejects them too"
    assert "10 messages rejected" in out
    assert run.message_counts["/platoon/vehicle_2/state"] == 2001, "the run's states only"
    assert run.message_counts["/platoon/rejected"] == 5, "the forgeries are in the quarantine"
