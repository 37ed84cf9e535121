"""Node processes end: a teardown that hangs (a Fast DDS deadlock seen at the end of runs) is cut short."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from platoon_core.run_rules import Status
from platoon_nodes.launch import run_outcome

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
