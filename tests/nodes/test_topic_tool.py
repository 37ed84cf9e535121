"""scripts/topic.py shows the live graph the way ros2cli would."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest

from tests.helpers import live_platoon, run_script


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
    result = run_script("topic.py", "list", "-t", "--spin-time", "3")
    assert result.returncode == 0, result.stderr
    lines = set(result.stdout.splitlines())
    for i in (1, 2, 3):
        assert f"/platoon/vehicle_{i}/state [platoon_msgs/msg/VehicleState]" in lines
        assert f"/platoon/vehicle_{i}/disturbance [platoon_msgs/msg/Disturbance]" in lines
    assert {"/platoon/leader/state [platoon_msgs/msg/VehicleState]", "/platoon/poses [geometry_msgs/msg/PoseArray]"} <= lines
    assert "/clock [rosgraph_msgs/msg/Clock]" in lines and "/platoon/config [platoon_msgs/msg/PlatoonConfig]" in lines


def test_nodes_are_named_after_what_they_are(running_platoon: None) -> None:
    result = run_script("topic.py", "nodes", "--spin-time", "3")
    assert result.stdout.split() == ["/platoon/supervisor", "/platoon/vehicle_1", "/platoon/vehicle_2", "/platoon/vehicle_3"]


def test_echo_prints_a_field_of_each_message(running_platoon: None) -> None:
    result = run_script("topic.py", "echo", "/platoon/vehicle_1/state", "--field", "step", "--count", "3")
    assert result.returncode == 0, result.stderr
    steps = [int(line) for line in result.stdout.split("---") if line.strip()]
    assert len(steps) == 3 and steps == sorted(steps)
    whole = run_script("topic.py", "echo", "/platoon/config", "--count", "1")
    assert "num_vehicles: 3" in whole.stdout and "hp: 0.5" in whole.stdout


def test_hz_measures_the_control_rate(running_platoon: None) -> None:
    result = run_script("topic.py", "hz", "/platoon/vehicle_2/state", "--duration", "6", "--window", "40")
    rates = [float(line.split(":")[1]) for line in result.stdout.splitlines() if line.startswith("average rate")]
    assert rates and rates[-1] == pytest.approx(20.0, rel=0.15)


def test_info_counts_publishers_and_subscriptions(running_platoon: None) -> None:
    result = run_script("topic.py", "info", "/platoon/vehicle_2/state", "-v", "--spin-time", "3")
    assert "Type: platoon_msgs/msg/VehicleState" in result.stdout
    assert "Publisher count: 1" in result.stdout
    assert "Subscription count: 3" in result.stdout, "vehicles 1 and 3 and the supervisor"
    assert "Reliability: RELIABLE" in result.stdout and "Durability: TRANSIENT_LOCAL" in result.stdout


def test_an_unknown_topic_is_named(running_platoon: None) -> None:
    result = run_script("topic.py", "echo", "/platoon/vehicle_9/state", "--timeout", "1")
    assert result.returncode == 2 and "/platoon/vehicle_9/state" in result.stderr
