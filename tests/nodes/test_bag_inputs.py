"""--leader bag:RUN and --disturbance bag:RUN drive a new platoon with the inputs an earlier run recorded."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from platoon_core.run.bagread import read_run
from tests.helpers import HETEROGENEOUS, relative_error, run_script


@pytest.mark.parametrize(
    ("leader", "disturbance"),
    [
        ("step:speed=1", "pulse:vehicle=2,force=1,start=0.5,width=1"),  # the default leader: its speed steps at t = 0
        ("sine:speed=1,amplitude=0.5,frequency=0.3", "noise:vehicle=0,norm=1"),
        ("brake:speed=1,decel=1,time=1", "worst:tf=1"),  # a disturbance that depends on the state
    ],
)
def test_rerunning_with_the_recorded_inputs_reproduces_the_run(tmp_path: Path, leader: str, disturbance: str) -> None:
    common = [*HETEROGENEOUS, "--duration", "3", "--out", str(tmp_path), "--quiet"]
    first = run_script("spawn_platoon.py", *common, "--leader", leader, "--disturbance", disturbance, "--name", "a")
    assert first.returncode == 0, first.stdout + first.stderr
    inputs = ["--leader", f"bag:{tmp_path / 'a'}", "--disturbance", f"bag:{tmp_path / 'a'}"]
    again = run_script("spawn_platoon.py", *common, *inputs, "--name", "b")
    assert again.returncode == 0, again.stdout + again.stderr
    a, b = read_run(tmp_path / "a"), read_run(tmp_path / "b")
    assert (b.counts == 1).all()
    for field in a.states:
        assert relative_error(b.states[field], a.states[field]) <= 1e-9, field
    assert b.config.leader.spec.kind == "bag" and b.config.disturbance.spec.kind == "bag"

    # another controller (symmetric velocity coupling) under exactly the same inputs, on the reference engine
    other = run_script("simulate.py", *[f for f in common if f != "--quiet"], *inputs, "--hp", "0", "--name", "c")
    assert other.returncode == 0, other.stderr
    c = read_run(tmp_path / "c")
    for field in ("position", "velocity", "acceleration"):
        assert np.array_equal(c.states[field][0], a.states[field][0]), f"the same leader {field}"
    assert np.array_equal(c.states["velocity"][:, 0], a.states["velocity"][:, 0]), "the same initial speed"
    assert np.array_equal(c.states["disturbance"][1:], a.states["disturbance"][1:]), "the same disturbances"
    assert not np.allclose(c.states["position"][1:], a.states["position"][1:]), "but another response"


def test_a_recorded_run_that_cannot_drive_this_one_is_refused(tmp_path: Path) -> None:
    assert run_script("simulate.py", "--N", "3", "--duration", "2", "--out", str(tmp_path), "--name", "src").returncode == 0
    source = f"bag:{tmp_path / 'src'}"
    for flags, text in (
        (["--N", "4", "--disturbance", source, "--duration", "2"], "need --N 3"),
        (["--N", "3", "--leader", source, "--dt", "0.1", "--duration", "2"], "--dt 0.05"),
        (["--N", "3", "--leader", source, "--duration", "10"], "at most 2 s"),
        (["--N", "3", "--leader", f"bag:{tmp_path / 'missing'}"], "not a directory"),
    ):
        result = run_script("spawn_platoon.py", *flags, "--out", str(tmp_path), "--name", "x")
        assert result.returncode == 2 and text in result.stderr and "argument --" in result.stderr, result.stderr
        assert not (tmp_path / "x").exists()
