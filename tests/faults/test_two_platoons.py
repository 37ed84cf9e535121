"""Two platoons that would share a graph or a run directory: one runs, the other is refused with exit 2."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from platoon_core.run.bagread import read_run
from tests.helpers import HETEROGENEOUS, relative_error, run_script, start_spawn, wait_for_steps

pytestmark = pytest.mark.alone  # see pyproject.toml's markers


@pytest.mark.timeout(600)
def test_a_second_platoon_in_the_same_namespace_and_domain_is_refused_or_both_run_apart(tmp_path: Path) -> None:
    """Refused within seconds when discovery shows it the first supervisor in time; else both runs go on,
    each rejecting the other's messages, and both equal the reference. Never a stall.

    The first runs 12 000 steps, long enough to be running while the second starts; the second only 1200: run apart
    beside the first, 12 000 steps take from 61 s to over 240 s on two cores, past any fair limit.
    """
    model = [*HETEROGENEOUS, "--disturbance", "pulse:vehicle=2,force=1,start=0.2,width=0.3", "--out", str(tmp_path)]
    durations = {"first": "600", "second": "60"}
    first = start_spawn(tmp_path, "first", *model, "--duration", durations["first"])
    try:
        wait_for_steps(tmp_path / "first", 50)
        started = time.monotonic()
        second = run_script("spawn_platoon.py", *model, "--duration", durations["second"], "--name", "second", "--quiet", timeout=180)
        refused_after = time.monotonic() - started
        out, err = first.communicate(timeout=240)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert "Traceback" not in second.stderr
    assert second.returncode in (0, 2), second.stdout + second.stderr
    runs = ["first"]
    if second.returncode == 2:
        assert "--namespace" in second.stderr and "--domain-id" in second.stderr, second.stderr
        assert f"ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}" in second.stderr
        # the whole second launch, its start-up included: seconds on an idle machine, 20.5 s once with three test
        # sessions sharing the two cores
        assert refused_after < 40, f"refused only after {refused_after:.0f} s"
        assert not (tmp_path / "second").exists(), "a refused run leaves no directory"
    else:
        runs.append("second")
    # the first platoon is untouched: the second's vehicles' messages were rejected (and the first's by the second)
    assert first.returncode == 0, out + err
    for name in runs:
        reference = run_script("simulate.py", *model, "--duration", durations[name], "--name", f"reference-{name}")
        assert reference.returncode == 0, reference.stderr
        ref = read_run(tmp_path / f"reference-{name}")
        run = read_run(tmp_path / name)
        assert (run.counts == 1).all(), name
        for field in run.states:
            assert relative_error(run.states[field], ref.states[field]) <= 1e-9, (name, field)


def test_the_same_run_directory_started_twice_at_once_runs_once(tmp_path: Path) -> None:
    flags = [*HETEROGENEOUS, "--duration", "2"]
    # one namespace each, so that only the directory is shared
    launchers = [start_spawn(tmp_path, "same", *flags, "--namespace", f"/platoon_{i}") for i in range(2)]
    results = []
    for launcher in launchers:
        out, err = launcher.communicate(timeout=120)
        results.append((launcher.returncode, out, err))
    codes = sorted(code for code, _, _ in results)
    assert codes == [0, 2], results
    _, out, err = next(r for r in results if r[0] == 2)
    assert "argument --name" in err and "exists already" in err and "Traceback" not in err, err
    assert out == "", "the refused launcher prints no summary (it has no run)"
    run = read_run(tmp_path / "same")
    assert run.status == "completed" and (run.counts == 1).all()
