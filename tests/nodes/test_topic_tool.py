"""scripts/topic.py shows the live graph the way ros2cli would."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest
import yaml

from platoon_core.bag.writer import type_description_hash
from platoon_core.graph.cdr import StateCodec
from platoon_core.graph.contract import STATE_TYPE, Endpoint, run_endpoints
from platoon_nodes.graph import (
    Bandwidth,
    Delays,
    build_parser,
    command_find,
    command_list,
    command_nodes,
    command_type,
    endpoint_listing,
    node_list,
    shared_names,
)
from tests.helpers import SCRIPTS, assert_ends_on_signal, live_platoon, run_script

if TYPE_CHECKING:
    from rclpy.node import Node


@pytest.fixture(scope="module")
def running_platoon(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """A realtime platoon of three at 20 Hz that runs until the tests are done."""
    out = tmp_path_factory.mktemp("live")
    flags = ["--N", "3", "--hp", "0.5", "--mode", "realtime", "--dt", "0.05", "--duration", "100000"]
    with live_platoon(out, *flags):
        deadline = time.monotonic() + 60
        while not (out / "live" / "metadata.yaml").exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(2)
        yield


def test_list_shows_the_platoon_topics_with_their_types(running_platoon: None) -> None:
    result = run_script("topic.py", "list", "-t", "--spin-time", "8")
    assert result.returncode == 0, result.stderr
    lines = set(result.stdout.splitlines())
    for i in (1, 2, 3):
        assert f"/platoon/vehicle_{i}/state [platoon_msgs/msg/VehicleState]" in lines
        assert f"/platoon/vehicle_{i}/disturbance [platoon_msgs/msg/Disturbance]" in lines
    assert {"/platoon/leader/state [platoon_msgs/msg/VehicleState]", "/platoon/poses [geometry_msgs/msg/PoseArray]"} <= lines
    assert "/clock [rosgraph_msgs/msg/Clock]" in lines and "/platoon/config [platoon_msgs/msg/PlatoonConfig]" in lines


def test_the_live_graph_is_the_contract_s_picture(running_platoon: None) -> None:
    """Every publisher and subscription of the running platoon is one the contract's endpoints (the picture) list."""
    import rclpy

    expected = set(run_endpoints([(0, 2), (1, 3), (2,)]))  # bidirectional over bd, N = 3
    rclpy.init()
    try:
        node = rclpy.create_node("_graph_probe", enable_rosout=False, start_parameter_services=False)
        found: set[Endpoint] = set()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not expected <= found:
            rclpy.spin_once(node, timeout_sec=0.2)
            found = set()
            for topic in {endpoint.topic for endpoint in expected}:
                writers, readers = node.get_publishers_info_by_topic(topic), node.get_subscriptions_info_by_topic(topic)
                for publishes, infos in ((True, writers), (False, readers)):
                    found |= {Endpoint(f"{info.node_namespace}/{info.node_name}", topic, publishes) for info in infos}
        node.destroy_node()
    finally:
        rclpy.shutdown()
    config_watchers = {endpoint for endpoint in found - expected if endpoint.topic == "/platoon/config" and not endpoint.publishes}
    assert found - config_watchers == expected
    assert {endpoint.node for endpoint in config_watchers} <= {"/platoon/vehicle_1", "/platoon/vehicle_2", "/platoon/vehicle_3"}


def test_nodes_are_named_after_what_they_are(running_platoon: None) -> None:
    result = run_script("topic.py", "nodes", "--spin-time", "4")
    assert result.stdout.split() == ["/platoon/supervisor", "/platoon/vehicle_1", "/platoon/vehicle_2", "/platoon/vehicle_3"]


NODES_OF_A_GRAPH = [("player", "/bags"), ("player", "/bags"), ("_hidden", "/"), ("supervisor", "/platoon"), ("top", "/")]


def test_node_list_shows_every_node_as_ros2_node_list_does_two_of_one_name_too() -> None:
    assert node_list(NODES_OF_A_GRAPH) == ["/bags/player", "/bags/player", "/platoon/supervisor", "/top"]
    assert node_list(NODES_OF_A_GRAPH, include_hidden=True) == ["/_hidden", "/bags/player", "/bags/player", "/platoon/supervisor", "/top"]
    assert shared_names(node_list(NODES_OF_A_GRAPH)) == {"/bags/player": 2}


class _Graph:
    """What command_nodes asks of the tool's node and executor: the graph's names, and a spin that finds nothing new."""

    def get_node_names_and_namespaces(self) -> list[tuple[str, str]]:
        return NODES_OF_A_GRAPH

    def spin_once(self, timeout_sec: float) -> None:
        pass


@pytest.mark.parametrize("flags", [[], ["-a"], ["-c"], ["-c", "-a"]])
def test_nodes_prints_each_node_warns_of_a_shared_name_and_counts_them_all(capsys: pytest.CaptureFixture[str], flags: list[str]) -> None:
    args = build_parser().parse_args(["nodes", "--spin-time", "0.01", *flags])
    graph: Any = _Graph()
    command_nodes(graph, graph, args)
    out, err = capsys.readouterr()
    names = node_list(NODES_OF_A_GRAPH, include_hidden="-a" in flags)
    assert out == (f"{len(names)}\n" if "-c" in flags else "\n".join(names) + "\n")
    assert ("/bags/player (2 nodes)" in err and err.startswith("WARNING: ")) == ("-c" not in flags)


def test_echo_prints_a_field_of_each_message(running_platoon: None) -> None:
    result = run_script("topic.py", "echo", "/platoon/vehicle_1/state", "--field", "step", "--count", "3")
    assert result.returncode == 0, result.stderr
    steps = [int(line) for line in result.stdout.split("---") if line.strip()]
    assert len(steps) == 3 and steps == sorted(steps)
    whole = run_script("topic.py", "echo", "/platoon/config", "--count", "1")
    assert "num_vehicles: 3" in whole.stdout and "hp: 0.5" in whole.stdout


def test_echo_prints_valid_yaml_documents_in_block_style_as_ros2cli(running_platoon: None) -> None:
    """ros2 topic echo's form: YAML documents ended by ---, fields in order, lists in block style."""
    result = run_script("topic.py", "echo", "/platoon/config", "--once")
    assert result.returncode == 0, result.stderr
    assert result.stdout.endswith("---\n") and result.stdout.count("---") == 1
    document = yaml.safe_load(result.stdout.removesuffix("---\n"))
    assert list(document)[:3] == ["header", "run_id", "started"] and document["num_vehicles"] == 3
    assert document["header"]["frame_id"] == "platoon" and document["r"] == [1.0, 1.0, 1.0]
    assert "r:\n- 1.0\n- 1.0\n- 1.0\n" in result.stdout, "block-style lists"
    flow = run_script("topic.py", "echo", "/platoon/config", "--once", "--flow-style", "--no-str")
    assert "r: [1.0, 1.0, 1.0]" in flow.stdout and "run_id: '<string length: <" in flow.stdout
    no_arr = run_script("topic.py", "echo", "/platoon/config", "--once", "--no-arr")
    assert "r: '<sequence type: double, length: 3>'" in no_arr.stdout


def test_echo_filters_and_prints_csv(running_platoon: None) -> None:
    result = run_script("topic.py", "echo", "/platoon/vehicle_2/state", "--csv", "--filter", "m.step % 2 == 0", "--count", "4")
    assert result.returncode == 0, result.stderr
    rows = [line.split(",") for line in result.stdout.splitlines()]
    # header: sec, nanosec, frame_id; then run_id, index, step, the six float fields, link_age, law_in_use and the
    # tag's 16 bytes (ros2topic flattens an array into a column an element)
    assert len(rows) == 4 and all(len(row) == 30 and row[2] == "platoon" and row[4] == "2" for row in rows)
    assert all(int(row[5]) % 2 == 0 for row in rows)
    bad = run_script("topic.py", "echo", "/platoon/vehicle_2/state", "--filter", "m.(", "--count", "1")
    assert bad.returncode == 2 and "--filter" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.alone
def test_hz_measures_the_control_rate(running_platoon: None) -> None:
    result = run_script("topic.py", "hz", "/platoon/vehicle_2/state", "--duration", "6", "-w", "40")
    rates = [float(line.split(":")[1]) for line in result.stdout.splitlines() if line.startswith("average rate")]
    assert rates and rates[-1] == pytest.approx(20.0, rel=0.15)
    assert "\tmin: " in result.stdout and "window: 40" in result.stdout


@pytest.mark.alone
def test_hz_of_several_topics_is_a_table_and_a_filter_halves_the_rate(running_platoon: None) -> None:
    topics = ["/platoon/vehicle_1/state", "/platoon/vehicle_3/state"]
    result = run_script("topic.py", "hz", *topics, "--duration", "5", "--filter", "m.step % 2 == 0")
    assert result.returncode == 0, result.stderr
    assert all(f"Subscribed to [{topic}]" in result.stdout for topic in topics)
    rows = [line.split() for line in result.stdout.splitlines() if line.startswith("/platoon/vehicle_")]
    assert {row[0] for row in rows} == set(topics)
    assert float(rows[-1][1]) == pytest.approx(10.0, rel=0.2), "every second step of 20 Hz"
    assert any(line.split() == ["topic", "rate", "min_delta", "max_delta", "std_dev", "window"] for line in result.stdout.splitlines())


def test_info_counts_publishers_and_subscriptions(running_platoon: None) -> None:
    """-v prints each endpoint as rclpy's TopicEndpointInfo (what ros2cli prints): type hash, GID, every QoS policy."""
    result = run_script("topic.py", "info", "/platoon/vehicle_2/state", "-v", "--spin-time", "4")
    assert "Type: platoon_msgs/msg/VehicleState\n\nPublisher count: 1\n\n" in result.stdout
    assert "Subscription count: 3" in result.stdout, "vehicles 1 and 3 and the supervisor"
    assert "Reliability: RELIABLE" in result.stdout and "Durability: TRANSIENT_LOCAL" in result.stdout
    assert f"Topic type hash: {type_description_hash(STATE_TYPE)}" in result.stdout
    for line in ("GID: ", "Lifespan: ", "Deadline: ", "Liveliness: AUTOMATIC", "Liveliness lease duration: "):
        assert line in result.stdout, line
    short = run_script("topic.py", "info", "/platoon/vehicle_2/state", "--spin-time", "4")
    assert short.stdout == "Type: platoon_msgs/msg/VehicleState\nPublisher count: 1\nSubscription count: 3\n"


def test_an_unknown_topic_is_named(running_platoon: None) -> None:
    result = run_script("topic.py", "echo", "/platoon/vehicle_9/state", "--timeout", "1")
    assert result.returncode == 2 and "/platoon/vehicle_9/state" in result.stderr


def test_hz_statistics_are_ros2cli_s_over_its_window_and_none_once_a_topic_is_silent() -> None:
    from platoon_nodes.graph import Rates, hz_table

    rates = Rates(window=3)
    assert rates.statistics() is None, "waiting for a second message"
    for t in (0.0, 0.1, 0.3, 0.6, 1.0):
        rates.arrived(t)
    rate, low, high, deviation, window = rates.statistics() or (0.0, 0.0, 0.0, 0.0, 0)
    assert window == 3 and (low, high) == pytest.approx((0.2, 0.4)) and rate == pytest.approx(1 / 0.3)
    assert deviation == pytest.approx((2 / 3) ** 0.5 * 0.1)
    assert rates.statistics() is None, "no new message since: the tool prints 'no new messages'"
    table = hz_table({"/a": (10.0, 0.1, 0.1, 0.0, 5)}).splitlines()
    assert table[0].split() == ["topic", "rate", "min_delta", "max_delta", "std_dev", "window"] and set(table[1]) == {"="}
    assert table[2].split() == ["/a", "10.000", "0.100", "0.100", "0.00000", "5"]


def test_full_nodes_offer_parameter_services_and_lean_ones_do_not(tmp_path: Path) -> None:
    """--full-nodes is for ros2 param and rqt_console; the default lean nodes have no services to discover."""
    import rclpy

    # a namespace of its own: the module's running platoon is in /platoon
    flags = ["--N", "2", "--hp", "0.5", "--mode", "realtime", "--duration", "100000", "--namespace", "/full"]
    for full in (True, False):
        with live_platoon(tmp_path / str(full), *flags, *(["--full-nodes"] if full else [])):
            rclpy.init()
            try:
                node = rclpy.create_node("_services_probe")
                names, seen = discover(node, full)
                node.destroy_node()
            finally:
                rclpy.shutdown()
        assert "/full/vehicle_1" in seen, "discovery saw the platoon"
        assert ("/full/vehicle_1/get_parameters" in names) == full, sorted(names)
        assert ("/full/supervisor/list_parameters" in names) == full


def discover(node: Node, full: bool) -> tuple[set[str], set[str]]:
    """The service and node names the graph shows once the platoon is seen (up to 60 s: start-up under load).

    Full nodes: until their parameter services appear too. Lean nodes: 5 s more of discovery after the nodes,
    time for services to appear if there were any.
    """
    import rclpy

    wanted = {"/full/vehicle_1/get_parameters", "/full/supervisor/list_parameters"}
    deadline = time.monotonic() + 60
    names: set[str] = set()
    seen: set[str] = set()
    seen_at: float | None = None
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.2)
        names = {name for name, _ in node.get_service_names_and_types()}
        seen = {f"{ns}/{name}".replace("//", "/") for name, ns in node.get_node_names_and_namespaces()}
        if "/full/vehicle_1" in seen and seen_at is None:
            seen_at = time.monotonic()
        # node names come from ros_discovery_info, services from endpoint discovery: either may be first
        if seen_at is not None and (wanted <= names if full else time.monotonic() > seen_at + 5):
            break
    return names, seen


@pytest.mark.alone
def test_hz_says_no_new_messages_once_the_publisher_falls_silent(tmp_path: Path) -> None:
    """A 6 s realtime run: rates while it runs, then "no new messages" (its vehicles have ended)."""
    import subprocess
    import sys

    from tests.helpers import SCRIPTS, start_spawn

    # a namespace of its own: the module's running platoon is in /platoon
    spawn = start_spawn(tmp_path, "short", "--N", "2", "--hp", "0.5", "--mode", "realtime", "--duration", "6", "--namespace", "/silent")
    try:
        hz = subprocess.run(
            [sys.executable, str(SCRIPTS / "topic.py"), "hz", "/silent/vehicle_1/state", "--duration", "16", "--timeout", "30"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        spawn.communicate(timeout=60)
    finally:
        if spawn.poll() is None:
            spawn.kill()
            spawn.wait()
    lines = hz.stdout.splitlines()
    assert spawn.returncode == 0 and hz.returncode == 0, hz.stderr
    rates = [i for i, line in enumerate(lines) if line.startswith("average rate")]
    silent = [i for i, line in enumerate(lines) if line == "no new messages"]
    assert rates and silent and min(silent) > max(rates), lines


@pytest.mark.alone
@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGINT])
def test_echo_waiting_for_a_publisher_ends_on_a_signal(how: signal.Signals) -> None:
    command = [sys.executable, str(SCRIPTS / "topic.py"), "echo", "/nobody/publishes/this", "--timeout", "120"]
    assert_ends_on_signal(command, how, lambda _: time.sleep(2))  # ROS has started, and it waits


@pytest.mark.alone
@pytest.mark.parametrize(("verb", "how"), [("echo", signal.SIGTERM), ("hz", signal.SIGINT)])
def test_receiving_from_a_live_topic_ends_on_a_signal(running_platoon: None, verb: str, how: signal.Signals) -> None:
    command = [sys.executable, str(SCRIPTS / "topic.py"), verb, "/platoon/vehicle_1/state", "--timeout", "60"]

    def receiving(process: subprocess.Popen[str]) -> None:
        assert process.stdout is not None and process.stdout.readline(), "it received nothing"

    assert_ends_on_signal(command, how, receiving)


def test_echo_given_the_type_before_the_run_prints_its_messages(tmp_path: Path) -> None:
    """As ``ros2 topic echo TOPIC TYPE``: subscribed before any publisher exists, it waits for the run (a realtime
    one: a lockstep run of a second can be over before discovery has matched a reader made before it)."""
    command = [sys.executable, str(SCRIPTS / "topic.py"), "echo", "/early/vehicle_1/state", STATE_TYPE, "--once", "--field", "index"]
    echo = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(2)  # subscribed, with nothing to match yet
        # 8 s of states: a loaded machine may take seconds to match the waiting reader with the run's writer
        flags = ["--N", "2", "--mode", "realtime", "--duration", "8", "--namespace", "/early", "--out", str(tmp_path), "--quiet"]
        run = run_script("spawn_platoon.py", *flags)
        out, err = echo.communicate(timeout=30)
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()
    assert run.returncode == 0, run.stderr
    assert echo.returncode == 0 and out == "1\n---\n", out + err


def test_echo_names_a_type_that_is_not_installed() -> None:
    result = run_script("topic.py", "echo", "/t", "platoon_msgs/msg/NoSuchType", "--once")
    assert result.returncode == 2 and "argument message_type: no message type 'platoon_msgs/msg/NoSuchType'" in result.stderr


def test_list_counts_and_details_the_topics_and_type_and_find_look_them_up(running_platoon: None) -> None:
    """ros2 topic list -c / -v and type, on the live graph (find reads what list does: the unit test below)."""
    count = run_script("topic.py", "list", "-c", "--spin-time", "3")
    verbose = run_script("topic.py", "list", "-v", "--spin-time", "3").stdout
    named = {line.split()[1] for line in verbose.splitlines() if line.startswith(" * ")}
    assert int(count.stdout) >= 12 and abs(int(count.stdout) - len(named)) <= 1  # discovery may still add one
    published, subscribed = verbose.split("Subscribed topics:")
    assert published.startswith("Published topics:\n")
    assert " * /platoon/vehicle_2/state [platoon_msgs/msg/VehicleState] 1 publisher\n" in published
    assert " * /platoon/vehicle_2/state [platoon_msgs/msg/VehicleState] 3 subscribers\n" in subscribed  # recorder, 1 and 3
    kind = run_script("topic.py", "type", "/platoon/config", "--spin-time", "3")
    assert (kind.returncode, kind.stdout) == (0, "platoon_msgs/msg/PlatoonConfig\n")


class _Topics(_Graph):
    """What the topic verbs ask of the graph: its topics and types (a hidden one among them)."""

    def get_topic_names_and_types(self) -> list[tuple[str, list[str]]]:
        return [("/b", ["pkg/msg/B"]), ("/a", ["pkg/msg/A"]), ("/_hidden/c", ["pkg/msg/A"]), ("/d", ["pkg/msg/A", "pkg/msg/D"])]


@pytest.mark.parametrize(
    ("argv", "printed", "code"),
    [
        (["type", "/d"], "pkg/msg/A\npkg/msg/D\n", 0),
        (["type", "/nothing"], "", 1),
        (["type", "/_hidden/c"], "", 1),
        (["type", "/_hidden/c", "--include-hidden-topics"], "pkg/msg/A\n", 0),
        (["find", "pkg/msg/A"], "/a\n/d\n", None),
        (["find", "pkg/msg/A", "-c"], "2\n", None),
        (["find", "pkg/msg/A", "-c", "--include-hidden-topics"], "3\n", None),
        (["list", "-c"], "3\n", None),
        (["list", "-t"], "/a [pkg/msg/A]\n/b [pkg/msg/B]\n/d [pkg/msg/A, pkg/msg/D]\n", None),
    ],
)
def test_type_find_and_list_read_the_graph_as_ros2cli_does(
    capsys: pytest.CaptureFixture[str], argv: list[str], printed: str, code: int | None
) -> None:
    args = build_parser().parse_args([*argv, "--spin-time", "0.01"])
    graph: Any = _Topics()
    command = {"type": command_type, "find": command_find, "list": command_list}[args.command]
    assert command(graph, graph, args) == code
    assert capsys.readouterr().out == printed


@pytest.mark.alone
def test_bw_and_delay_measure_a_live_topic(running_platoon: None) -> None:
    bw = run_script("topic.py", "bw", "/platoon/vehicle_1/state", "--duration", "3.5")
    assert bw.returncode == 0, bw.stderr
    assert bw.stdout.startswith("Subscribed to [/platoon/vehicle_1/state]\n")
    rate, sizes = bw.stdout.splitlines()[-2:]
    size = len(StateCodec("x" * 12).encode(0, 1, 0, (0.0,) * 6))  # a state of this run's 12-character run ID
    shown = f"{size / 1000:.2f} KB" if " KB/s" in rate else f"{size} B"  # the rate's unit for every figure
    assert rate.endswith("messages") and f"Message size mean: {shown} min: {shown} max: {shown}" in sizes
    per_second = float(rate.split()[0]) * (1000 if " KB/s" in rate else 1)
    assert 0.8 * 20 * size < per_second < 1.25 * 20 * size, "20 states a second"
    delay = run_script("topic.py", "delay", "/platoon/vehicle_1/state", "--duration", "3.5")
    assert delay.returncode == 0, delay.stderr
    average = float(delay.stdout.split("average delay:")[-1].split()[0])
    assert 0 <= average < 0.5, "realtime states are stamped with the wall clock as they are sent"
    poses = run_script("topic.py", "delay", "/clock", "--duration", "1")
    assert poses.returncode == 2 and "has no header.stamp" in poses.stderr


def test_bandwidth_and_delay_are_reported_as_ros2cli_reports_them() -> None:
    bandwidth = Bandwidth(window=100)
    assert bandwidth.report(1.0) is None
    for k in range(11):
        bandwidth.arrived(50, 0.1 * k)
    assert bandwidth.report(1.0) == "550 B/s from 11 messages\n\tMessage size mean: 50 B min: 50 B max: 50 B"
    bandwidth.arrived(1500, 1.0)  # 1000 B/s and more: every figure in KB
    assert bandwidth.report(1.1) == "1.86 KB/s from 12 messages\n\tMessage size mean: 0.17 KB min: 0.05 KB max: 1.50 KB"
    delays = Delays(window=3)
    delays.arrived(0, 5_000_000)
    assert delays.report() is None, "the first message only starts the count"
    for stamp, now in ((0, 10_000_000), (0, 20_000_000), (0, 30_000_000), (0, 40_000_000)):
        delays.arrived(stamp, now)
    assert delays.report() == "average delay: 0.030\n\tmin: 0.020s max: 0.040s std dev: 0.00816s window: 3"
    assert delays.report() == "no new messages"
    counted = [("/a", ["pkg/msg/A"], 2, 0), ("/b", ["pkg/msg/B"], 1, 1)]
    published = "Published topics:\n * /a [pkg/msg/A] 2 publishers\n * /b [pkg/msg/B] 1 publisher\n"
    assert endpoint_listing(counted, publishers=True) == published
    assert endpoint_listing(counted, publishers=False) == "Subscribed topics:\n * /b [pkg/msg/B] 1 subscriber\n"


def test_pub_publishes_what_echo_receives_between_processes() -> None:
    """ros2 topic pub into ros2 topic echo: the YAML values filled in, the header stamped at each publication
    (``header: auto``), waiting for the echo's subscription (as ros2cli does given ``-t``), as many times as asked, with
    the QoS asked for (the platoon's state topics are transient local)."""
    topic = "/pub_test/state"
    command = [sys.executable, str(SCRIPTS / "topic.py"), "echo", topic, STATE_TYPE, "--count", "3", "--csv"]
    echo = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        values = "{header: auto, run_id: forged, index: 3, step: 7, position: 12.5}"
        pub = run_script(
            "topic.py",
            "pub",
            topic,
            STATE_TYPE,
            values,
            "-t",
            "3",
            "-r",
            "20",
            "--max-wait-time-secs",
            "20",
            "--qos-durability",
            "transient_local",
            # pub has matched echo's reader when it starts, but echo may not have matched pub's writer yet: on a loaded
            # machine 0.1 s (the default) is too short for the history to reach it before the writer is gone
            "--keep-alive",
            "2",
        )
        out, err = echo.communicate(timeout=30)
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()
    assert pub.returncode == 0, pub.stdout + pub.stderr
    printed = pub.stdout.split("publisher: beginning loop\n")[1]
    assert printed.count("publishing #") == 3 and "platoon_msgs.msg.VehicleState(" in printed and "position=12.5" in printed
    rows = [line.split(",") for line in out.splitlines() if line != "---"]
    assert echo.returncode == 0 and len(rows) == 3, out + err
    assert {tuple(row[3:7]) for row in rows} == {("forged", "3", "7", "12.5")}
    stamps = [int(row[0]) + int(row[1]) * 1e-9 for row in rows]
    assert all(abs(stamp - time.time()) < 60 for stamp in stamps) and stamps == sorted(stamps) and len(set(stamps)) == 3, (
        "stamped each time"
    )


@pytest.mark.parametrize(
    ("values", "said"),
    [
        ("[1, 2]", "needs to be a dictionary"),
        ("{speed: 1}", "Failed to populate field: speed: VehicleState has no such field"),
        ("{a: [", "not YAML"),
    ],
)
def test_pub_refuses_values_that_do_not_fill_the_message(values: str, said: str) -> None:
    result = run_script("topic.py", "pub", "/pub_test/bad", STATE_TYPE, values, "-1")
    assert result.returncode == 2 and said in result.stderr and "Traceback" not in result.stderr, result.stderr
