"""The distributed platoon, with real processes and real DDS, against the reference simulator."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from platoon_core.bag.file import offered_profiles, read_metadata, recorded_topics
from platoon_core.run.bagread import read_run
from tests.helpers import (
    HETEROGENEOUS,
    alive,
    assert_one_time_base,
    assert_readable_by_rosbags_and_mcap,
    children_of,
    cmdline,
    interrupt,
    relative_error,
    run_script,
    start_spawn,
    wait_for_steps,
)


@pytest.mark.parametrize(("processes", "disturbance"), [("1", "pulse:vehicle=3,force=2,start=0.5,width=0.5"), ("5", "worst:tf=1")])
def test_lockstep_run_equals_the_reference_simulator(tmp_path: Path, processes: str, disturbance: str) -> None:
    common = [
        *HETEROGENEOUS,
        "--leader",
        "step:speed=1",
        "--disturbance",
        disturbance,
        "--dt",
        "0.05",
        "--duration",
        "3",
        "--out",
        str(tmp_path),
    ]
    distributed = run_script("spawn_platoon.py", *common, "--name", "ros", "--processes", processes, "--quiet")
    assert distributed.returncode == 0, distributed.stdout + distributed.stderr
    reference = run_script("simulate.py", *common, "--name", "ref")
    assert reference.returncode == 0, reference.stderr
    ros, ref = read_run(tmp_path / "ros"), read_run(tmp_path / "ref")
    assert ros.status == "completed"
    assert (ros.counts == 1).all(), "every step of every vehicle (and of the leader) exactly once"
    assert (ref.counts == 1).all()
    for name in ros.states:
        assert relative_error(ros.states[name], ref.states[name]) <= 1e-9, name
    assert assert_readable_by_rosbags_and_mcap(tmp_path / "ros") == sum(ros.message_counts.values())
    for bag in (tmp_path / "ros", tmp_path / "ref"):
        assert_one_time_base(bag)
    network, reference_topics = (
        [(t["name"], t["type"], offered_profiles(t)) for t in recorded_topics(read_metadata(tmp_path / name))] for name in ("ros", "ref")
    )
    assert network and network == reference_topics, "the reference records the network's topics, in its order, with its QoS"


def test_realtime_bag_has_every_step_of_every_vehicle_once(tmp_path: Path) -> None:
    result = run_script(
        "spawn_platoon.py",
        "--N",
        "4",
        "--hp",
        "0.5",
        "--mode",
        "realtime",
        "--dt",
        "0.02",
        "--duration",
        "2",
        "--out",
        str(tmp_path),
        "--name",
        "rt",
        "--quiet",
    )
    assert result.returncode == 0, result.stdout + result.stderr
    run = read_run(tmp_path / "rt")
    assert (run.counts[1:] == 1).all()
    assert_readable_by_rosbags_and_mcap(tmp_path / "rt")
    assert_one_time_base(tmp_path / "rt")


@pytest.mark.alone
def test_a_killed_vehicle_is_named_and_the_bag_stays_valid(tmp_path: Path) -> None:
    spawn = start_spawn(tmp_path, "run", "--N", "4", "--hp", "0.5", "--duration", "100000", "--processes", "4")
    try:
        wait_for_steps(tmp_path / "run", 500)
        victims = [pid for pid in children_of(spawn.pid) if "--indices 3-3" in cmdline(pid)]
        assert len(victims) == 1
        os.kill(victims[0], signal.SIGKILL)
        out, err = spawn.communicate(timeout=60)
    finally:
        if spawn.poll() is None:
            spawn.kill()
    assert spawn.returncode == 4, out + err
    assert "vehicle 3 is not alive: its publisher is gone" in out, "named from the graph (its lease ran out), not guessed from a stall"
    run = read_run(tmp_path / "run")
    assert run.status == "vehicle_lost" and "vehicle 3" in run.metadata["custom_data"]["message"]
    last = run.counts[3].nonzero()[0].max()
    assert (run.counts[3, : last + 1] == 1).all(), "everything vehicle 3 sent before the fault is kept, once"


@pytest.mark.alone
def test_sigint_stops_every_process_and_keeps_the_bag(tmp_path: Path) -> None:
    spawn = start_spawn(tmp_path, "run", "--N", "3", "--hp", "0.5", "--duration", "100000", "--processes", "3")
    started, out, err = interrupt(spawn, lambda: wait_for_steps(tmp_path / "run", 300))
    assert len(started) == 4  # supervisor and three vehicle processes
    assert spawn.returncode == 130, out + err
    assert not [pid for pid in started if alive(pid)], "no process left behind"
    run = read_run(tmp_path / "run")
    assert run.status == "interrupted"
    steps = run.counts.sum(axis=0)
    complete = int(np.flatnonzero(steps == 4).max())
    assert complete > 10 and (run.counts[:, : complete + 1] == 1).all()


def test_every_vehicle_final_report_of_a_30_vehicle_run_is_recorded(tmp_path: Path) -> None:
    """30 final diagnostics arrive at the recorder in one burst: none may fall out of its reader's history."""
    result = run_script("spawn_platoon.py", "--N", "30", "--duration", "5", "--out", str(tmp_path), "--name", "run", "--quiet")
    assert result.returncode == 0, result.stdout + result.stderr
    reports = read_run(tmp_path / "run").diagnostics()
    assert sorted(reports) == sorted(f"/platoon/vehicle_{i}" for i in range(1, 31))
    assert all(values["final"] == "True" and values["step"] == "100" for values in reports.values())


def children_started(spawn: subprocess.Popen[str], timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while not children_of(spawn.pid) and time.monotonic() < deadline:
        time.sleep(0.01)


@pytest.mark.alone
@pytest.mark.parametrize(("after", "how"), [(0.0, signal.SIGINT), (0.3, signal.SIGINT), (1.0, signal.SIGINT), (0.3, signal.SIGTERM)])
def test_sigint_while_the_run_starts_is_an_interruption_not_a_lost_supervisor(tmp_path: Path, after: float, how: signal.Signals) -> None:
    """Ctrl-C can come before the supervisor handles signals (it is still importing): still exit 130, no process left;
    and so does SIGTERM.

    ``after`` counts from the moment the launcher has started its children. (A Ctrl-C in the first tenths of a
    second, while the interpreter itself starts, is Python's to handle, not the launcher's: see RELIABILITY.md.)
    """
    spawn = start_spawn(tmp_path, "early", "--N", "3", "--duration", "100000", "--processes", "3")
    started, out, err = interrupt(spawn, lambda: (children_started(spawn), time.sleep(after)), how)
    assert started, "the launcher had started its children"
    assert spawn.returncode == 130, out + err
    assert "Traceback" not in err, "a stop during start-up is quiet"
    assert "run: interrupted:" in out
    assert not [pid for pid in started if alive(pid)], "no process left behind"
    if (tmp_path / "early" / "metadata.yaml").exists():
        run = read_run(tmp_path / "early")
        assert run.status == "interrupted"
        assert (run.counts <= 1).all()


#: spawn_platoon.py with a Ctrl-C that lands while its first child (the supervisor) is being started.
SIGINT_WHILE_STARTING = """
import os, signal, subprocess, sys
from platoon_nodes import launch

class Interrupted(subprocess.Popen):
    def __init__(self, command, *args, **kwargs):
        if sys.argv[1] in command and not getattr(Interrupted, "sent", False):
            Interrupted.sent = True
            os.kill(os.getpid(), signal.SIGINT)
        super().__init__(command, *args, **kwargs)

subprocess.Popen = Interrupted
sys.exit(launch.main(sys.argv[2:]))
"""


@pytest.mark.alone
@pytest.mark.parametrize(
    ("starting", "said"),
    [
        ("platoon_nodes.supervisor", "run: interrupted: stopped by a signal"),
        ("platoon_nodes.vehicle", "run: interrupted: stopped before the supervisor started; nothing was recorded"),
    ],
)
def test_sigint_while_a_process_is_being_started_still_stops_every_one(tmp_path: Path, starting: str, said: str) -> None:
    """The signal handler cannot forward a signal to a child that does not exist yet: the launcher does it after."""
    spawn = subprocess.Popen(
        [
            sys.executable,
            "-c",
            SIGINT_WHILE_STARTING,
            starting,
            "--N",
            "3",
            "--duration",
            "100000",
            "--namespace",
            "/starting",
            "--out",
            str(tmp_path),
            "--quiet",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = spawn.communicate(timeout=60)
    finally:
        if spawn.poll() is None:
            os.killpg(spawn.pid, signal.SIGKILL)
            spawn.wait()
    assert spawn.returncode == 130, out + err
    assert said in out
    leftovers = subprocess.run(["pgrep", "-f", "--", "--namespace /starting"], capture_output=True, text=True).stdout
    assert leftovers == "", "no process left behind"


def test_an_unstable_configuration_stops_early_with_a_clear_message(tmp_path: Path) -> None:
    result = run_script(
        "spawn_platoon.py",
        "--N",
        "20",
        "--hp",
        "0",
        "--hd",
        "0.9",
        "--dt",
        "0.1",
        "--duration",
        "100000",
        "--out",
        str(tmp_path),
        "--name",
        "unstable",
        "--quiet",
    )
    assert result.returncode == 3, result.stdout + result.stderr
    assert "diverged" in result.stdout and "vehicle" in result.stdout
    run = read_run(tmp_path / "unstable")
    assert run.status == "diverged"
    assert run.counts.sum() > 0


@pytest.mark.parametrize(
    ("args", "name"),
    [
        (["--N", "0"], "--N"),
        (["--hp", "nan"], "--hp"),
        (["--N", "3", "--r", "1,2"], "--r"),
        (["--leader", "teleport"], "--leader"),
        (["--disturbance", "pulse:vehicle=99"], "--disturbance"),
        (["--dt", "-1"], "--dt"),
        (["--N", "3", "--processes", "4"], "--processes"),
        (["--N", "40", "--processes", "40", "--discovery", "ros"], "--processes"),
        (["--N", "3", "--vehicles", "1-2", "--discovery", "server"], "--discovery"),
        (["--discovery", "multicast"], "--discovery"),
        (["--mode", "fast"], "--mode"),
        (["--params", "/nonexistent.yaml"], "--params"),
        (["--N", "3", "--mode", "realtime", "--manoeuvre", "leave:at=1,vehicle=2"], "--manoeuvre"),  # lockstep's only
        (["--N", "3", "--vehicles", "5", "--manoeuvre", "join:at=1,gap=3"], "--vehicles"),  # vehicles 1..4
    ],
)
def test_bad_arguments_exit_2_naming_the_argument(tmp_path: Path, args: list[str], name: str) -> None:
    result = run_script("spawn_platoon.py", *args, "--out", str(tmp_path), timeout=60)
    assert result.returncode == 2
    assert f"argument {name}" in result.stderr
    assert not any(tmp_path.iterdir()), "nothing written"
