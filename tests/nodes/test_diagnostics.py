"""A vehicle's report on /diagnostics is believed only with the run key's tag and a sequence after the last one."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import KeyValue
from rclpy.serialization import deserialize_message, serialize_message

from platoon_core.graph.authentication import RunKey
from platoon_nodes.diagnostics import NOT_OURS, DiagnosticArray, Reports, status_array

KEY = RunKey.generate()
NAME = "/platoon/vehicle_2"


def report(sequence: int, key: RunKey = KEY, run_id: str = "run-1", step: int = 7) -> DiagnosticArray:
    """A report as it arrives: serialized by the vehicle, deserialized by the supervisor."""
    values = {"step": step, "rejected": 0, "final": False}
    sent = status_array(NAME, run_id, "step 7/20", values, False, Time(sec=1, nanosec=5), key, sequence)
    return deserialize_message(serialize_message(sent), DiagnosticArray)


def test_a_tagged_report_in_sequence_is_taken_with_its_values() -> None:
    reports = Reports("run-1", KEY)
    assert reports.take(report(0)) is None and reports.take(report(1, step=8)) is None
    assert reports[NAME][1]["step"] == "8" and reports[NAME][1]["sequence"] == "1"


def test_a_report_with_another_key_changed_or_without_a_tag_is_refused() -> None:
    reports = Reports("run-1", KEY)
    assert (
        reports.take(report(0, key=RunKey.generate()))
        == f"a report of {NAME} without the run key's tag (forged, or from a host with another --run-key)"
    )
    changed = report(1)
    changed.status[0].values[0] = KeyValue(key="step", value="20")  # a stalled vehicle made to look alive
    assert reports.take(changed) is not None
    untagged = report(2)
    untagged.status[0].values = [kv for kv in untagged.status[0].values if kv.key != "tag"]
    assert reports.take(untagged) is not None
    assert NAME not in reports, "nothing of a refused report is kept"


def test_a_report_sent_again_is_refused_and_another_run_s_is_not_the_run_s() -> None:
    reports = Reports("run-1", KEY)
    first = report(0)
    assert reports.take(first) is None
    assert reports.take(first) == f"report 0 of {NAME} after report 0 (a replay)"
    assert reports.take(report(5, run_id="run-2")) == NOT_OURS
