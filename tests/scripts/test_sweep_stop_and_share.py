"""sweep.py shares its --out and its machine with other sweeps, and stops when it is told to, leaving nothing running.

Every run of two sweeps on one --out ends whole; two network sweeps at once get domains of their own; SIGTERM and
Ctrl-C stop a sweep within seconds with exit 130, its finished runs kept and its partial ones marked for redo.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from platoon_core.run.bagread import read_run
from platoon_core.study.sweeps import DONE, status_of
from tests.helpers import assert_all_ended, descendants, run_script, start_sweep, stop_and_wait, wait_for, wait_for_steps

#: Long enough that the second sweep starts while the first one runs its point.
SHARED_POINT = ["--N", "30", "--hp", "0.5", "--duration", "40", "--dt", "0.002", "--no-analysis"]
#: Points that a worker runs in about a second, and one that runs for half a minute (N = 400: 8e6 states to record).
SHORT, LONG = ["--N", "3,4"], ["--N", "3,4,400"]
GRID = ["--hp", "0.5", "--dt", "0.002", "--duration", "40", "--no-analysis", "--jobs", "2"]


def test_two_sweeps_on_one_out_leave_every_run_whole(tmp_path: Path) -> None:
    first = start_sweep(*SHARED_POINT, "--out", str(tmp_path))
    try:
        wait_for(lambda: any(tmp_path.iterdir()))  # the first sweep has claimed its point
        second = run_script("sweep.py", *SHARED_POINT, "--out", str(tmp_path))
        out, err = first.communicate(timeout=240)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert first.returncode == 0 and second.returncode == 0, out + err + second.stdout + second.stderr
    assert "1 completed" in out and "1 skipped" in second.stdout, "the second waits for the first's run, then keeps it"
    (run,) = [read_run(directory) for directory in tmp_path.iterdir()]
    assert run.status == "completed" and run.truncated is None and (run.counts == 1).all()


@pytest.mark.parametrize(("how", "jobs"), [("sigterm", "2"), ("ctrl-c", "2"), ("ctrl-c", "1")])
def test_a_stopped_reference_sweep_keeps_its_finished_runs_and_leaves_no_process(tmp_path: Path, how: str, jobs: str) -> None:
    """With two jobs the pool's workers stop their points; with one the point runs in the sweep's own process and
    stops at its next step (the signal never lands inside the bag's writing)."""
    assert run_script("sweep.py", *SHORT, *GRID, "--out", str(tmp_path), "--jobs", "1").returncode == 0
    finished = {d.name for d in tmp_path.iterdir()}
    sweep = start_sweep(*LONG, *GRID, "--jobs", jobs, "--out", str(tmp_path))
    wait_for(lambda: len(list(tmp_path.iterdir())) == 3)  # the long point has begun
    started = descendants(sweep.pid)
    assert started or jobs == "1", "the pool's workers"
    out, err = stop_and_wait(sweep, how, within=10)  # a worker left waiting would hold it STOP_GRACE (20 s)
    assert sweep.returncode == 130, out + err
    assert "Traceback" not in err, err
    assert_all_ended(started)
    assert "interrupted: 2 of 3 runs" in out, out
    assert {d.name for d in tmp_path.iterdir() if status_of(d) in DONE} == finished, "the finished runs are kept, whole"
    stopped = [status_of(d) for d in tmp_path.iterdir() if d.name not in finished]
    assert stopped in ([], ["interrupted"]), "the long one stopped before its bag (and left nothing), or with a bag that says so"
    again = run_script("sweep.py", *SHORT, *GRID, "--out", str(tmp_path))
    assert again.returncode == 0 and "2 skipped" in again.stdout, again.stdout + again.stderr


def test_network_sweeps_at_once_get_domains_of_their_own_and_stop_with_interrupted_bags(tmp_path: Path) -> None:
    grid = ["--engine", "ros", "--N", "3", "--hp", "0.5", "--dt", "0.05", "--duration", "20000", "--no-analysis", "--jobs", "1"]
    sweeps = [start_sweep(*grid, "--out", str(tmp_path / name)) for name in ("a", "b")]
    try:
        for name in ("a", "b"):
            wait_for(lambda name=name: any((tmp_path / name).glob("*/metadata.yaml")))  # type: ignore[misc]
            wait_for_steps(next((tmp_path / name).iterdir()), 200)  # both run at once: neither was refused
        started = [pid for sweep in sweeps for pid in descendants(sweep.pid)]
        results = [stop_and_wait(sweep, "sigterm", within=40) for sweep in sweeps]
    finally:
        for sweep in sweeps:
            if sweep.poll() is None:
                sweep.kill()
                sweep.wait()
    for sweep, (out, err) in zip(sweeps, results, strict=True):
        assert sweep.returncode == 130 and "Traceback" not in err, out + err
    assert_all_ended(started)
    for name in ("a", "b"):
        (directory,) = (tmp_path / name).iterdir()
        run = read_run(directory)
        assert run.status == "interrupted" and run.truncated is None
