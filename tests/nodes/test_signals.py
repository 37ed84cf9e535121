"""The ROS tools end on SIGINT and SIGTERM alike while they work with the graph: exit 130, no traceback.

(The topic and service tools: ``tests/nodes/test_topic_tool.py`` and ``tests/nodes/test_service_tool.py``; the rest
of the scripts: ``tests/scripts/test_signals.py``; every script and phase: ``tests/scripts/test_signal_matrix.py``.)
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from platoon_core.run.bagread import read_run
from tests.helpers import ROOT, SCRIPTS, alive, assert_ends_on_signal, children_of, start_spawn, wait_for_steps

pytestmark = pytest.mark.alone  # see pyproject.toml's markers

GOLDEN = ROOT / "tests" / "golden" / "noise"


@pytest.mark.parametrize("paused", [False, True])
@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM])
def test_a_replay_ends_on_a_signal_while_it_plays_or_is_paused(how: signal.Signals, paused: bool) -> None:
    """Playing (looping, so that it never ends by itself), or paused from the start: its first progress line
    ("[RUNNING]", "[PAUSED]") says which."""
    command = [sys.executable, str(SCRIPTS / "replay_bag.py"), str(GOLDEN), "--loop", *(["--start-paused"] if paused else [])]

    def started(process: subprocess.Popen[str]) -> None:
        assert process.stderr is not None
        line = process.stderr.readline()
        assert line.startswith("[PAUSED]" if paused else "[RUNNING]"), line

    assert_ends_on_signal(command, how, started)


def test_sigterm_stops_a_running_platoon_as_ctrl_c_does(tmp_path: Path) -> None:
    """SIGTERM (a service manager's stop, `kill`) while the platoon runs: exit 130, every process ended, the bag
    finished and "interrupted", every step it holds whole."""
    spawn = start_spawn(tmp_path, "run", "--N", "2", "--hp", "0.5", "--duration", "100000", "--processes", "2")
    try:
        wait_for_steps(tmp_path / "run", 200)
        started = children_of(spawn.pid)
        spawn.send_signal(signal.SIGTERM)
        out, err = spawn.communicate(timeout=60)
    finally:
        if spawn.poll() is None:
            spawn.kill()
            spawn.wait()
    assert spawn.returncode == 130 and "Traceback" not in err, out + err
    deadline = time.monotonic() + 5
    while [pid for pid in started if alive(pid)] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [pid for pid in started if alive(pid)], "no process left behind"
    run = read_run(tmp_path / "run")
    complete = int((run.counts.sum(axis=0) == 3).nonzero()[0].max())
    assert run.status == "interrupted" and complete > 10 and (run.counts[:, : complete + 1] == 1).all()
