"""The bags the project writes keep rosbag2 kilted's rules, and its tools read bags that rosbag2 (or rosbags) wrote.

The network's bags are checked by the same rules wherever a node test reads
one (tests.helpers.assert_readable_by_rosbags_and_mcap); this file covers the
reference engine's, the salvaged ones, and the checker itself.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg

from platoon_core.bag.file import BagContents, bag_file, offered_profiles
from platoon_core.bag.playback import load
from platoon_core.bag.salvage import salvage
from platoon_core.bag.writer import typestore
from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.graph.contract import STATE_TYPE
from platoon_core.run.bagread import read_run
from platoon_core.run.record import reference_run
from tests.helpers import SCRIPTS, assert_one_time_base
from tests.rosbag2_rules import rosbag2_violations

FLAGS = ("--N", "4", "--hp", "0.4", "--disturbance", "noise:norm=1", "--duration", "2")


def recorded(tmp_path: Path, *flags: str, name: str = "run") -> Path:
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    reference_run(config_from_args(parser.parse_args([*flags, "--out", str(tmp_path), "--name", name])), tmp_path / name)
    return tmp_path / name


def metadata_of(bag: Path) -> dict[str, Any]:
    return yaml.safe_load((bag / "metadata.yaml").read_text())


def rewrite_metadata(bag: Path, change: Callable[[dict[str, Any]], None]) -> None:
    document = metadata_of(bag)
    change(document["rosbag2_bagfile_information"])
    (bag / "metadata.yaml").write_text(yaml.safe_dump(document, sort_keys=False))


@pytest.mark.parametrize("dt", ["0.05", "0.03", "0.25"])
def test_a_reference_bag_keeps_every_rule_of_rosbag2_on_the_simulation_clock(tmp_path: Path, dt: str) -> None:
    """Any dt, including one that does not divide the poses' period and one longer than it."""
    bag = recorded(tmp_path, *FLAGS, "--dt", dt)
    assert rosbag2_violations(bag) == []
    assert_one_time_base(bag)


def test_a_salvaged_bag_keeps_every_rule_of_rosbag2(tmp_path: Path) -> None:
    """A writer that died leaves a file without summary; salvaging it makes a bag rosbag2 accepts."""
    bag = recorded(tmp_path, *FLAGS)
    mcap = bag_file(bag)
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size * 2 // 3])
    rewrite_metadata(bag, lambda info: info["custom_data"].update(status="recording"))
    kept = salvage(bag, "supervisor_lost", "killed")
    assert kept > 0 and rosbag2_violations(bag) == []
    assert metadata_of(bag)["rosbag2_bagfile_information"]["message_count"] == kept


@pytest.mark.parametrize(
    ("change", "rule"),
    [
        (lambda info: info["topics_with_message_count"][0]["topic_metadata"].update(offered_qos_profiles="- depth: 1"), "sequence"),
        (lambda info: info["topics_with_message_count"][0]["topic_metadata"].update(type_description_hash=""), "RIHS01"),
        (lambda info: info["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"][0].update(history=1), "history"),
        (lambda info: info.update(version=8), "version"),
        (lambda info: info.update(message_count=info["message_count"] + 1), "message_count"),
        (lambda info: info["custom_data"].update(status=["a", "list"]), "scalar"),
        (lambda info: info.pop("ros_distro"), "ros_distro"),
    ],
)
def test_the_checker_refuses_what_rosbag2_refuses(tmp_path: Path, change: Callable[[dict[str, Any]], None], rule: str) -> None:
    bag = recorded(tmp_path, *FLAGS)
    rewrite_metadata(bag, change)
    assert any(rule in violation for violation in rosbag2_violations(bag)), rosbag2_violations(bag)


def test_the_mcap_file_carries_the_bag_metadata_as_rosbag2_does(tmp_path: Path) -> None:
    """A bare .mcap is self-describing: its 'rosbag2' record is the metadata, and it changes when metadata.yaml would."""
    bag = recorded(tmp_path, *FLAGS)
    rewrite_metadata(bag, lambda info: info["custom_data"].update(status="edited"))
    assert any("serialized_metadata" in v for v in rosbag2_violations(bag))


# ---------------------------------------------------------------------------------------------- bags of other writers

QOS = Qos(
    QosHistory.KEEP_LAST,
    10,
    QosReliability.RELIABLE,
    QosDurability.TRANSIENT_LOCAL,
    QosTime(9223372036, 854775807),
    QosTime(9223372036, 854775807),
    QosLiveliness.AUTOMATIC,
    QosTime(9223372036, 854775807),
    False,
)


def rewritten_by_rosbags(source: Path, target: Path, version: int, custom_data: bool) -> Path:
    """The messages of ``source`` in a bag written by rosbags' rosbag2 Writer (its metadata, its MCAP plugin)."""
    contents = BagContents(bag_file(source))
    messages = list(contents.messages())
    with Writer(target, version=version, storage_plugin=StoragePlugin.MCAP) as writer:  # type: ignore[arg-type]
        connections = {
            topic: writer.add_connection(topic, msgtype, typestore=typestore(), offered_qos_profiles=[QOS])
            for topic, msgtype in contents.types.items()
        }
        if custom_data:
            writer.set_custom_data("status", "completed")
        for topic, _, log_time, data in messages:
            writer.write(connections[topic], log_time, data)
    return target


def run_tool(script: str, *argv: str) -> tuple[int, str]:
    sys.path.insert(0, str(SCRIPTS))
    module = __import__(script)
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        try:
            code = module.main(list(argv))
        except SystemExit as exit:
            code = exit.code
    return int(code or 0), stdout.getvalue() + stderr.getvalue()


@pytest.mark.parametrize(("version", "custom_data"), [(9, True), (9, False), (8, True), (8, False)])
def test_the_tools_read_a_bag_written_by_rosbags(tmp_path: Path, version: int, custom_data: bool) -> None:
    """bag_info, analyze and replay's schedule take a rosbag2 bag of either QoS form, with custom_data or without."""
    source = recorded(tmp_path, *FLAGS)
    bag = rewritten_by_rosbags(source, tmp_path / "rosbags", version, custom_data)
    topic = metadata_of(bag)["rosbag2_bagfile_information"]["topics_with_message_count"][0]["topic_metadata"]
    assert isinstance(topic["offered_qos_profiles"], list if version == 9 else str)

    if version == 9:  # rosbags follows rosbag2 in all but the channels' topic_type_hash, which rosbag2's reader does not need
        assert {violation.split(": ", 1)[1] for violation in rosbag2_violations(bag)} == {"topic_type_hash must be the type hash"}
    code, output = run_tool("bag_info", str(bag))
    assert code == 0 and "reliable, transient_local, keep_last(10)" in output and STATE_TYPE in output, output
    code, output = run_tool("analyze", str(bag), "--out", str(tmp_path / "analysis"))
    assert code == 0, output
    original, rewritten = read_run(source), read_run(bag)
    for field, values in original.states.items():
        assert np.array_equal(values, rewritten.states[field], equal_nan=True), field
    messages, topics, truncated = load(bag)
    assert truncated is None and len(messages) == len(list(BagContents(bag_file(source)).messages()))
    assert all(topic.qos["durability"] == "transient_local" for topic in topics.values())


def test_profiles_of_either_form_read_the_same(tmp_path: Path) -> None:
    bag = recorded(tmp_path, *FLAGS)
    topic = metadata_of(bag)["rosbag2_bagfile_information"]["topics_with_message_count"][0]["topic_metadata"]
    as_list = offered_profiles(topic)
    as_text = offered_profiles({**topic, "offered_qos_profiles": yaml.safe_dump(topic["offered_qos_profiles"])})
    v8 = dict(as_list[0], history=1, reliability=1, durability=1, liveliness=1)
    assert as_list == as_text == offered_profiles({"offered_qos_profiles": yaml.safe_dump([v8])}) == topic["offered_qos_profiles"]
    assert offered_profiles({"offered_qos_profiles": "[: not yaml"}) == [] == offered_profiles({})


def test_each_schema_is_the_msg_files_own_text_with_its_dependencies_as_rosbag2_stores_it(tmp_path: Path) -> None:
    """rosbag2's LocalMessageDefinitionSource: the .msg file as written (comments and all), then each type it uses,
    once, after 80 '=' and ``MSG: pkg/Type``; rosbags and our reader decode the messages with it."""
    from mcap.reader import make_reader

    directory = recorded(tmp_path, *FLAGS)
    with open(bag_file(directory), "rb") as stream:
        schemas = {schema.name: schema.data.decode() for schema in make_reader(stream).get_summary().schemas.values()}
    share = Path(sys.prefix) / "share"
    rule = "=" * 80 + "\n"
    header = (share / "std_msgs" / "msg" / "Header.msg").read_text()
    time = (share / "builtin_interfaces" / "msg" / "Time.msg").read_text()
    state = (Path(__file__).resolve().parents[3] / "platoon_msgs" / "msg" / "VehicleState.msg").read_text()
    stamp = "\n" + rule + "MSG: builtin_interfaces/Time\n" + time
    assert schemas[STATE_TYPE] == state + "\n" + rule + "MSG: std_msgs/Header\n" + header + stamp
    clock = (share / "rosgraph_msgs" / "msg" / "Clock.msg").read_text()
    assert schemas["rosgraph_msgs/msg/Clock"] == clock + stamp
    assert all(text.count("MSG: builtin_interfaces/Time") <= 1 for text in schemas.values()), "each type once"
    for name, text in schemas.items():  # rosbags reads every schema back to the type the store holds
        parsed = get_types_from_msg(text.split(rule)[0], name)
        assert parsed[name] == typestore().fielddefs[name], name
