"""A sweep's grid: laws, vehicle models and topologies are axes, and the paper's model keeps the names its runs always had."""

from __future__ import annotations

from pathlib import Path

from platoon_core.study.sweeps import grid
from tests.helpers import run_script

COMMON = ["--dt", "0.05", "--duration", "10"]


def test_the_paper_s_model_adds_no_flag_so_a_resumed_sweep_finds_its_runs() -> None:
    before = grid([5], [0.5], [0.0], ["step:speed=1"], ["none"], COMMON)
    assert grid([5], [0.5], [0.0], ["step:speed=1"], ["none"], COMMON, laws=["bidirectional"], models=["double-integrator"]) == before
    assert grid([5], [0.5], [0.0], ["step:speed=1"], ["none"], COMMON, topologies=[""]) == before, "the law's own topology"
    assert "--law" not in before[0].flags and before[0].name.startswith("N0005_hp0.5_hd0_step-speed-1-none_")


def test_every_law_and_model_is_a_point_of_its_own_named_after_it() -> None:
    laws, models = ["acc:h=1.2,lambda=0.5", "acc:h=0.8,lambda=0.5"], ["lag:tau=0.5", "double-integrator"]
    points = grid([5, 10], [0.0], [0.0], ["brake"], ["none"], COMMON, laws=laws, models=models)
    assert len({p.name for p in points}) == len(points) == 8
    lagged = [p for p in points if "--dynamics" in p.flags]
    assert len(lagged) == 4 and all("acc-h-" in p.name and "lag-tau-0.5" in p.name for p in lagged)


def test_a_sweep_refuses_a_law_that_does_not_parse_before_any_run(tmp_path: Path) -> None:
    result = run_script("sweep.py", "--N", "3", "--law", "pid", "--out", str(tmp_path))
    assert result.returncode == 2 and "argument --law: unknown law 'pid'" in result.stderr


def test_a_topology_is_an_axis_and_one_a_law_does_not_run_on_is_refused_naming_both_flags(tmp_path: Path) -> None:
    points = grid([5], [0.0], [0.0], ["brake"], ["none"], COMMON, laws=["acc:h=1.2,lambda=0.5"], topologies=["pf", ""])
    assert [p.flags[p.flags.index("--topology") + 1] if "--topology" in p.flags else "" for p in points] == ["pf", ""]
    assert len({p.name for p in points}) == 2
    result = run_script("sweep.py", "--N", "3", "--law", "acc", "--topology", "bd", "--out", str(tmp_path))
    assert result.returncode == 2 and "--law acc runs on --topology pf, not bd" in result.stderr, result.stderr
