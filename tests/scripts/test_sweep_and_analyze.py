"""sweep.py and analyze.py end to end: a small grid, resumed, analysed and classified."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from platoon_core.common.paths import being_written
from platoon_core.run.bagread import read_config, read_run
from platoon_core.study.paper import network_check
from platoon_core.study.sweeps import STOP_GRACE, status_of
from tests.helpers import run_script, script_here, start_sweep, stop_and_wait, wait_for


def test_a_small_reference_sweep_classifies_spsv_as_quadratic_and_spav_as_linear(tmp_path: Path) -> None:
    grid = ["--out", str(tmp_path), "--N", "5,10,20,40", "--hp", "0,0.5", "--duration", "5"]
    first = run_script("sweep.py", *grid)
    assert first.returncode == 0, first.stdout + first.stderr
    assert "8 runs" in first.stdout and "8 completed" in first.stdout
    groups = {(g["hp"], g["hd"]): g for g in json.loads((tmp_path / "analysis" / "scaling.json").read_text())}
    spsv, spav = groups[(0.0, 0.0)], groups[(0.5, 0.0)]
    assert spsv["paper_region"] == "B" and spsv["fits"]["inverse_sigma_min"]["growth"] == "quadratic"
    assert spav["paper_region"] == "A" and spav["fits"]["inverse_sigma_min"]["growth"] == "linear"
    for name in ("report.md", "report.html", "sigma_min.png", "h_max.png", "other_quantities.png"):
        assert (tmp_path / "analysis" / name).stat().st_size > 0, name
    (point,) = tmp_path.glob("N0010_hp0.5_hd0_step-speed-1-none_*")
    metrics = json.loads((tmp_path / "analysis" / point.name / "metrics.json").read_text())  # analyze.py --out analysis
    assert metrics["N"] == 10 and metrics["status"] == "completed" and metrics["bound_held"] is True

    again = run_script("sweep.py", *grid, "--no-analysis")
    assert again.returncode == 0 and "8 skipped" in again.stdout, "a second call resumes: nothing is run twice"


def test_a_sweep_of_other_laws_under_manoeuvres_gives_every_run_its_manoeuvres_and_a_report(tmp_path: Path) -> None:
    flags = ["--N", "4,6", "--hp", "0", "--law", "acc", "--law", "linear", "--duration", "8", "--jobs", "2"]
    manoeuvres = ["--manoeuvre", "cut-in:at=2,ahead-of=3,gap=3", "--manoeuvre", "leave:vehicle=2,at=5"]
    result = run_script("sweep.py", *flags, *manoeuvres, "--out", str(tmp_path))
    assert result.returncode == 0, result.stdout + result.stderr
    runs = sorted(p for p in tmp_path.iterdir() if p.name.startswith("N"))
    assert len(runs) == 4 and all(read_config(run).roster is not None for run in runs)
    assert {str(read_config(run).roster) for run in runs} == {"cut-in:at=2,ahead-of=3,gap=3;leave:at=5,vehicle=2"}
    assert (tmp_path / "analysis" / "report.md").stat().st_size > 0 and (tmp_path / "analysis" / "h_max.png").exists()


def test_a_partial_run_is_run_again(tmp_path: Path) -> None:
    grid = ["--out", str(tmp_path), "--N", "3", "--hp", "0.5", "--duration", "1", "--no-analysis"]
    assert run_script("sweep.py", *grid).returncode == 0
    run = next(p for p in tmp_path.iterdir() if p.is_dir())
    metadata = run / "metadata.yaml"
    metadata.write_text(metadata.read_text().replace("status: completed", "status: interrupted"))
    result = run_script("sweep.py", *grid)
    assert result.returncode == 0 and "1 completed" in result.stdout


def test_a_ros_engine_sweep_records_bags_the_analysis_reads(tmp_path: Path) -> None:
    result = run_script("sweep.py", "--engine", "ros", "--out", str(tmp_path), "--N", "2,3,4", "--hp", "0.5", "--duration", "1")
    assert result.returncode == 0, result.stdout + result.stderr
    rows = [json.loads(p.read_text()) for p in sorted(tmp_path.glob("analysis/*/metrics.json"))]  # analyze.py --out analysis
    assert [r["N"] for r in rows] == [2, 3, 4] and all(r["status"] == "completed" for r in rows)
    # the preset's check of the network (paper.network_check): each bag against the sampled reference of its config
    recorded = [read_run(tmp_path / p.parent.name) for p in sorted(tmp_path.glob("analysis/*/metrics.json"))]
    check = network_check([(run.config, run.trajectory()) for run in recorded])
    assert check["checks"][0]["outcome"] == "agrees", check
    assert [r["steps"] for r in check["rows"]] == [20, 20, 20]


def test_analyze_rejects_what_is_not_a_run(tmp_path: Path) -> None:
    missing = script_here("analyze.py", str(tmp_path / "nothing"))
    assert missing.returncode == 2 and "no such directory" in missing.stderr
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "metadata.yaml").write_text("not: a bag\n")
    foreign = script_here("analyze.py", str(tmp_path / "run"))
    assert foreign.returncode == 2 and "metadata.yaml" in foreign.stderr
    bad = script_here("sweep.py", "--out", str(tmp_path / "s"), "--N", "0")
    assert bad.returncode == 2 and "argument --N" in bad.stderr and not (tmp_path / "s").exists()


def test_points_that_differ_in_any_flag_are_different_runs(tmp_path: Path) -> None:
    """Names are readable, but a digest of every flag makes them unique: no two points share a directory."""
    grid = ["--out", str(tmp_path), "--N", "3", "--hp", "0.1,0.1000001", "--duration", "1", "--no-analysis"]
    grid += ["--disturbance", "pulse:vehicle=1,force=2", "--disturbance", "pulse:vehicle=1,force=-2"]
    first = run_script("sweep.py", *grid)
    assert first.returncode == 0 and "4 runs" in first.stdout and "4 completed" in first.stdout, first.stdout + first.stderr
    assert len(list(tmp_path.glob("N0003_*"))) == 4


def test_a_run_is_resumed_only_where_its_recorded_configuration_is_the_requested_one(tmp_path: Path) -> None:
    grid = ["--out", str(tmp_path), "--N", "3", "--hp", "0.5", "--no-analysis"]
    assert "1 completed" in run_script("sweep.py", *grid, "--duration", "1").stdout
    assert "1 skipped" in run_script("sweep.py", *grid, "--duration", "1").stdout
    for flags in (["--duration", "2"], ["--dt", "0.1", "--duration", "1"]):
        again = run_script("sweep.py", *grid, *flags)
        assert again.returncode == 0 and "1 completed" in again.stdout, f"{flags}: {again.stdout}{again.stderr}"
    # the recorded configuration decides, not the name: a completed bag of another run under this name is run again
    short, longer = sorted(tmp_path.iterdir(), key=lambda p: p.stat().st_mtime)[:2]
    for file in short.iterdir():
        file.unlink()
    for file in longer.iterdir():
        shutil.copy(file, short / file.name)
    again = run_script("sweep.py", *grid, "--duration", "1")
    assert "1 completed" in again.stdout, again.stdout + again.stderr


SMALL_GRID = ["--N", "3,4,5", "--hp", "0,0.5", "--disturbance", "noise:norm=0.5", "--duration", "4", "--no-analysis"]


def same_results(a: Path, b: Path) -> None:
    """Every point of two sweeps: the same names, and bags holding the same states."""
    names = sorted(p.name for p in a.iterdir() if p.is_dir() and p.name != "analysis")
    assert names and names == sorted(p.name for p in b.iterdir() if p.is_dir() and p.name != "analysis")
    for name in names:
        first, second = read_run(a / name), read_run(b / name)
        assert first.status == second.status == "completed"
        for field, values in first.states.items():
            assert np.array_equal(values, second.states[field], equal_nan=True), f"{name}: {field}"


def test_points_in_parallel_give_what_they_give_one_after_another(tmp_path: Path) -> None:
    """Runs, metrics, the report and its figures: the same bytes whether the sweep runs one thing at a time or
    three; each run's metrics are kept beside its bag by the process that ran it, and a resumed sweep keeps them."""
    analysed = [flag for flag in SMALL_GRID if flag != "--no-analysis"]
    one = run_script("sweep.py", "--out", str(tmp_path / "one"), *analysed, "--jobs", "1")
    two = run_script("sweep.py", "--out", str(tmp_path / "two"), *analysed, "--jobs", "3")
    assert one.returncode == two.returncode == 0, one.stderr + two.stderr
    assert "6 completed" in two.stdout and "3 at a time" in two.stdout and "report: " in two.stdout
    same_results(tmp_path / "one", tmp_path / "two")
    report = sorted(p.name for p in (tmp_path / "one" / "analysis").iterdir() if p.is_file())
    assert {"report.md", "report.html", "scaling.json", "h_max.png", "other_quantities.png", "sigma_min.png"} <= set(report)
    for name in report:
        assert (tmp_path / "one" / "analysis" / name).read_bytes() == (tmp_path / "two" / "analysis" / name).read_bytes(), name
    kept = {run: (run / "metrics.json").stat().st_mtime_ns for run in (tmp_path / "two").glob("N*")}
    assert len(kept) == 6
    again = run_script("sweep.py", "--out", str(tmp_path / "two"), *SMALL_GRID, "--jobs", "3")
    assert "6 skipped" in again.stdout, "resumable in parallel too"
    assert {run: (run / "metrics.json").stat().st_mtime_ns for run in kept} == kept, "nothing analysed again"


@contextlib.contextmanager
def dask_cluster(tmp_path: Path, workers: int) -> Iterator[str]:
    """A Dask scheduler and ``workers`` one-thread workers, from the project's environment; its address."""
    scheduler_file = tmp_path / "scheduler.json"
    dask = str(Path(sys.executable).parent / "dask")
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    common = ["--scheduler-file", str(scheduler_file), "--no-dashboard"]
    processes = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", *common], **quiet)]  # type: ignore[call-overload]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        for _ in range(workers):
            worker = [dask, "worker", "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1", *common]
            processes.append(subprocess.Popen(worker, cwd=tmp_path, **quiet))  # type: ignore[call-overload]
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(workers, timeout=60)
        yield address
    finally:
        for process in processes:  # each in a session of its own: the worker's nanny and its worker process go too
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGTERM)
        for process in processes:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


@pytest.mark.alone
def test_a_dask_cluster_of_two_workers_runs_the_grid_as_a_local_sweep_does(tmp_path: Path) -> None:
    local = run_script("sweep.py", "--out", str(tmp_path / "local"), *SMALL_GRID, "--jobs", "1")
    assert local.returncode == 0, local.stderr
    with dask_cluster(tmp_path, workers=2) as address:
        remote = run_script("sweep.py", "--out", str(tmp_path / "cluster"), *SMALL_GRID, "--scheduler", address)
        assert remote.returncode == 0, remote.stdout + remote.stderr
        assert "6 completed" in remote.stdout and f"on {address}" in remote.stdout
        same_results(tmp_path / "local", tmp_path / "cluster")
        for run in (tmp_path / "cluster").glob("N*"):  # analysed on the worker that ran it, the client asked for none
            assert json.loads((run / "metrics.json").read_text()) == json.loads(
                (tmp_path / "local" / run.name / "metrics.json").read_text()
            ) | {"run_id": read_run(run).config.run_id}
        again = run_script("sweep.py", "--out", str(tmp_path / "cluster"), *SMALL_GRID, "--scheduler", address)
        assert "6 skipped" in again.stdout
        stopped = tmp_path / "stopped"  # a point of half a minute on a worker, the sweep stopped as it runs
        sweep = start_sweep(
            "--N",
            "3,400",
            "--hp",
            "0.5",
            "--dt",
            "0.002",
            "--duration",
            "40",
            "--no-analysis",
            "--out",
            str(stopped),
            "--scheduler",
            address,
        )
        wait_for(lambda: any(stopped.glob("N0400*/*.mcap")))
        asked = time.monotonic()
        out, err = stop_and_wait(sweep, "sigterm", within=15)
        assert sweep.returncode == 130 and "Traceback" not in err, out + err
        assert time.monotonic() - asked < STOP_GRACE, "the worker's point saw the sweep's stop event within its poll"
        (long_run,) = stopped.glob("N0400*")
        assert status_of(long_run) == "interrupted" and not being_written(long_run)
        from distributed import Client

        with Client(address, timeout="30s") as client:  # the workers are free for the next sweep
            wait_for(lambda: not any(client.processing().values()), timeout=10)


def test_a_scheduler_that_does_not_answer_is_named(tmp_path: Path) -> None:
    unanswered = ["--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "2"]
    result = run_script("sweep.py", "--out", str(tmp_path), "--N", "3", "--duration", "1", *unanswered)
    assert result.returncode == 2 and "argument --scheduler" in result.stderr and "Traceback" not in result.stderr
    bad = script_here("sweep.py", "--out", str(tmp_path), "--N", "3", "--jobs", "0")
    assert bad.returncode == 2 and "argument --jobs" in bad.stderr
    never = script_here("sweep.py", "--out", str(tmp_path), "--N", "3", "--scheduler-timeout", "-1")
    assert never.returncode == 2 and "argument --scheduler-timeout" in never.stderr


def test_a_continuous_point_is_its_own_run_and_never_resumed_from_a_sampled_bag(tmp_path: Path) -> None:
    grid = ["--out", str(tmp_path), "--N", "3", "--hp", "0.5", "--duration", "1", "--no-analysis"]
    assert "1 completed" in run_script("sweep.py", *grid).stdout
    continuous = run_script("sweep.py", *grid, "--integrator", "continuous")
    assert continuous.returncode == 0 and "1 completed" in continuous.stdout, continuous.stdout + continuous.stderr
    sampled, other = sorted(tmp_path.iterdir(), key=lambda p: p.stat().st_mtime)
    assert sampled.name != other.name
    assert "integrator: continuous" in (other / "metadata.yaml").read_text()
    # the sampled run's bag under the continuous point's name: run again, not taken for it
    for file in other.iterdir():
        file.unlink()
    for file in sampled.iterdir():
        shutil.copy(file, other / file.name)
    again = run_script("sweep.py", *grid, "--integrator", "continuous")
    assert "1 completed" in again.stdout and "integrator: continuous" in (other / "metadata.yaml").read_text()


def test_flags_that_do_not_go_together_are_refused_before_any_run(tmp_path: Path) -> None:
    out = ["--out", str(tmp_path / "s"), "--N", "3", "--no-analysis"]
    for flags, name in ((["--engine", "ros", "--integrator", "continuous"], "--integrator"), (["--publish"], "--publish")):
        refused = script_here("sweep.py", *out, *flags)
        assert refused.returncode == 2 and f"argument {name}" in refused.stderr and "Traceback" not in refused.stderr, refused.stderr
    assert not (tmp_path / "s").exists()
