"""Node processes end: a teardown that hangs (a Fast DDS deadlock seen at the end of a run) is abandoned."""

from __future__ import annotations

import subprocess
import sys
import time

HANGING_TEARDOWN = """
import time
from platoon_nodes.process import exit_if_teardown_hangs
print("results saved", flush=True)
exit_if_teardown_hangs(7, limit=0.5)
time.sleep(60)  # stands for destroy_node() waiting on a mutex for ever
"""


def test_a_hung_teardown_ends_the_process_with_the_runs_exit_code() -> None:
    started = time.monotonic()
    result = subprocess.run([sys.executable, "-c", HANGING_TEARDOWN], capture_output=True, text=True, timeout=30)
    assert result.returncode == 7
    assert time.monotonic() - started < 20
    assert result.stdout == "results saved\n"
    assert "teardown of the DDS entities hung" in result.stderr


def test_a_teardown_that_finishes_is_left_alone() -> None:
    script = "from platoon_nodes.process import exit_if_teardown_hangs\nexit_if_teardown_hangs(7, limit=5)\nprint('done')"
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=30)
    assert result.returncode == 0 and result.stdout == "done\n" and result.stderr == ""
