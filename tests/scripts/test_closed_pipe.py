"""A tool whose reader goes away (``spawn_platoon.py ... | head``) ends as a shell tool does: 141, no traceback.

The reader's end of stdout is closed before the tool writes anything, so its first line already meets a closed
pipe; for a run, the bag must still be finished and readable.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from platoon_core.run.bagread import read_run
from tests.helpers import SCRIPTS


def run_into_a_closed_pipe(script: str, *args: str) -> tuple[int, str]:
    read, write = os.pipe()
    os.close(read)
    try:
        command = [sys.executable, str(SCRIPTS / script), *args]
        process = subprocess.run(command, stdout=write, stderr=subprocess.PIPE, text=True, timeout=240)
    finally:
        os.close(write)
    return process.returncode, process.stderr


@pytest.mark.parametrize(
    ("script", "args"),
    [
        ("theory.py", ["sigma-min", "--hp", "0,0.5", "--N", "5,10"]),
        ("simulate.py", ["--N", "3", "--duration", "1", "--name", "piped"]),
    ],
)
def test_a_tool_writing_into_a_closed_pipe_exits_141_without_a_traceback(tmp_path: Path, script: str, args: list[str]) -> None:
    code, stderr = run_into_a_closed_pipe(script, *args, *(["--out", str(tmp_path)] if script == "simulate.py" else []))
    assert code == 141, stderr
    assert "Traceback" not in stderr and "BrokenPipeError" not in stderr


def test_a_run_whose_output_pipe_is_closed_still_finishes_its_bag(tmp_path: Path) -> None:
    code, stderr = run_into_a_closed_pipe("spawn_platoon.py", "--N", "3", "--duration", "1", "--out", str(tmp_path), "--name", "piped")
    assert code == 141, stderr
    assert "Traceback" not in stderr
    run = read_run(tmp_path / "piped")
    assert run.status == "completed"
    assert (run.counts == 1).all()
