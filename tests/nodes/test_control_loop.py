"""The control loop: a realtime vehicle process's periods on a thread of their own, at fixed-rate deadlines."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import pytest

from platoon_nodes.control_loop import ControlLoop
from platoon_nodes.process import DEFAULT_THREAD_PRIORITY
from tests.helpers import FIFO_PERMITTED, without_realtime_permission

pytestmark = pytest.mark.alone  # see pyproject.toml's markers

PERIOD = 0.1
#: How far from its deadline a call may come on a loaded 2-core CI machine, in periods.
SLACK = 0.4


def run_loop(seconds: float, work: Callable[[int], None] = lambda _call: None, priority: int = 0) -> tuple[float, list[float], ControlLoop]:
    """Run a loop for ``seconds``: when it started, when each period began (monotonic), the loop."""
    calls: list[float] = []

    def period() -> None:
        calls.append(time.monotonic())
        work(len(calls))

    loop = ControlLoop(PERIOD, period, priority)
    started = time.monotonic()
    loop.start()
    time.sleep(seconds)
    loop.stop()
    return started, calls, loop


def test_the_loop_runs_once_a_period_on_its_own_thread_until_stopped() -> None:
    threads: set[str] = set()
    _, calls, _ = run_loop(1.0, lambda _call: threads.add(threading.current_thread().name))
    assert threads == {"control-loop"}
    assert 7 <= len(calls) <= 10, "a call at each of the 10 deadlines in 1 s (the last may fall after stop)"
    after = len(calls)
    time.sleep(3 * PERIOD)
    assert len(calls) == after, "no period runs once stop() has returned"


def test_an_overrun_skips_the_periods_it_missed_and_the_loop_keeps_its_phase() -> None:
    started, calls, _ = run_loop(1.2, lambda call: time.sleep(2.5 * PERIOD) if call == 3 else None)
    offsets = [(t - started) / PERIOD for t in calls]
    assert all(abs(offset - round(offset)) < SLACK for offset in offsets), f"every call at a deadline: {offsets}"
    on_schedule = [round(offset) for offset in offsets]
    assert on_schedule[3] - on_schedule[2] == 3, f"the third period ran 2.5 periods: the two it covered are skipped ({on_schedule})"
    assert all(b - a == 1 for a, b in itertools.pairwise(on_schedule[3:])), "and then one a period again"


def test_priority_0_keeps_the_default_scheduler() -> None:
    _, calls, loop = run_loop(2.5 * PERIOD)
    assert loop.scheduler == "SCHED_OTHER" and calls


@FIFO_PERMITTED
def test_a_priority_runs_the_loop_thread_under_sched_fifo_and_leaves_the_caller_as_it_was() -> None:
    _, calls, loop = run_loop(2.5 * PERIOD, priority=DEFAULT_THREAD_PRIORITY)
    assert loop.scheduler == f"SCHED_FIFO {DEFAULT_THREAD_PRIORITY}" and calls
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


REFUSED = """
import sys
from platoon_nodes.control_loop import ControlLoop
warnings, calls = [], []
loop = ControlLoop(0.01, lambda: calls.append(1), int(sys.argv[1]), warnings.append)
loop.start()
import time; time.sleep(0.2)
loop.stop()
print(loop.scheduler, len(calls) > 0, *warnings, sep="|")
"""


def test_refused_the_loop_warns_once_and_runs_under_the_default_scheduler() -> None:
    result = subprocess.run(
        [sys.executable, "-c", REFUSED, str(DEFAULT_THREAD_PRIORITY)],
        capture_output=True,
        text=True,
        timeout=60,
        preexec_fn=without_realtime_permission,
    )
    assert result.returncode == 0, result.stderr
    scheduler, ran, *warnings = result.stdout.strip().split("|")
    assert scheduler == "SCHED_OTHER" and ran == "True"
    assert len(warnings) == 1 and f"SCHED_FIFO priority {DEFAULT_THREAD_PRIORITY} refused" in warnings[0]
    assert "the control periods run under the default scheduler" in warnings[0]


def test_a_period_that_raises_ends_the_loop_and_keeps_the_error() -> None:
    def period() -> None:
        raise ZeroDivisionError("a bug in a control period")

    loop = ControlLoop(0.01, period)
    loop.start()
    time.sleep(0.2)
    loop.stop()
    assert isinstance(loop.failure, ZeroDivisionError)


# A vehicle process whose control loop fails ends with the loop's error instead of spinning on without periods.
FAILING_PROCESS = """
import rclpy
from rclpy.node import Node
from platoon_nodes.control_loop import ControlLoop
from platoon_nodes.process import spin_until_shutdown

def period():
    raise ZeroDivisionError("a bug in a control period")

rclpy.init()
node = Node("failing_loop")
try:
    spin_until_shutdown([node], workers=[ControlLoop(0.01, period)])
except ZeroDivisionError as error:
    print("raised:", error)
rclpy.shutdown()
"""


def test_a_failed_loop_ends_the_spin_and_the_spin_raises_its_error() -> None:
    result = subprocess.run([sys.executable, "-c", FAILING_PROCESS], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "raised: a bug in a control period"
