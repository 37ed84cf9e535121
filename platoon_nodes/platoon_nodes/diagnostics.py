"""Vehicle health on the standard /diagnostics topic (diagnostic_msgs/DiagnosticArray).

Each vehicle reports, once a second and when it reaches its last step, what
a user needs to trust a run: messages it rejected, and in realtime mode the
control periods it missed, held for want of data, and how stale its
neighbours' states were. rqt_robot_monitor and Foxglove's diagnostics panel
read it as it is; the supervisor records it into the bag.

DiagnosticStatus has no field for a tag, so each status carries two more key-values: ``sequence``, counting the
node's reports, and ``tag``, the run key's tag (hex) of the status and its stamp, which the supervisor checks
before it believes or records a report (a forged report could keep a stalled vehicle alive, or end a drain).
"""

from __future__ import annotations

import hmac
import json
import time
from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import QoSProfile

from platoon_core.graph.authentication import UNTAGGED, RunKey
from platoon_core.graph.cdr import FRAME_ID
from platoon_core.graph.contract import DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, DIAGNOSTICS_TYPE
from platoon_nodes.topics import profile

TOPIC = DIAGNOSTICS_TOPIC
TYPE = DIAGNOSTICS_TYPE

#: A node's latest diagnostics: when they came (time.monotonic) and their key-values.
Report = tuple[float, dict[str, str]]


#: Why diagnostics are not recorded on the run's topic, where they are not refused: they are not the run's.
NOT_OURS = "diagnostics of another run or node"
#: The key-values that authenticate a status.
SEQUENCE, TAG = "sequence", "tag"


def signed_bytes(status: DiagnosticStatus, stamp: object) -> bytes:
    """What a status's tag covers: every field of it but the tag, and the array's stamp, unambiguously (JSON)."""
    values = [[kv.key, kv.value] for kv in status.values if kv.key != TAG]
    fields = [status.hardware_id, status.name, int(status.level[0]) if isinstance(status.level, bytes) else int(status.level)]
    fields += [status.message, stamp.sec, stamp.nanosec, values]  # type: ignore[attr-defined]
    return json.dumps(fields, separators=(",", ":")).encode()


class Reports(dict[str, Report]):
    """The latest diagnostics of each node of one run, by node name (/diagnostics is shared with other runs)."""

    def __init__(self, run_id: str, key: RunKey) -> None:
        super().__init__()
        self.run_id = run_id
        self.key = key
        self.sequences: dict[str, int] = {}  # node name -> the sequence of its last report taken

    def take(self, array: DiagnosticArray) -> str | None:
        """Keep the statuses of this run in ``array``; why it is not the run's to record, if it is not."""
        ours = [status for status in array.status if status.hardware_id == self.run_id]
        if not ours or len(ours) < len(array.status):
            return NOT_OURS
        reports = []
        for status in ours:
            values = {kv.key: kv.value for kv in status.values}
            try:
                tag, sequence = bytes.fromhex(values.get(TAG, "")), int(values.get(SEQUENCE, ""))
            except ValueError:
                tag, sequence = b"", -1
            if not hmac.compare_digest(self.key.tag(signed_bytes(status, array.header.stamp)), tag):
                return f"a report of {status.name} {UNTAGGED}"
            if sequence <= self.sequences.get(status.name, -1):
                return f"report {sequence} of {status.name} after report {self.sequences[status.name]} (a replay)"
            reports.append((status.name, sequence, values))
        for name, sequence, values in reports:
            self.sequences[name] = sequence
            self[name] = (time.monotonic(), values)
        return None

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


def status_array(
    name: str, run_id: str, message: str, values: Mapping[str, object], warn: bool, stamp: object, key: RunKey, sequence: int
) -> DiagnosticArray:
    """One DiagnosticStatus named after the node, report ``sequence`` of it, tagged with the run's ``key``;
    hardware_id is the run ID, the stamp on the run's clock."""
    status = DiagnosticStatus(
        level=DiagnosticStatus.WARN if warn else DiagnosticStatus.OK,
        name=name,
        message=message,
        hardware_id=run_id,
        values=[KeyValue(key=key, value=str(value)) for key, value in {**values, SEQUENCE: sequence}.items()],
    )
    status.values.append(KeyValue(key=TAG, value=key.tag(signed_bytes(status, stamp)).hex()))
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    array.header.frame_id = FRAME_ID
    return array
