"""analyze.py: a bad run in a directory of runs is reported and skipped, the others analysed; metrics go
beside each bag, or under --out; a run directory it cannot write to is said so, never a traceback."""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import io
import json
import os
import shutil
import stat
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.graph.streams import DEFAULT_WINDOW
from platoon_core.run.record import reference_run, write_trajectory_bag
from platoon_core.run.simulate import simulate_sampled
from tests.helpers import SCRIPTS, run_script

sys.path.insert(0, str(SCRIPTS))
import analyze


def record(out: Path, name: str, *flags: str) -> Path:
    """A reference run of 3 vehicles, 30 s, noise on every vehicle (several chunks), at ``out / name``."""
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    args = parser.parse_args(["--N", "3", "--duration", "30", "--disturbance", "noise", *flags, "--out", str(out), "--name", name])
    reference_run(config_from_args(args, window=DEFAULT_WINDOW), out / name)
    return out / name


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return record(tmp_path_factory.mktemp("analyze"), "source")


def copy(source: Path, to: Path) -> Path:
    shutil.copytree(source, to, ignore=shutil.ignore_patterns(analyze.METRICS))
    return to


def cut(run: Path) -> Path:
    """The run with its MCAP file cut in half: a partial bag."""
    mcap = next(run.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    return run


def not_a_bag(run: Path) -> Path:
    run.mkdir()
    (run / "metadata.yaml").write_text("not: a bag\n")
    return run


def analyze_main(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = analyze.main(list(argv))
    return code, out.getvalue(), err.getvalue()


def test_a_bad_run_in_a_directory_is_named_and_skipped_and_the_others_analysed(source: Path, tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    good = [copy(source, runs / name) for name in ("a", "c")]
    foreign, partial = not_a_bag(runs / "b"), cut(copy(source, runs / "d"))
    code, out, err = analyze_main(str(runs))
    assert code == analyze.REFUSED, "a run was refused: the exit code says so"
    assert f"{foreign}: no readable rosbag2 metadata.yaml" in err and f"{partial}: partial:" in err
    assert err.count("skipped") == 2 and "Traceback" not in err
    for run in good:
        assert json.loads((run / analyze.METRICS).read_text())["status"] == "completed"
        assert f"│ {run.name} " in out
    assert not (foreign / analyze.METRICS).exists() and not (partial / analyze.METRICS).exists()
    assert "│ b " not in out and "│ d " not in out

    code, out, err = analyze_main(str(runs), "--partial")
    assert code == analyze.REFUSED and "partial (completed)" in out and err.count("skipped") == 1
    shutil.rmtree(foreign)
    code, out, err = analyze_main(str(runs))
    assert code == analyze.PARTIAL, "only a partial bag was skipped: the exit code of a partial bag"
    assert "│ a " in out and "│ c " in out


def test_a_bad_run_named_itself_ends_the_analysis(source: Path, tmp_path: Path) -> None:
    good, foreign = copy(source, tmp_path / "good"), not_a_bag(tmp_path / "foreign")
    code, out, err = analyze_main(str(foreign), str(good))
    assert code == 2 and f"error: {foreign}: no readable rosbag2 metadata.yaml" in err and "skipped" not in err
    assert out == "" and not (good / analyze.METRICS).exists()
    code, out, err = analyze_main(str(cut(copy(source, tmp_path / "cut"))))
    assert code == analyze.PARTIAL and "give --partial" in err and out == ""


@pytest.mark.parametrize("vehicle", [0, 2])
def test_a_run_that_lacks_a_vehicle_s_step_0_is_named_not_a_traceback(tmp_path: Path, vehicle: int) -> None:
    """A run stopped while it started (some vehicles never sent step 0) has no whole step for the metrics."""
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    config = config_from_args(parser.parse_args(["--N", "3", "--duration", "1", "--out", str(tmp_path), "--name", "run"]))
    trajectory = simulate_sampled(config.params, config.leader, config.disturbance, config.dt, config.num_steps)
    if vehicle == 0:
        trajectory.leader[0, 0] = np.nan
    else:
        trajectory.position[0, vehicle - 1] = np.nan  # a state the reader refuses: as if it never came
    write_trajectory_bag(config, trajectory, tmp_path / "run").close("interrupted")
    code, out, err = analyze_main(str(tmp_path / "run"))
    assert code == analyze.REFUSED and out == "" and "Traceback" not in err
    assert f"step 0 of vehicle {vehicle} is not in it" in err


def test_the_scaling_report_covers_the_runs_that_could_be_read(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    for N in (3, 4, 5):
        record(runs, f"N{N}", "--N", str(N), "--duration", "2", "--disturbance", "none")
    not_a_bag(runs / "N0")
    code, out, err = analyze_main(str(runs), "--scaling", "--out", str(tmp_path / "report"))
    assert code == 2 and "N0" in err and "report:" in out, err
    assert (tmp_path / "report" / "report.md").stat().st_size > 0
    assert "time_response.png" in (tmp_path / "report" / "report.md").read_text(), "the step run's figure: runs matched by name"


def test_with_out_the_metrics_go_to_out_run_metrics_json(source: Path, tmp_path: Path) -> None:
    run = copy(source, tmp_path / "runs" / "r1")
    code, _, err = analyze_main(str(run), "--out", str(tmp_path / "out"))
    assert code == 0, err
    assert json.loads((tmp_path / "out" / "r1" / analyze.METRICS).read_text())["name"] == "r1"
    assert not (run / analyze.METRICS).exists()
    # --reuse reads them there; a damaged one is computed again
    (tmp_path / "out" / "r1" / analyze.METRICS).write_text("{not json")
    code, out, err = analyze_main(str(run), "--out", str(tmp_path / "out"), "--reuse")
    assert code == 0 and "│ r1 " in out and "Traceback" not in err
    assert json.loads((tmp_path / "out" / "r1" / analyze.METRICS).read_text())["status"] == "completed"


def test_runs_that_would_share_a_metrics_file_under_out_are_refused(source: Path, tmp_path: Path) -> None:
    a, b = copy(source, tmp_path / "x" / "run"), copy(source, tmp_path / "y" / "run")
    with pytest.raises(SystemExit) as refused, contextlib.redirect_stderr(io.StringIO()) as err:
        analyze.main([str(a), str(b), "--out", str(tmp_path / "out")])
    assert refused.value.code == 2 and "argument --out" in err.getvalue() and str(a) in err.getvalue()
    assert not (tmp_path / "out").exists()


def test_an_out_that_cannot_be_written_is_named(source: Path, tmp_path: Path) -> None:
    (tmp_path / "file").write_text("")
    run = copy(source, tmp_path / "run")
    code, out, err = analyze_main(str(run), "--out", str(tmp_path / "file"))
    assert code == 2 and f"cannot write {tmp_path / 'file' / 'run' / analyze.METRICS}" in err and "│ run " in out
    code, out, err = analyze_main(str(run), "--scaling", "--out", str(tmp_path / "file" / "report"))
    assert code == 2 and "cannot write" in err and "Traceback" not in err


#: capability(7): what lets root write where the permission bits say no.
CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH, PR_CAPBSET_DROP = 1, 2, 24


def without_permission_override() -> None:
    """In a child before exec: the permission bits bind it, root included (it fails harmlessly if not root)."""
    libc = ctypes.CDLL(None, use_errno=True)
    for capability in (CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH):
        libc.prctl(PR_CAPBSET_DROP, capability, 0, 0, 0)


@contextlib.contextmanager
def read_only(directory: Path) -> Iterator[Path]:
    modes = {path: path.stat().st_mode for path in (directory, *directory.iterdir())}
    for path, mode in modes.items():
        path.chmod(mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
    try:
        yield directory
    finally:
        for path, mode in modes.items():
            path.chmod(mode)


def analyze_read_only(*argv: str) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, str(SCRIPTS / "analyze.py"), *argv]
    return subprocess.run(command, capture_output=True, text=True, timeout=120, preexec_fn=without_permission_override, env=os.environ)


def test_a_read_only_run_is_analysed_its_metrics_shown_and_the_directory_named(source: Path, tmp_path: Path) -> None:
    with read_only(copy(source, tmp_path / "archived")) as run:
        result = analyze_read_only(str(run))
        assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
        assert f"cannot write {run / analyze.METRICS} (Permission denied)" in result.stderr and "--out" in result.stderr
        assert "│ archived " in result.stdout and "completed" in result.stdout

        result = analyze_read_only(str(run), "--out", str(tmp_path / "out"))
        assert result.returncode == 0, result.stderr
        assert json.loads((tmp_path / "out" / "archived" / analyze.METRICS).read_text())["status"] == "completed"
        assert not (run / analyze.METRICS).exists()


def test_compare_puts_runs_of_different_laws_side_by_side_with_the_theory(tmp_path: Path) -> None:
    common = ["--N", "6", "--spacing", "5", "--leader", "brake", "--duration", "20", "--out", str(tmp_path)]
    for name, flags in (
        ("acc", ["--law", "acc:h=0.8", "--dynamics", "lag:tau=0.5"]),
        ("ploeg", ["--law", "ploeg", "--dynamics", "lag:tau=0.1"]),
    ):
        assert run_script("simulate.py", *common, *flags, "--name", name).returncode == 0
    result = run_script("analyze.py", str(tmp_path / "acc"), str(tmp_path / "ploeg"), "--compare", "--out", str(tmp_path / "report"))
    assert result.returncode == 0, result.stderr
    text = (tmp_path / "report" / "compare.md").read_text()
    assert "| acc | acc:h=0.8,lambda=0.5 |" in text and "| ploeg | ploeg:h=0.5,kp=0.2,kd=0.7 |" in text
    metrics = json.loads((tmp_path / "report" / "acc" / "metrics.json").read_text())
    assert metrics["propagation"]["max_l2_ratio"] <= metrics["propagation"]["gamma_hinf"] * 1.01
    assert (tmp_path / "report" / "compare_l2.png").exists()
