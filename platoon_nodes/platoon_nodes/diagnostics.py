"""Vehicle health on the standard /diagnostics topic (diagnostic_msgs/DiagnosticArray).

Each vehicle reports, once a second and when it reaches its last step, what
a user needs to trust a run: messages it rejected, and in realtime mode the
control periods it missed, held for want of data, and how stale its
neighbours' states were. rqt_robot_monitor and Foxglove's diagnostics panel
read it as it is; the supervisor records it into the bag.
"""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import QoSProfile

from platoon_core.bag import DIAGNOSTICS_TOPIC, DIAGNOSTICS_TYPE
from platoon_core.cdr import FRAME_ID
from platoon_core.graph_contract import DIAGNOSTICS_QOS
from platoon_nodes.topics import profile

TOPIC = DIAGNOSTICS_TOPIC
TYPE = DIAGNOSTICS_TYPE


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
