"""One platoon started by two spawn_platoon.py invocations, as on two hosts (here: one machine)."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from platoon_core.run.bagread import read_run
from tests.helpers import HETEROGENEOUS, SCRIPTS, assert_equals_reference, key_file, run_script

COMMON = [*HETEROGENEOUS, "--leader", "step:speed=1", "--disturbance", "pulse:vehicle=2,force=1,start=0.2,width=0.3", "--duration", "2"]


def split_run(tmp_path: Path, other_key: bool) -> tuple[subprocess.CompletedProcess[str], subprocess.Popen[str], str]:
    """Vehicles 1-2 in one spawn, the rest and the supervisor in another; with ``other_key``, each its own key."""
    first, second = key_file(tmp_path, "a.key"), key_file(tmp_path, "b.key") if other_key else None
    shared = [*COMMON, "--run-id", "split-1", "--startup-timeout", "6"]
    vehicles_only = subprocess.Popen(
        [sys.executable, str(SCRIPTS / "spawn_platoon.py"), *shared, "--vehicles", "1-2", "--no-supervisor", "--run-key", first],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        with_supervisor = run_script(
            "spawn_platoon.py",
            *shared,
            "--vehicles",
            "3-5",
            "--run-key",
            second or first,
            "--out",
            str(tmp_path),
            "--name",
            "split",
            "--quiet",
        )
        if other_key:  # its vehicles never step: it is stopped as a user would stop it
            vehicles_only.send_signal(signal.SIGINT)
        out, err = vehicles_only.communicate(timeout=60)
    finally:
        if vehicles_only.poll() is None:
            vehicles_only.kill()
            vehicles_only.wait()
    return with_supervisor, vehicles_only, out + err


def test_a_platoon_split_over_two_spawns_equals_the_reference(tmp_path: Path) -> None:
    with_supervisor, vehicles_only, output = split_run(tmp_path, other_key=False)
    assert with_supervisor.returncode == 0, with_supervisor.stdout + with_supervisor.stderr
    assert vehicles_only.returncode == 0, "the vehicles-only host ends by itself with its run: " + output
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


def test_a_host_with_another_key_is_refused_and_the_message_names_run_key(tmp_path: Path) -> None:
    with_supervisor, _, _ = split_run(tmp_path, other_key=True)
    assert with_supervisor.returncode == 4, with_supervisor.stdout + with_supervisor.stderr
    assert "every state of vehicles 1..2" in with_supervisor.stdout
    assert "has the tag of another key: give every host of the run the same --run-key" in with_supervisor.stdout
    run = read_run(tmp_path / "split")
    assert run.message_counts.get("/platoon/vehicle_1/state", 0) == 0, "nothing of the other key's vehicles is on the run's topics"
    assert run.message_counts["/platoon/rejected"] >= 2, "their states are in the quarantine"
