"""Node processes start and end: ROS starts only in an environment that lets it, and a teardown that hangs (a Fast DDS
deadlock seen at the end of runs) is cut short."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.common.errors import ParameterError
from platoon_core.common.run_rules import Status
from platoon_nodes import environment
from platoon_nodes.outcome import run_outcome
from platoon_nodes.process import DEFAULT_THREAD_PRIORITY, check_thread_priority, fifo_scheduling_refused, init_ros
from tests.helpers import FIFO_PERMITTED, without_realtime_permission

# A C call that never returns and holds the GIL, as the hung destroy_node() did: a Python watchdog thread
# would never run; exponential backtracking in the re module holds the GIL the same way.
HANGING_TEARDOWN = """
import re
from platoon_nodes.process import exit_if_teardown_hangs
print("results saved", flush=True)
exit_if_teardown_hangs(limit=1)
re.match(r"(a+)+$", "a" * 64 + "b")
"""


def test_a_teardown_that_hangs_holding_the_gil_is_ended_by_the_kernel() -> None:
    started = time.monotonic()
    result = subprocess.run([sys.executable, "-c", HANGING_TEARDOWN], capture_output=True, text=True, timeout=60)
    assert result.returncode == -signal.SIGALRM
    assert time.monotonic() - started < 30
    assert result.stdout == "results saved\n"


def test_a_teardown_that_finishes_is_left_alone() -> None:
    script = "from platoon_nodes.process import exit_if_teardown_hangs\nexit_if_teardown_hangs(limit=5)\nprint('done')"
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=30)
    assert result.returncode == 0 and result.stdout == "done\n" and result.stderr == ""


# Start-up garbage (a reference cycle) is collected; what start-up keeps is frozen, out of every later pass;
# and what the run makes afterwards is collected as before.
FREEZE = """
import gc, weakref
from platoon_nodes.process import freeze_startup_objects

class Cycle:
    def __init__(self):
        self.me = self

kept = {"nodes": [Cycle()]}
startup_garbage = weakref.ref(Cycle())
assert startup_garbage() is not None and any(o is kept for o in gc.get_objects())
freeze_startup_objects()
assert startup_garbage() is None, "start-up garbage was frozen instead of collected"
assert gc.get_freeze_count() > 0 and not any(o is kept for o in gc.get_objects()), "start-up objects are still scanned"
run_garbage = weakref.ref(Cycle())
gc.collect()
assert run_garbage() is None, "the run's garbage is no longer collected"
print("ok")
"""


def test_start_up_objects_are_frozen_and_the_runs_garbage_is_still_collected() -> None:
    result = subprocess.run([sys.executable, "-c", FREEZE], capture_output=True, text=True, timeout=60)
    assert result.stdout == "ok\n", result.stderr


# The thread that asks for SCHED_FIFO gets it, and so do the threads it starts afterwards; a thread started
# before (Fast DDS's, made with the nodes) keeps the default scheduler.
FIFO = """
import os, sys, threading
from platoon_nodes.process import use_fifo_scheduling

def policy():
    return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority

gate = threading.Event()
before = {}
earlier = threading.Thread(target=lambda: (gate.wait(), before.update(policy=policy())))
earlier.start()
refused = use_fifo_scheduling(int(sys.argv[1]))
after = {}
later = threading.Thread(target=lambda: after.update(policy=policy()))
later.start(); later.join()
gate.set(); earlier.join()
print(refused, policy(), after["policy"], before["policy"], sep="|")
"""


def scheduling(priority: int, *, permitted: bool) -> list[str]:
    """What FIFO prints, run with the process's own permissions or without the permission to ask for SCHED_FIFO."""
    result = subprocess.run(
        [sys.executable, "-c", FIFO, str(priority)],
        capture_output=True,
        text=True,
        timeout=60,
        preexec_fn=None if permitted else without_realtime_permission,
    )
    assert result.returncode == 0, result.stderr
    return result.stdout.strip().split("|")


@FIFO_PERMITTED
def test_fifo_scheduling_covers_the_thread_and_the_threads_it_starts_not_those_before() -> None:
    refused, own, later, earlier = scheduling(DEFAULT_THREAD_PRIORITY, permitted=True)
    assert refused == "None"
    fifo = f"({os.SCHED_FIFO}, {DEFAULT_THREAD_PRIORITY})"
    assert own == fifo and later == fifo, "the threads it starts inherit the thread's policy"
    assert earlier == f"({os.SCHED_OTHER}, 0)"


def test_fifo_scheduling_refused_says_why_and_what_grants_it() -> None:
    refused, own, later, _ = scheduling(DEFAULT_THREAD_PRIORITY, permitted=False)
    assert f"SCHED_FIFO priority {DEFAULT_THREAD_PRIORITY} refused" in refused and "CAP_SYS_NICE" in refused
    assert f"ulimit -r {DEFAULT_THREAD_PRIORITY}" in refused
    assert own == later == f"({os.SCHED_OTHER}, 0)", "refused, the process keeps the default scheduler"


def test_the_probe_leaves_the_calling_thread_as_it_was() -> None:
    fifo_scheduling_refused(DEFAULT_THREAD_PRIORITY)
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


@given(st.integers(min_value=-(2**40), max_value=2**40))
def test_a_thread_priority_is_0_or_a_sched_fifo_priority(priority: int) -> None:
    if os.sched_get_priority_min(os.SCHED_FIFO) <= priority <= os.sched_get_priority_max(os.SCHED_FIFO) or priority == 0:
        assert check_thread_priority(priority) == priority
    else:
        with pytest.raises(ParameterError, match=r"thread-priority: must be 0 .* 1\.\.99"):
            check_thread_priority(priority)


@pytest.mark.parametrize(
    ("code", "status", "interrupted", "outcome"),
    [
        (-signal.SIGALRM, "completed", False, (0, False)),  # teardown cut short after a completed run
        (-signal.SIGALRM, "interrupted", True, (130, False)),
        (-signal.SIGKILL, "recording", False, (-signal.SIGKILL, True)),  # died mid-run: salvage
        (1, None, True, (1, True)),  # Ctrl-C before the bag existed
        (2, None, False, (2, False)),  # refused its parameters
        (Status.DIVERGED.exit_code, "diverged", False, (3, False)),
    ],
)
def test_the_launcher_takes_the_runs_outcome_from_a_closed_bag(
    code: int, status: str | None, interrupted: bool, outcome: tuple[int, bool]
) -> None:
    assert run_outcome(code, status, interrupted) == outcome


def test_ros_starts_only_in_an_environment_that_lets_it_and_names_the_variable_otherwise(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("ROS_DOMAIN_ID", "abc")
    with pytest.raises(SystemExit) as stopped:
        init_ros("vehicle")
    assert stopped.value.code == 2 and not rclpy.ok()
    assert "vehicle: error: environment variable ROS_DOMAIN_ID: " in capsys.readouterr().err


def test_ros_starts_without_home_with_its_logs_in_a_directory_it_can_write(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("HOME", raising=False)
    monkeypatch.delenv("ROS_LOG_DIR", raising=False)
    monkeypatch.delenv("ROS_HOME", raising=False)
    monkeypatch.setattr(environment, "_account_home", lambda: str(tmp_path))
    init_ros("topic.py")
    try:
        assert rclpy.ok() and os.environ["ROS_LOG_DIR"] == str(tmp_path / ".ros" / "log")
        assert list((tmp_path / ".ros" / "log").glob("*.log")), "rcl's log file is there"
    finally:
        rclpy.shutdown()
