"""One platoon started by two spawn_platoon.py invocations, as on two hosts (here: one machine)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from platoon_core.run.bagread import read_run
from tests.helpers import HETEROGENEOUS, SCRIPTS, assert_equals_reference, run_script

COMMON = [*HETEROGENEOUS, "--leader", "step:speed=1", "--disturbance", "pulse:vehicle=2,force=1,start=0.2,width=0.3", "--duration", "2"]


def test_a_platoon_split_over_two_spawns_equals_the_reference(tmp_path: Path) -> None:
    vehicles_only = subprocess.Popen(
        [sys.executable, str(SCRIPTS / "spawn_platoon.py"), *COMMON, "--vehicles", "1-2", "--no-supervisor", "--run-id", "split-1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        with_supervisor = run_script(
            "spawn_platoon.py", *COMMON, "--vehicles", "3-5", "--run-id", "split-1", "--out", str(tmp_path), "--name", "split", "--quiet"
        )
        out, err = vehicles_only.communicate(timeout=60)
    finally:
        if vehicles_only.poll() is None:
            vehicles_only.kill()
            vehicles_only.wait()
    assert with_supervisor.returncode == 0, with_supervisor.stdout + with_supervisor.stderr
    assert vehicles_only.returncode == 0, "the vehicles-only host ends by itself with its run: " + out + err
    assert not (tmp_path / "split-vehicles").exists()
    assert assert_equals_reference(tmp_path / "split", *COMMON).config.run_id == "split-1"


def test_every_vehicle_reports_its_final_diagnostics_into_the_bag(tmp_path: Path) -> None:
    result = run_script("spawn_platoon.py", *COMMON, "--processes", "2", "--out", str(tmp_path), "--name", "diag", "--quiet")
    assert result.returncode == 0, result.stdout + result.stderr
    reports = read_run(tmp_path / "diag").diagnostics()
    assert sorted(reports) == [f"/platoon/vehicle_{i}" for i in range(1, 6)]
    for values in reports.values():
        assert values["final"] == "True" and values["step"] == values["num_steps"] == "40"
        assert values["rejected"] == "0"
    assert "vehicles:     5 reported, 0 messages rejected" in result.stdout


@pytest.mark.parametrize("run_id", ["6953719e167", "000123", "true"])
def test_a_run_id_that_reads_as_a_number_or_a_bool_stays_a_string(tmp_path: Path, run_id: str) -> None:
    """Default run IDs are random hex: about one in a hundred is all digits or digits around one 'e'."""
    result = run_script(
        "spawn_platoon.py", "--N", "2", "--duration", "0.5", "--run-id", run_id, "--out", str(tmp_path), "--name", "id", "--quiet"
    )
    assert result.returncode == 0, result.stdout + result.stderr
    run = read_run(tmp_path / "id")
    assert run.config.run_id == run_id
    assert (run.counts == 1).all()
