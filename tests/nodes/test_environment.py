"""The environment a platoon process starts ROS with: every variable it reads is usable, or named with exit 2.

The rules run in-process (platoon_nodes.environment); the scripts are run where what is checked is the process
itself: a run and the tools without HOME, and a bad variable refused before anything starts.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from platoon_core.common.errors import ParameterError
from platoon_nodes import environment, middleware
from platoon_nodes.discovery import localhost_only
from platoon_nodes.environment import (
    DISCOVERY_RANGES,
    LOG_DIR,
    check_profiles,
    check_rmw,
    check_static_peers,
    discovery_range,
    log_directory,
    ros_environment,
)
from platoon_nodes.launch import with_domain
from tests.fuzzing import budget
from tests.helpers import SCRIPTS

PROFILES = middleware.PROFILES_VARIABLE


@pytest.fixture
def account_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """This user's home directory as the password database gives it, made a directory of the test's."""
    home = tmp_path / "account"
    home.mkdir()
    monkeypatch.setattr(environment, "_account_home", lambda: str(home))
    return home


# --- the log directory (rcl's: ROS_LOG_DIR, else ROS_HOME/log, else ~/.ros/log)


def test_where_rcl_can_log_nothing_is_added(tmp_path: Path) -> None:
    assert log_directory({"HOME": str(tmp_path)}) == {}
    assert (tmp_path / ".ros" / "log").is_dir(), "made, as rcl would make it"
    assert log_directory({"ROS_LOG_DIR": str(tmp_path / "logs")}) == {}
    assert log_directory({"ROS_HOME": str(tmp_path / "ros")}) == {}


@pytest.mark.parametrize("home", [None, ""])
def test_without_home_the_logs_go_under_the_account_s_home_directory(account_home: Path, home: str | None) -> None:
    environ = {} if home is None else {"HOME": home}
    assert log_directory(environ) == {LOG_DIR: str(account_home / ".ros" / "log")}
    assert log_directory({"ROS_LOG_DIR": "~/logs"}) == {LOG_DIR: str(account_home / "logs")}, "a ~ rcl cannot expand"


def test_with_no_usable_home_the_logs_go_to_a_directory_of_this_user_s_in_the_temporary_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(environment, "_account_home", lambda: "/proc/no-home")
    monkeypatch.setattr(environment.tempfile, "gettempdir", lambda: str(tmp_path))
    for environ in ({}, {"HOME": "/proc/no-home"}):
        assert log_directory(environ) == {LOG_DIR: str(tmp_path / f"ros_log_{os.getuid()}")}


def test_a_temporary_log_directory_of_another_user_is_not_taken(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(environment, "_account_home", lambda: None)
    monkeypatch.setattr(environment.tempfile, "gettempdir", lambda: str(tmp_path))
    if os.getuid() != 0:
        pytest.skip("a directory of another user's is made by root")
    theirs = tmp_path / f"ros_log_{os.getuid()}"
    theirs.mkdir()
    os.chown(theirs, 1, -1)
    with pytest.raises(ParameterError, match="belongs to another user") as refused:
        log_directory({})
    assert refused.value.name == LOG_DIR


@pytest.mark.parametrize("variable", [LOG_DIR, "ROS_HOME"])
def test_a_log_directory_the_environment_names_that_cannot_be_made_is_named(variable: str) -> None:
    with pytest.raises(ParameterError, match="/proc/platoon-logs") as refused:
        log_directory({variable: "/proc/platoon-logs", "HOME": "/root"})
    assert refused.value.name == variable


# --- the discovery variables


@budget(200)
@given(value=st.text(max_size=16))
@example(value="localhost")
@example(value="SUBNETT")
def test_a_discovery_range_is_one_rcl_takes_or_named_with_them_all(value: str) -> None:
    try:
        found = discovery_range({"ROS_AUTOMATIC_DISCOVERY_RANGE": value})
    except ParameterError as error:
        assert error.name == "ROS_AUTOMATIC_DISCOVERY_RANGE" and all(r in error.reason for r in DISCOVERY_RANGES)
        return
    assert found == (value or "LOCALHOST") and found in DISCOVERY_RANGES


def test_an_empty_discovery_range_is_localhost_for_the_launcher_as_for_rcl() -> None:
    assert localhost_only({"ROS_AUTOMATIC_DISCOVERY_RANGE": ""}) and localhost_only({})
    assert not localhost_only({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})


@pytest.mark.parametrize("peers", [":::", "127.0.0.1;999.1.1.1", "1.2.3.4:7400", "a" * 256, "b" * 300 + ";127.0.0.1"])
def test_a_static_peer_rmw_cannot_resolve_is_named(peers: str) -> None:
    with pytest.raises(ParameterError) as refused:
        check_static_peers({"ROS_STATIC_PEERS": peers})
    assert refused.value.name == "ROS_STATIC_PEERS"


def test_static_peers_rmw_resolves_pass_and_are_not_read_with_discovery_off() -> None:
    check_static_peers({"ROS_STATIC_PEERS": "127.0.0.1;;localhost;::1;"})
    check_static_peers({"ROS_STATIC_PEERS": ":::", "ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"})


# --- the middleware: its rmw and its Fast DDS profiles


def test_only_the_wheels_rmw_is_taken() -> None:
    check_rmw({})
    check_rmw({"RMW_IMPLEMENTATION": ""})
    check_rmw({"RMW_IMPLEMENTATION": environment.RMW})
    with pytest.raises(ParameterError, match=environment.RMW) as refused:
        check_rmw({"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"})
    assert refused.value.name == "RMW_IMPLEMENTATION"


def test_the_platoon_s_own_profiles_pass(tmp_path: Path) -> None:
    check_profiles({PROFILES: str(middleware.profiles_file())})
    check_profiles({PROFILES: str(middleware.with_lease(30, tmp_path / "lease.xml"))})
    check_profiles({})


@pytest.mark.parametrize(
    ("content", "said"),
    [
        (b"<dds><profiles>", "not well-formed XML"),
        (b"not xml at all", "not well-formed XML"),
        (b"\x00\xff binary", "not well-formed XML"),
        (b'<?xml version="1.0"?><settings/>', "root element <settings>"),
        (None, "cannot read"),
    ],
)
def test_a_profiles_file_fast_dds_would_ignore_is_named_with_why(tmp_path: Path, content: bytes | None, said: str) -> None:
    path = tmp_path / "profiles.xml"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ParameterError, match=said) as refused:
        check_profiles({PROFILES: str(path)})
    assert refused.value.name == PROFILES and str(path) in refused.value.reason


def test_an_empty_profiles_variable_is_named() -> None:
    with pytest.raises(ParameterError, match="empty") as refused:
        check_profiles({PROFILES: ""})
    assert refused.value.name == PROFILES


@budget(200)
@given(content=st.binary(max_size=120) | st.text(max_size=120).map(str.encode))
@example(content=b"<profiles/>")
@example(content=b'<dds xmlns="http://www.eprosima.com"><profiles/></dds>')
def test_any_profiles_file_is_taken_or_named(tmp_path_factory: pytest.TempPathFactory, content: bytes) -> None:
    path = tmp_path_factory.getbasetemp() / "any_profiles.xml"
    path.write_bytes(content)
    try:
        check_profiles({PROFILES: str(path)})
    except ParameterError as error:
        assert error.name == PROFILES
        return
    assert content.strip().startswith(b"<")


# --- the whole environment, as a process or the launcher reads it


def test_the_launcher_s_domain_flag_stands_in_for_the_environment_s() -> None:
    """--domain-id replaces ROS_DOMAIN_ID for the run's processes, so the environment's is not what is checked."""
    assert ros_environment(with_domain({"ROS_DOMAIN_ID": "abc", "HOME": "/root"}, 5))["ROS_DOMAIN_ID"] == "5"
    with pytest.raises(ParameterError):
        ros_environment({"ROS_DOMAIN_ID": "abc", "HOME": "/root"})


def test_a_process_without_home_is_given_a_log_directory(account_home: Path) -> None:
    completed = ros_environment({"ROS_DOMAIN_ID": "3"})
    assert completed == {"ROS_DOMAIN_ID": "3", LOG_DIR: str(account_home / ".ros" / "log")}


# --- as the scripts see it


def without_home() -> dict[str, str]:
    """This process's environment as a systemd unit or ``env -i`` leaves it: no HOME, no log directory."""
    return {k: v for k, v in os.environ.items() if k not in ("HOME", LOG_DIR, "ROS_HOME")}


def test_the_graph_tool_runs_without_home() -> None:
    result = subprocess.run(
        [sys.executable, str(SCRIPTS / "topic.py"), "list", "--spin-time", "0.2"],
        env=without_home(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert "/parameter_events" in result.stdout and "Traceback" not in result.stderr


def test_a_platoon_runs_without_home(tmp_path: Path) -> None:
    """Every process of the run starts ROS: the supervisor and the vehicles as the launcher's children."""
    flags = ["--N", "2", "--duration", "0.5", "--out", str(tmp_path), "--name", "r", "--quiet"]
    script = [sys.executable, str(SCRIPTS / "spawn_platoon.py"), *flags]
    result = subprocess.run(script, env=without_home(), capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "run: completed" in result.stdout and "Traceback" not in result.stderr


BAD_VARIABLES = [
    ("ROS_DOMAIN_ID", "300"),
    ("ROS_DOMAIN_ID", "abc"),
    ("ROS_DOMAIN_ID", "-1"),
    ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNETT"),
    ("ROS_STATIC_PEERS", ":::"),
    ("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp"),
    (PROFILES, "{broken}"),
    (LOG_DIR, "/proc/platoon-logs"),
    ("PLATOON_FULL_NODES", "maybe"),
]
#: The tools that start ROS in their own process, with a variable for each way a bad one stopped them.
TOOL_VARIABLES = [
    ("ROS_DOMAIN_ID", "abc"),
    ("ROS_STATIC_PEERS", ":::"),
    ("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp"),
    (PROFILES, "{broken}"),
]
TOOL_CASES = [(tool, variable, value) for tool in ("topic.py", "replay_bag.py") for variable, value in TOOL_VARIABLES]
#: A network sweep says it once, before its grid, rather than once per point (its points discover over LOCALHOST
#: only, so static peers are not theirs to check).
SWEEP_CASES = [("sweep.py", variable, value) for variable, value in TOOL_VARIABLES if variable != "ROS_STATIC_PEERS"]


@pytest.mark.parametrize(
    ("script", "variable", "value"), [("spawn_platoon.py", *case) for case in BAD_VARIABLES] + TOOL_CASES + SWEEP_CASES
)
def test_a_bad_environment_variable_is_named_before_anything_starts(tmp_path: Path, script: str, variable: str, value: str) -> None:
    if value == "{broken}":
        value = str(tmp_path / "broken.xml")
        Path(value).write_text("<dds><profiles>")
    arguments = {
        "spawn_platoon.py": ["--N", "2", "--duration", "0.5", "--out", str(tmp_path / "runs")],
        "topic.py": ["list", "--spin-time", "0.2"],
        "replay_bag.py": [str(tmp_path / "no-bag")],
        "sweep.py": ["--engine", "ros", "--N", "2", "--duration", "0.5", "--out", str(tmp_path / "runs")],
    }[script]
    env = {**os.environ, variable: value}
    result = subprocess.run([sys.executable, str(SCRIPTS / script), *arguments], env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert f"error: environment variable {variable}: " in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir()), "nothing written"


@pytest.mark.parametrize(
    ("value", "full"), [("1", True), ("TRUE", True), (" yes", True), ("On", True), ("0", False), ("false", False), ("", False)]
)
def test_full_nodes_are_asked_for_as_shells_spell_a_switch(value: str, full: bool) -> None:
    assert environment.full_nodes({"PLATOON_FULL_NODES": value}) is full
    assert environment.full_nodes({}) is False
