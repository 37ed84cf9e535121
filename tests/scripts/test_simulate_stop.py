"""simulate.py stopped by SIGTERM as by Ctrl-C, in either phase: exit 130, a finished bag that says so, or no run directory."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from platoon_core.run.bagread import read_run
from tests.helpers import SCRIPTS, run_script, stop_and_wait, wait_for

pytestmark = pytest.mark.alone  # each judges a signalled process within a time limit (pyproject.toml's markers)

#: About a second of simulation, then several seconds of writing 8e6 states.
LONG = ["--N", "400", "--hp", "0.5", "--dt", "0.002", "--duration", "40"]


def stopped_when(out: Path, ready: Callable[[Path], bool], how: str = "sigterm") -> subprocess.CompletedProcess[str]:
    """simulate.py of LONG into out/run, stopped (SIGTERM, or Ctrl-C to its process group) once ``ready(out / "run")``."""
    command = [sys.executable, str(SCRIPTS / "simulate.py"), *LONG, "--out", str(out), "--name", "run"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    wait_for(lambda: ready(out / "run") or process.poll() is not None)
    out_text, err_text = stop_and_wait(process, how, within=30)
    return subprocess.CompletedProcess(command, process.returncode, out_text, err_text)


@pytest.mark.parametrize("how", ["sigterm", "ctrl-c"])
def test_stopped_while_simulating_it_leaves_no_run_directory_and_the_name_is_free(tmp_path: Path, how: str) -> None:
    result = stopped_when(tmp_path, Path.exists, how)  # the directory is claimed, the bag not yet begun
    assert result.returncode == 130 and "Traceback" not in result.stderr, result.stderr
    assert not (tmp_path / "run").exists() or any((tmp_path / "run").glob("*.mcap")), "either no directory, or a bag"
    if not (tmp_path / "run").exists():
        again = run_script("simulate.py", "--N", "3", "--duration", "1", "--out", str(tmp_path), "--name", "run")
        assert again.returncode == 0, again.stderr


@pytest.mark.parametrize("how", ["sigterm", "ctrl-c"])
def test_stopped_while_writing_it_leaves_a_finished_interrupted_bag(tmp_path: Path, how: str) -> None:
    result = stopped_when(tmp_path, lambda run: sum(f.stat().st_size for f in run.glob("*.mcap")) > 2**20, how)  # states written
    assert result.returncode == 130 and "Traceback" not in result.stderr, result.stderr
    run = read_run(tmp_path / "run")
    assert run.status == "interrupted" and run.truncated is None and run.counts[:, 0].all()
