"""kill -9 of any process of a run, a stalled vehicle, a full disk: nothing is lost, the fault is named.

Every test checks the bag after the fault: readable by rosbags and mcap, every
step up to the fault recorded exactly once, and the fault in metadata.yaml.
"""

from __future__ import annotations

import os
import random
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from platoon_core.run.bagread import RecordedRun, read_run
from tests.helpers import alive, assert_readable_by_rosbags_and_mcap, children_of, cmdline, key_file, start_spawn, wait_for_steps

pytestmark = pytest.mark.alone  # see pyproject.toml's markers

LONG_RUN = ["--hp", "0.5", "--duration", "100000"]


def assert_kept_up_to_the_fault(run: RecordedRun, minimum_steps: int = 10) -> int:
    """Every step every vehicle completed before the fault is in the bag exactly once; returns that step."""
    complete = np.flatnonzero((run.counts >= 1).all(axis=0))
    last = int(complete.max()) if complete.size else -1
    assert last >= minimum_steps, f"only {last} complete steps"
    assert (run.counts[:, : last + 1] == 1).all(), "nothing twice, nothing missing"
    return last


def finished(spawn: subprocess.Popen[str], timeout: float = 90) -> tuple[str, str]:
    try:
        return spawn.communicate(timeout=timeout)
    finally:
        if spawn.poll() is None:
            spawn.kill()
            spawn.wait()


@pytest.mark.parametrize(
    ("seed", "flags"),
    [(1, []), (2, []), (3, ["--manoeuvre", "leave:at=5,vehicle=2"])],  # a platoon that has changed: a kill is still a loss
    ids=["1", "2", "3-after-a-leave"],
)
def test_kill_9_of_a_vehicle_process_at_a_random_step(tmp_path: Path, seed: int, flags: list[str]) -> None:
    rng = random.Random(seed)
    # a lost vehicle is named after --liveness-timeout (10 s by default): 4 s, enough for a step under load
    spawn = start_spawn(tmp_path, "run", "--N", "6", "--processes", "3", "--liveness-timeout", "4", *LONG_RUN, *flags)
    wait_for_steps(tmp_path / "run", rng.randrange(200, 1500))
    vehicles = [pid for pid in children_of(spawn.pid) if "platoon_nodes.vehicle" in cmdline(pid)]
    victim = rng.choice(vehicles)
    hosted = cmdline(victim).split("--indices ")[1].split()[0]
    os.kill(victim, signal.SIGKILL)
    out, err = finished(spawn)
    assert spawn.returncode == 4, out + err
    first, last = (int(x) for x in hosted.split("-"))
    named = [i for i in range(first, last + 1) if f"vehicle {i} is not alive" in out]
    assert named, f"the killed process hosted vehicles {hosted}: {out}"
    run = read_run(tmp_path / "run")
    assert run.status == "vehicle_lost" and f"vehicle {named[0]}" in run.metadata["custom_data"]["message"]
    assert_kept_up_to_the_fault(run)
    assert_readable_by_rosbags_and_mcap(tmp_path / "run")
    assert not [pid for pid in vehicles if alive(pid)], "no process left behind"


@pytest.mark.parametrize("seed", [1, 2])
def test_kill_9_of_the_supervisor_leaves_a_salvaged_bag(tmp_path: Path, seed: int) -> None:
    spawn = start_spawn(tmp_path, "run", "--N", "4", *LONG_RUN)
    wait_for_steps(tmp_path / "run", random.Random(seed).randrange(500, 5000))
    children = children_of(spawn.pid)
    (supervisor,) = [pid for pid in children if "platoon_nodes.supervisor" in cmdline(pid)]
    os.kill(supervisor, signal.SIGKILL)
    out, err = finished(spawn)
    assert spawn.returncode == 5, out + err
    assert "the supervisor died (killed by SIGKILL)" in out
    run = read_run(tmp_path / "run")
    assert run.status == "supervisor_lost" and run.truncated is None, "the bag is whole again"
    assert "SIGKILL" in run.metadata["custom_data"]["message"]
    assert_kept_up_to_the_fault(run)
    assert run.metadata["message_count"] == sum(run.message_counts.values())
    assert_readable_by_rosbags_and_mcap(tmp_path / "run")
    assert not [pid for pid in children if alive(pid)]


@pytest.mark.parametrize("seed", [1, 2])
def test_kill_9_of_spawn_platoon_stops_its_children_and_closes_the_bag(tmp_path: Path, seed: int) -> None:
    spawn = start_spawn(tmp_path, "run", "--N", "4", *LONG_RUN)
    wait_for_steps(tmp_path / "run", random.Random(seed).randrange(500, 5000))
    children = children_of(spawn.pid)
    assert len(children) == 3
    os.kill(spawn.pid, signal.SIGKILL)
    spawn.wait()
    deadline = time.monotonic() + 30
    while [pid for pid in children if alive(pid)] and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [pid for pid in children if alive(pid)], "the children die with their launcher"
    run = read_run(tmp_path / "run")
    assert run.status == "launcher_lost" and "spawn_platoon.py" in run.metadata["custom_data"]["message"], run.metadata["custom_data"]
    assert run.truncated is None
    assert_kept_up_to_the_fault(run)
    assert_readable_by_rosbags_and_mcap(tmp_path / "run")


def test_a_stalled_vehicle_is_named(tmp_path: Path) -> None:
    spawn = start_spawn(tmp_path, "run", "--N", "3", "--processes", "3", "--liveness-timeout", "2", *LONG_RUN)
    wait_for_steps(tmp_path / "run", 1000)
    (stalled,) = [pid for pid in children_of(spawn.pid) if "--indices 2-2" in cmdline(pid)]
    os.kill(stalled, signal.SIGSTOP)
    out, err = finished(spawn)
    assert spawn.returncode == 4, out + err
    assert "vehicle 2 is not alive: no step after" in out and ", nor a report for" in out
    run = read_run(tmp_path / "run")
    assert run.status == "vehicle_lost"
    assert_kept_up_to_the_fault(run)
    assert not alive(stalled), "a stopped process is killed too"


def test_a_run_whose_vehicle_never_comes_says_what_is_missing(tmp_path: Path) -> None:
    """Vehicle 3 of 3 never starts (a host that is not up): nothing is sent before every endpoint is matched,
    the vehicles report what they wait for, and the supervisor names the endpoints that never matched."""
    spawn = start_spawn(
        tmp_path, "run", "--N", "3", "--vehicles", "1-2", "--run-key", key_file(tmp_path), "--duration", "100", "--startup-timeout", "4"
    )
    out, err = finished(spawn)
    assert spawn.returncode == 4, out + err
    missing = "a reader of /platoon/vehicle_3/disturbance, a writer of /platoon/vehicle_3/state"
    assert f"run: vehicle_lost: the run could not start: in 4 s discovery did not match {missing}" in out
    run = read_run(tmp_path / "run")
    assert run.status == "vehicle_lost"
    assert run.message_counts.get("/platoon/leader/state", 0) == 0, "no input went out to a platoon not matched"
    reports = run.diagnostics()
    assert reports["/platoon/vehicle_2"]["waiting_for"] == (
        "discovery to match 1 reader(s) of /platoon/vehicle_2/state, a writer of /platoon/vehicle_3/state"
    )
    assert reports["/platoon/vehicle_1"]["waiting_for"] == (
        "/platoon/leader/state step 0, /platoon/vehicle_2/state step 0, /platoon/vehicle_1/disturbance step 0"
    ), "vehicle 1 is matched and has sent its step 0"
    assert run.message_counts.get("/platoon/vehicle_1/state", 0) == 1 and run.message_counts.get("/platoon/vehicle_2/state", 0) == 0


def test_a_full_disk_stops_the_run_with_a_finished_bag(tmp_path: Path) -> None:
    """The run fits the disk when it starts (else it is refused up front), and another file then fills the disk."""
    disk = tmp_path / "small-disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(disk)], capture_output=True, text=True)
    if mounted.returncode != 0 and ("permission denied" in mounted.stderr.lower() or "not permitted" in mounted.stderr.lower()):
        pytest.skip(f"this machine does not allow mounting a small tmpfs: {mounted.stderr.strip()}")
    assert mounted.returncode == 0, mounted.stderr
    try:
        spawn = start_spawn(disk, "run", "--N", "5", "--hp", "0.5", "--duration", "600")
        wait_for_steps(disk / "run", 100)
        free = shutil.disk_usage(disk).free
        (disk / "ballast").write_bytes(bytes(max(free - (5 << 19), 0)))  # leaves 2.5 MiB: room for ~0.5 MiB more of the bag
        out, err = finished(spawn, timeout=240)
        assert spawn.returncode == 7, out + err
        assert "left on the disk" in out
        run = read_run(disk / "run")
        assert run.status == "disk_full" and run.truncated is None, "finished while there was room"
        assert_kept_up_to_the_fault(run, minimum_steps=100)
        assert_readable_by_rosbags_and_mcap(disk / "run")
    finally:
        subprocess.run(["umount", str(disk)], check=False)


def test_a_recorder_stopped_while_realtime_vehicles_run_on_says_so(tmp_path: Path) -> None:
    """SIGSTOP of the supervisor: realtime vehicles do not wait for it and finish meanwhile. After SIGCONT the
    verdict is the recorder's (stopped for how long, which steps the bag holds), not a vehicle "not alive"."""
    spawn = start_spawn(tmp_path, "run", "--N", "3", "--mode", "realtime", "--duration", "8")
    wait_for_steps(tmp_path / "run", 40)
    (supervisor,) = [pid for pid in children_of(spawn.pid) if "platoon_nodes.supervisor" in cmdline(pid)]
    os.kill(supervisor, signal.SIGSTOP)
    time.sleep(9)  # the vehicles finish their 8 s meanwhile
    os.kill(supervisor, signal.SIGCONT)
    out, err = finished(spawn)
    assert spawn.returncode == 5, out + err
    assert "run: supervisor_lost: the recorder was stopped for" in out and "while the vehicles ran on" in out, out
    run = read_run(tmp_path / "run")
    assert_kept_up_to_the_fault(run)
    whole = int(np.flatnonzero((run.counts[1:] >= 1).all(axis=0)).max())  # every vehicle's (the leader's is the supervisor's)
    said = re.search(r"the bag holds every vehicle's steps 0\.\.(\d+) of 160", run.metadata["custom_data"]["message"])
    assert run.status == "supervisor_lost" and said is not None, run.metadata["custom_data"]
    assert int(said[1]) <= whole < 160, "what it says the vehicles' states hold, the bag holds; and the run is not whole"
    assert_readable_by_rosbags_and_mcap(tmp_path / "run")


#: A long run whose platoon changes: vehicle 2 leaves at step 100 of 6000, each vehicle in a process of its own.
LEAVING = ["--N", "4", "--spacing", "5", "--dt", "0.05", "--duration", "300", "--manoeuvre", "leave:at=5,vehicle=2", "--processes", "4"]


def test_a_vehicle_that_leaves_ends_its_process_while_the_run_goes_on_and_is_not_lost(tmp_path: Path) -> None:
    """Its node publishes up to the step it leaves at and its process ends once the supervisor has that state; the
    supervisor sees its publisher go and the run completes, every state of the platoon as it stands recorded once."""
    spawn = start_spawn(tmp_path, "run", *LEAVING)
    wait_for_steps(tmp_path / "run", 1)
    children = children_of(spawn.pid)
    (leaving,) = [pid for pid in children if "--indices 2-2" in cmdline(pid)]
    (supervisor,) = [pid for pid in children if "platoon_nodes.supervisor" in cmdline(pid)]
    while alive(leaving) and spawn.poll() is None:
        time.sleep(0.05)
    assert alive(supervisor), "the process of the vehicle that left ended while the run went on"
    out, err = finished(spawn)
    assert spawn.returncode == 0, out + err
    run = read_run(tmp_path / "run")
    assert run.status == "completed" and (run.counts == run.expected).all()
    assert run.diagnostics()["/platoon/vehicle_2"]["final"] == "True"
    assert not [pid for pid in children if alive(pid)]
