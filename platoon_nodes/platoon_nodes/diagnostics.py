"""Vehicle health on the standard /diagnostics topic (diagnostic_msgs/DiagnosticArray).

Each vehicle reports, once a second and when it reaches its last step, what
a user needs to trust a run: messages it rejected, and in realtime mode the
control periods it missed, held for want of data, and how stale its
neighbours' states were. rqt_robot_monitor and Foxglove's diagnostics panel
read it as it is; the supervisor records it into the bag.
"""

from __future__ import annotations

import time
from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import QoSProfile

from platoon_core.graph.cdr import FRAME_ID
from platoon_core.graph.contract import DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, DIAGNOSTICS_TYPE
from platoon_nodes.topics import profile

TOPIC = DIAGNOSTICS_TOPIC
TYPE = DIAGNOSTICS_TYPE

#: A node's latest diagnostics: when they came (time.monotonic) and their key-values.
Report = tuple[float, dict[str, str]]


class Reports(dict[str, Report]):
    """The latest diagnostics of each node of one run, by node name (/diagnostics is shared with other runs)."""

    def __init__(self, run_id: str) -> None:
        super().__init__()
        self.run_id = run_id

    def take(self, array: DiagnosticArray) -> bool:
        """Keep the statuses of this run in ``array``; whether it had any."""
        ours = [status for status in array.status if status.hardware_id == self.run_id]
        for status in ours:
            self[status.name] = (time.monotonic(), {kv.key: kv.value for kv in status.values})
        return bool(ours)

    @property
    def finals(self) -> int:
        """Nodes that have sent their final report (a vehicle, at its last step)."""
        return sum(values.get("final") == "True" for _, values in self.values())


def qos() -> QoSProfile:
    """The contract's /diagnostics QoS (reliable, volatile, depth 10, as diagnostic_updater's).

    A reader's history is shared by every writer of the topic: the recorder, which hears all N vehicles at
    once (their final reports come in one burst) and anyone else on the domain, reads with KEEP_ALL
    (:func:`platoon_nodes.topics.guarded`).
    """
    return profile(DIAGNOSTICS_QOS)


def status_array(name: str, run_id: str, message: str, values: Mapping[str, object], warn: bool, stamp: object) -> DiagnosticArray:
    """One DiagnosticStatus named after the node; hardware_id is the run ID, the stamp on the run's clock."""
    status = DiagnosticStatus(
        level=DiagnosticStatus.WARN if warn else DiagnosticStatus.OK,
        name=name,
        message=message,
        hardware_id=run_id,
        values=[KeyValue(key=key, value=str(value)) for key, value in values.items()],
    )
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    array.header.frame_id = FRAME_ID
    return array
