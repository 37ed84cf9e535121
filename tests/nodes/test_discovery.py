"""Beyond LOCALHOST's reach of about 32 participants, a run brings its own Fast DDS discovery server."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest

from platoon_core.common.errors import ParameterError
from platoon_nodes.discovery import LOCALHOST_PARTICIPANTS, SERVER_LEASE, Discovery, DiscoveryServer, choose
from platoon_nodes.middleware import for_server, with_lease
from tests.helpers import assert_equals_reference, default_receive_buffer, run_script

SCENARIO = ["--hp", "0.5", "--leader", "step:speed=1", "--disturbance", "pulse:vehicle=2,force=1,start=0.2,width=0.3", "--duration", "2"]
LOCALHOST = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


@pytest.mark.parametrize(
    ("requested", "processes", "env", "whole_run", "chosen"),
    [
        (Discovery.AUTO, LOCALHOST_PARTICIPANTS - 1, LOCALHOST, True, Discovery.ROS),
        (Discovery.AUTO, LOCALHOST_PARTICIPANTS, LOCALHOST, True, Discovery.SERVER),
        (Discovery.AUTO, 100, {}, True, Discovery.SERVER),  # LOCALHOST is the launcher's default
        (Discovery.AUTO, 100, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, True, Discovery.ROS),
        (Discovery.AUTO, 100, {**LOCALHOST, "ROS_DISCOVERY_SERVER": "10.0.0.1:11811"}, True, Discovery.ROS),
        (Discovery.SERVER, 2, LOCALHOST, True, Discovery.SERVER),
        (Discovery.ROS, 100, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, False, Discovery.ROS),
    ],
)
def test_the_discovery_a_layout_gets(requested: Discovery, processes: int, env: dict[str, str], whole_run: bool, chosen: Discovery) -> None:
    assert choose(requested, processes, env, whole_run) == chosen


@pytest.mark.parametrize(
    ("requested", "processes", "whole_run", "argument"),
    [
        (Discovery.ROS, LOCALHOST_PARTICIPANTS, True, "processes"),  # LOCALHOST cannot reach them all
        (Discovery.AUTO, LOCALHOST_PARTICIPANTS, False, "processes"),  # another host's processes: no local server helps
        (Discovery.SERVER, 2, False, "discovery"),
    ],
)
def test_a_layout_no_discovery_reaches_is_refused(requested: Discovery, processes: int, whole_run: bool, argument: str) -> None:
    with pytest.raises(ParameterError) as refused:
        choose(requested, processes, LOCALHOST, whole_run)
    assert refused.value.name == argument


def server_ports(text: str) -> list[str]:
    return re.findall(r"discovery server at 127\.0\.0\.1:(\d+)", text)


def assert_no_server_left(port: str) -> None:
    left = subprocess.run(["pgrep", "-f", f"fast-discovery-server .* -p {port}$"], capture_output=True, text=True)
    assert left.stdout == "", f"the run's discovery server (port {port}) outlived it"


@pytest.mark.parametrize(
    ("N", "flags"),
    [
        (LOCALHOST_PARTICIPANTS + 9, []),  # auto: more processes than LOCALHOST reaches
        (3, ["--discovery", "server"]),
    ],
    ids=["40-processes-auto", "3-processes-asked"],
)
def test_a_run_over_its_own_discovery_server_equals_the_reference(tmp_path: Path, N: int, flags: list[str]) -> None:
    args = ["--N", str(N), *SCENARIO]
    result = run_script("spawn_platoon.py", *args, "--processes", str(N), *flags, "--out", str(tmp_path), "--name", "ros", timeout=200)
    assert result.returncode == 0, result.stdout + result.stderr
    (port,) = server_ports(result.stderr)
    assert_no_server_left(port)
    assert_equals_reference(tmp_path / "ros", *args)


def test_a_run_within_localhost_reach_uses_no_server(tmp_path: Path) -> None:
    result = run_script("spawn_platoon.py", "--N", "3", *SCENARIO, "--processes", "3", "--out", str(tmp_path), "--name", "ros", timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert server_ports(result.stderr) == []


def receive_buffers(pid: int) -> list[int]:
    """The receive buffers of process ``pid``'s UDP sockets, as the kernel accounts them (``ss``'s rb) [bytes]."""
    listing = subprocess.run(["ss", "-uampn"], capture_output=True, text=True, check=True).stdout
    buffers, owned = [], False
    for line in listing.splitlines():
        if "users:((" in line:
            owned = f"pid={pid}," in line
        elif owned and (match := re.search(r"skmem:\(r\d+,rb(\d+)", line)):
            buffers.append(int(match.group(1)))
    return buffers


@pytest.mark.parametrize("profiles", [True, False], ids=["the-runs-profile", "no-profile"])
def test_the_runs_server_listens_with_the_runs_socket_buffers(tmp_path: Path, profiles: bool) -> None:
    """The server is where a 100-process run overflowed: without the profile it keeps the system's default."""
    xml = for_server(with_lease(SERVER_LEASE, tmp_path / "clients.xml"), tmp_path / "server.xml") if profiles else None
    server = DiscoveryServer()
    server.start(os.environ, xml)
    assert server.process is not None
    try:
        buffers = receive_buffers(server.process.pid)
    finally:
        server.process.kill()
        server.process.wait()
    default = default_receive_buffer()
    assert buffers, "the server has UDP sockets"
    assert (max(buffers) > default) == profiles, (buffers, default)
