"""scripts/service.py calls and lists services as ros2cli's ros2 service does: the player commands of the replay how-to run."""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Iterator

import pytest
from hypothesis import given
from hypothesis import strategies as st
from rclpy.serialization import serialize_message

from platoon_nodes import service
from tests.fuzzing import budget
from tests.helpers import ROOT, SCRIPTS, assert_ends_on_signal, run_script

GOLDEN = ROOT / "tests" / "golden" / "noise"


@pytest.fixture(scope="module")
def paused_player() -> Iterator[None]:
    """replay_bag.py of a committed bag, paused and looping, until the module's tests are done."""
    player = subprocess.Popen(
        [sys.executable, str(SCRIPTS / "replay_bag.py"), str(GOLDEN), "-p", "-l", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    try:
        yield
    finally:
        player.send_signal(signal.SIGINT)
        try:
            player.wait(timeout=30)
        except subprocess.TimeoutExpired:
            player.kill()
            player.wait()


def call(*arguments: str) -> subprocess.CompletedProcess[str]:
    return run_script("service.py", "call", *arguments, timeout=60)


def test_the_player_answers_as_ros2_service_call_prints_it(paused_player: None) -> None:
    paused = call("/rosbag2_player/is_paused", "rosbag2_interfaces/srv/IsPaused")
    assert paused.returncode == 0, paused.stderr
    assert "requester: making request: rosbag2_interfaces.srv.IsPaused_Request()\n" in paused.stdout
    assert "response:\nrosbag2_interfaces.srv.IsPaused_Response(paused=True)\n" in paused.stdout
    burst = call("/rosbag2_player/burst", "rosbag2_interfaces/srv/Burst", "{num_messages: 5}")
    assert "Burst_Response(actually_burst=5)" in burst.stdout, burst.stdout + burst.stderr
    seek = call("/rosbag2_player/seek", "rosbag2_interfaces/srv/Seek", "{time: {sec: 5}}")
    assert "Seek_Request(time=builtin_interfaces.msg.Time(sec=5, nanosec=0))" in seek.stdout and "success=True" in seek.stdout
    rate = call("/rosbag2_player/set_rate", "rosbag2_interfaces/srv/SetRate", "{rate: 2}")  # an integer for a float64
    assert "SetRate_Request(rate=2.0)" in rate.stdout and "success=True" in rate.stdout


def test_list_shows_the_player_s_services_and_hides_its_own(paused_player: None) -> None:
    listed = run_script("service.py", "list", "-t", "--spin-time", "4", timeout=60).stdout.splitlines()  # discovery on a loaded machine
    assert "/rosbag2_player/pause [rosbag2_interfaces/srv/Pause]" in listed
    assert not [line for line in listed if "_platoon_service" in line]


@pytest.mark.parametrize(
    ("arguments", "said"),
    [
        (["/x", "nope/srv/Nope"], "argument service_type: 'nope/srv/Nope' is not a service type that is installed"),
        (["/x", "rosbag2_interfaces/srv/Burst", "{num_mesages: 5}"], "failed to populate field: num_mesages: Burst_Request has no such"),
        (
            ["/x", "rosbag2_interfaces/srv/SetRate", "{rate: fast}"],
            "failed to populate field: rate: 'fast' does not fit the field of type double",
        ),
    ],
)
def test_a_bad_type_or_value_is_named(arguments: list[str], said: str) -> None:
    result = call(*arguments)
    assert result.returncode == 2 and said in result.stderr and "Traceback" not in result.stderr, result.stderr


@pytest.mark.alone
@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM])
def test_waiting_for_a_service_ends_on_a_signal(how: signal.Signals) -> None:
    command = [sys.executable, str(SCRIPTS / "service.py"), "call", "/nobody/serves", "rosbag2_interfaces/srv/Pause"]

    def waits(process: subprocess.Popen[str]) -> None:
        assert process.stdout is not None and process.stdout.readline() == "waiting for service to become available...\n"

    assert_ends_on_signal(command, how, waits)


#: Any YAML a user may type for a request: scalars, lists and mappings of them, under the fields' names and others.
YAML_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.sampled_from(["sec", "nanosec", "x"]), inner, max_size=3),
    max_leaves=5,
)
REQUESTS = ["rosbag2_interfaces/srv/Burst", "rosbag2_interfaces/srv/Seek", "rosbag2_interfaces/srv/SetRate"]


@budget(200)
@given(kind=st.sampled_from(REQUESTS), values=st.dictionaries(st.sampled_from(["num_messages", "time", "rate", "x"]), YAML_VALUES))
def test_any_request_values_fill_a_request_that_serializes_or_are_refused_naming_the_field(kind: str, values: dict[str, object]) -> None:
    request = service.service_class(kind).Request()
    try:
        service.fill(request, values)
    except service.FieldError as error:
        assert str(error).split(":")[0].split(".")[0] in values, error
        return
    serialize_message(request)  # a request the client could send
