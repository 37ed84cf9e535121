"""Realtime mode: wall-clock control periods over an emulated V2V link (delay, loss)."""

from __future__ import annotations

from pathlib import Path

from platoon_core.run.bagread import read_run
from platoon_core.study.metrics import diagnostic_totals
from tests.helpers import DEFAULT_SCHEDULER, assert_readable_by_rosbags_and_mcap, run_script


def realtime_run(tmp_path: Path, name: str, *link: str, scheduler: str = DEFAULT_SCHEDULER) -> dict[str, float]:
    result = run_script(
        "spawn_platoon.py",
        *("--N", "4", "--hp", "0.5", "--spacing", "2", "--mode", "realtime", "--dt", "0.02", "--duration", "2", "--seed", "3"),
        *link,
        *("--out", str(tmp_path), "--name", name, "--quiet"),
    )
    assert result.returncode == 0, result.stdout + result.stderr
    run = read_run(tmp_path / name)
    assert (run.counts[1:] == 1).all(), "every step of every vehicle, once"
    assert_readable_by_rosbags_and_mcap(tmp_path / name)
    reports = run.diagnostics()
    assert {values["scheduler"] for values in reports.values()} == {scheduler}, "each vehicle says how its periods were scheduled"
    # each vehicle's radar view of the one ahead: the gap starts at 2 m, stays positive, and no vehicle reaches another
    assert all(0 < float(values["min_gap_m"]) <= 2 and values["first_collision_step"] == "none" for values in reports.values())
    totals = diagnostic_totals(reports)
    assert totals["vehicles"] == 4
    assert totals["periods"] >= 4 * 99, "a period per step at least (the first step starts the count)"
    return totals


def test_link_delay_and_loss_age_the_neighbour_states(tmp_path: Path) -> None:
    clean = realtime_run(tmp_path, "clean")
    lossy = realtime_run(tmp_path, "lossy", "--delay-ms", "60", "--loss", "0.5", "--thread-priority", "0", scheduler="SCHED_OTHER")
    assert clean["mean_neighbour_age_ms"] < 40, "without a link model a state is used within about a period (20 ms)"
    assert lossy["max_neighbour_age_ms"] >= 60, "a 60 ms link delay makes every neighbour state at least 60 ms old"
    assert lossy["mean_neighbour_age_ms"] >= 60 + 0.5 * 20, "and losing half of them ages them by at least another half period"
