"""replay_bag.py republishes a bag byte for byte, in order, at the recorded pace scaled by --rate."""

from __future__ import annotations

import contextlib
import io
import json
import pickle
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import pytest
from rclpy.duration import Duration
from rclpy.qos import LivelinessPolicy, ReliabilityPolicy

from platoon_core.bag.playback import Selection, load
from platoon_core.bag.writer import BagWriter
from platoon_core.graph.qos import Qos
from platoon_nodes import replay
from tests.helpers import ROOT, run_script, script_here


def recorded_run(out: Path, mode: str) -> Path:
    flags = ["--N", "3", "--hp", "0.5", "--mode", mode, "--dt", "0.02", "--duration", "2", "--out", str(out), "--name", mode, "--quiet"]
    result = run_script("spawn_platoon.py", *flags)
    assert result.returncode == 0, result.stdout + result.stderr
    return out / mode


@pytest.fixture(scope="module")
def realtime_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return recorded_run(tmp_path_factory.mktemp("bags"), "realtime")


@pytest.fixture(scope="module")
def lockstep_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A lockstep run: it ran much faster than real time, and its bag is on the simulation clock."""
    return recorded_run(tmp_path_factory.mktemp("bags"), "lockstep")


def replay_and_listen(bag: Path, tmp_path: Path, *flags: str) -> tuple[list[tuple[str, float, bytes]], str]:
    pattern = "^/platoon/(vehicle_[0-9]+|leader)/state$"
    messages, topics, _ = load(bag, Selection(regex=pattern))
    spec = {
        "topics": {name: {"type": info.msgtype, "qos": info.qos} for name, info in topics.items()},
        "count": len(messages),
        "timeout": 60,
    }
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    listener = subprocess.Popen(
        [sys.executable, "-m", "tests.nodes.listener", str(tmp_path / "spec.json"), str(tmp_path / "got.pickle")],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert listener.stdout is not None and listener.stdout.readline().strip() == "ready"
        replay = run_script("replay_bag.py", str(bag), "-e", pattern, "--wait-for-subscribers", "30", "--delay", "1", "--quiet", *flags)
        assert replay.returncode == 0, replay.stdout + replay.stderr
        listener.wait(timeout=60)
    finally:
        if listener.poll() is None:
            listener.kill()
            listener.wait()
    received = pickle.loads((tmp_path / "got.pickle").read_bytes())
    return received, replay.stdout


def test_every_message_arrives_in_order_byte_for_byte(realtime_bag: Path, tmp_path: Path) -> None:
    messages, _, _ = load(realtime_bag, Selection(regex="^/platoon/(vehicle_[0-9]+|leader)/state$"))
    received, out = replay_and_listen(realtime_bag, tmp_path)
    expected: dict[str, list[bytes]] = defaultdict(list)
    for m in messages:
        expected[m.topic].append(m.data)
    got: dict[str, list[bytes]] = defaultdict(list)
    for topic, _, data in received:
        got[topic].append(data)
    assert set(got) == set(expected) == {"/platoon/leader/state", *(f"/platoon/vehicle_{i}/state" for i in (1, 2, 3))}
    for topic in expected:
        assert got[topic] == expected[topic], f"{topic}: every message, in order, byte for byte"
    assert f"replayed {len(messages)} messages" in out


@pytest.mark.parametrize("recorded", ["realtime_bag", "lockstep_bag"])
def test_rate_one_takes_the_run_time_and_rate_two_half(recorded: str, tmp_path: Path, request: pytest.FixtureRequest) -> None:
    """At rate 1 a replay takes the run's time: the wall time of a realtime run, the simulated time of a lockstep one."""
    bag = request.getfixturevalue(recorded)
    messages, _, _ = load(bag)
    logged = {m.data: m.log_time / 1e9 for m in messages}
    for rate in (1.0, 2.0):
        (tmp_path / str(rate)).mkdir()
        received, _ = replay_and_listen(bag, tmp_path / str(rate), "--rate", str(rate))
        # wall time between the 20th and the last arrival, against the bag time between them
        (_, first_wall, first), (_, last_wall, last) = received[20], received[-1]
        bag_span = logged[last] - logged[first]
        assert bag_span > 1.5, "the bag covers about 2 s"
        assert (last_wall - first_wall) == pytest.approx(bag_span / rate, rel=0.1), f"--rate {rate}"


def test_replay_names_what_is_wrong_with_its_input(tmp_path: Path, realtime_bag: Path) -> None:
    missing = script_here("replay_bag.py", str(tmp_path / "none"))
    assert missing.returncode == 2 and "no such bag directory or .mcap file" in missing.stderr
    nothing = script_here("replay_bag.py", str(realtime_bag), "-e", "^/nothing$")
    assert nothing.returncode == 2 and "no message to replay" in nothing.stderr
    for flags, name in ((["--rate", "0"], "--rate"), (["--remap", "a=b"], "--remap"), (["--start-offset", "-1"], "--start-offset")):
        bad = script_here("replay_bag.py", str(realtime_bag), *flags)
        assert bad.returncode == 2 and name in bad.stderr, bad.stderr


CALL = """
import json, sys, rclpy
from rosbag2_interfaces import srv
from builtin_interfaces.msg import Time
rclpy.init()
node = rclpy.create_node("player_remote")
for name, fields in json.loads(sys.argv[1]):
    kind = getattr(srv, "".join(part.title() for part in name.split("_")))
    client = node.create_client(kind, "/rosbag2_player/" + name)
    assert client.wait_for_service(timeout_sec=30), name
    request = kind.Request()
    for key, value in fields.items():
        setattr(request, key, Time(sec=value // 10**9, nanosec=value % 10**9) if key == "time" else value)
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=30)
    response = future.result()
    print(json.dumps([name, {key: getattr(response, key) for key in response.get_fields_and_field_types()}]), flush=True)
"""


def call_player(*calls: tuple[str, dict[str, object]]) -> list[tuple[str, dict[str, object]]]:
    """Call the replay's rosbag2_player services, with rosbag2_interfaces types, from another process."""
    done = subprocess.run([sys.executable, "-c", CALL, json.dumps(calls)], capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stdout + done.stderr
    return [tuple(json.loads(line)) for line in done.stdout.splitlines()]  # type: ignore[misc]


def test_a_paused_replay_is_driven_by_rosbag2_s_player_services(realtime_bag: Path, tmp_path: Path) -> None:
    """Step, burst, rate, seek and resume, as `ros2 service call /rosbag2_player/...` would drive ros2 bag play."""
    pattern = "^/platoon/leader/state$"
    messages, topics, _ = load(realtime_bag, Selection(regex=pattern))
    seek_to = messages[2]
    expected = messages[:8] + messages[2:]  # three steps, a burst of five, then back to the third and on to the end
    spec = {"topics": {n: {"type": i.msgtype, "qos": i.qos} for n, i in topics.items()}, "count": len(expected), "timeout": 90}
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    listener = subprocess.Popen(
        [sys.executable, "-m", "tests.nodes.listener", str(tmp_path / "spec.json"), str(tmp_path / "got.pickle")],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
    )
    replay = subprocess.Popen(
        [sys.executable, str(ROOT / "scripts/replay_bag.py"), str(realtime_bag), "-e", pattern, "--start-paused", "--quiet"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert listener.stdout is not None and listener.stdout.readline().strip() == "ready"
        answers = call_player(
            ("is_paused", {}),
            *[("play_next", {})] * 3,
            ("burst", {"num_messages": 5}),
            ("get_rate", {}),
            ("set_rate", {"rate": 0.0}),
            ("set_rate", {"rate": 4.0}),
            ("get_rate", {}),
            ("seek", {"time": seek_to.log_time}),
            ("play", {}),
        )
        assert answers == [
            ("is_paused", {"paused": True}),
            *[("play_next", {"success": True})] * 3,
            ("burst", {"actually_burst": 5}),
            ("get_rate", {"rate": 1.0}),
            ("set_rate", {"success": False}),
            ("set_rate", {"success": True}),
            ("get_rate", {"rate": 4.0}),
            ("seek", {"success": True}),
            ("play", {"success": False}),
        ]
        time.sleep(1)
        assert replay.poll() is None, "still paused"
        assert call_player(("resume", {}), ("is_paused", {})) == [("resume", {}), ("is_paused", {"paused": False})]
        out, _ = replay.communicate(timeout=60)
        listener.wait(timeout=60)
    finally:
        for process in (replay, listener):
            if process.poll() is None:
                process.kill()
                process.wait()
    assert replay.returncode == 0 and f"replayed {len(expected)} messages" in out
    received = pickle.loads((tmp_path / "got.pickle").read_bytes())
    assert [data for _, _, data in received] == [m.data for m in expected], "in order, after the steps, the burst and the seek"


def test_the_stop_service_ends_the_replay(realtime_bag: Path) -> None:
    replay = subprocess.Popen(
        [sys.executable, str(ROOT / "scripts/replay_bag.py"), str(realtime_bag), "--start-paused", "--quiet"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert call_player(("play_next", {}), ("stop", {})) == [("play_next", {"success": True}), ("stop", {})]
        out, _ = replay.communicate(timeout=30)
    finally:
        if replay.poll() is None:
            replay.kill()
            replay.wait()
    assert replay.returncode == 0 and "replayed 1 messages" in out


STRING = b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00"  # a serialized std_msgs/msg/String


@pytest.fixture(scope="module")
def nothing_to_play(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A bag with a topic and no message, and one whose topic /quiet holds none (/chatter holds one)."""
    root = tmp_path_factory.mktemp("nothing")
    empty = BagWriter(root / "empty")
    empty.add_topic("/chatter", "std_msgs/msg/String", Qos())
    empty.close()
    quiet = BagWriter(root / "quiet")
    for topic in ("/chatter", "/quiet"):
        quiet.add_topic(topic, "std_msgs/msg/String", Qos())
    quiet.write("/chatter", 1_000_000_000, STRING)
    quiet.close()
    return root


@pytest.mark.parametrize(("bag", "flags"), [("empty", []), ("quiet", ["--topics", "/quiet"])])
def test_a_loop_with_nothing_to_play_plays_nothing_and_ends(nothing_to_play: Path, bag: str, flags: list[str]) -> None:
    """Every pass would end at once: the loop ends after the first, instead of spinning on the CPU."""
    result = run_script("replay_bag.py", str(nothing_to_play / bag), "--loop", "--quiet", *flags, timeout=30)
    assert result.returncode == 0 and "replayed 0 messages" in result.stdout, result.stdout + result.stderr
    assert "has no message of the chosen topics to play; not looping" in result.stderr


def test_a_qos_override_file_that_gives_a_topic_twice_is_refused(nothing_to_play: Path, tmp_path: Path) -> None:
    overrides = tmp_path / "qos.yaml"
    overrides.write_text("/chatter:\n  depth: 5\n/quiet:\n  depth: 1\n/chatter:\n  reliability: best_effort\n")
    with pytest.raises(ValueError) as refused:
        replay.qos_overrides(str(overrides))
    assert str(refused.value) == f"--qos-profile-overrides-path: {overrides}: the key '/chatter' is given twice, at line 1 and at line 5"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert replay.main([str(nothing_to_play / "quiet"), "--qos-profile-overrides-path", str(overrides)]) == 2
    assert "the key '/chatter' is given twice" in err.getvalue()


@pytest.mark.parametrize(
    ("text", "said"), [("reliabilty: reliable", "unexpected key 'reliabilty'"), ("depth: -1", "depth: must be an integer >= 0")]
)
def test_a_qos_override_ros2bag_refuses_ends_the_replay_before_it_starts(
    nothing_to_play: Path, tmp_path: Path, text: str, said: str
) -> None:
    overrides = tmp_path / "qos.yaml"
    overrides.write_text(f"/quiet:\n  {text}\n")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert replay.main([str(nothing_to_play / "quiet"), "--qos-profile-overrides-path", str(overrides)]) == 2
    assert f"--qos-profile-overrides-path: {overrides}: /quiet: {said}" in err.getvalue() and "Traceback" not in err.getvalue()


def test_every_policy_of_an_override_reaches_the_publisher_s_profile() -> None:
    override = {"reliability": "best_effort", "liveliness": "manual_by_topic", "depth": 3}
    override |= {name: {"sec": 2, "nsec": 5} for name in ("deadline", "lifespan", "liveliness_lease_duration")}
    profile = replay.recorded_profile(override)
    assert (profile.reliability, profile.liveliness, profile.depth) == (ReliabilityPolicy.BEST_EFFORT, LivelinessPolicy.MANUAL_BY_TOPIC, 3)
    assert profile.deadline == profile.lifespan == profile.liveliness_lease_duration == Duration(seconds=2, nanoseconds=5)
    recorded = replay.recorded_profile(Qos(reliability="reliable", durability="transient_local", depth=1).profile())
    assert recorded.deadline == Duration(), "the recorded infinite deadline is rmw's default"
