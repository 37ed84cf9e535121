"""A run's spacing error along the string, measured, and the theory's peak beside it."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.run.config import RunConfig
from platoon_core.run.record import sampled_run
from platoon_core.study import compare
from platoon_core.study.analysis import run_metrics
from platoon_core.study.propagation import propagation, theory_peak


def config_of(*flags: str) -> RunConfig:
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    return config_from_args(
        parser.parse_args(["--N", "8", "--spacing", "5", "--leader", "brake", "--duration", "40", "--dt", "0.02", *flags])
    )


def reference(config: RunConfig) -> dict[str, object]:
    c = config
    trajectory = sampled_run(c)
    return run_metrics(config, trajectory, "completed")


def test_the_norms_are_each_vehicle_s_and_their_ratios_those_of_neighbours() -> None:
    config = config_of("--law", "acc:h=0.8", "--dynamics", "lag:tau=0.5")
    c = config
    trajectory = sampled_run(c)
    measured = propagation(config, trajectory)
    l2 = np.sqrt((trajectory.spacing_error**2).sum(axis=0) * config.dt)
    assert np.allclose(measured["spacing_error_l2"], l2) and np.allclose(
        measured["spacing_error_linf"], np.abs(trajectory.spacing_error).max(axis=0)
    )
    assert np.allclose(measured["l2_ratios"], l2[1:] / l2[:-1]) and measured["head_to_tail_l2"] == pytest.approx(l2[-1] / l2[0])
    assert measured["max_l2_ratio"] == pytest.approx(max(l2[1:] / l2[:-1]))


@pytest.mark.parametrize(
    ("flags", "has_theory"),
    [
        (["--law", "acc:h=0.8", "--dynamics", "lag:tau=0.5"], True),
        (["--law", "ploeg", "--dynamics", "lag:tau=0.1"], True),
        (["--law", "linear", "--topology", "bd"], False),  # not predecessor to vehicle
        (["--law", "acc", "--dynamics", "lag:tau=[0.4,0.5,0.4,0.5,0.4,0.5,0.4,0.5]"], False),  # not one vehicle model
        (["--law", "acc", "--dynamics", "lag:tau=[0.4,0.5,0.5,0.5,0.5,0.5,0.5,0.4]"], False),  # its ends alike, not its middle
        (["--law", "acc", "--dynamics", "lag:tau=[0.5,0.5,0.5,0.5,0.5,0.5,0.5,0.5]"], True),  # a list of one model
        ([], False),  # the paper's law runs on bd
    ],
)
def test_the_theory_s_peak_stands_beside_the_measured_ratio_where_the_theory_has_one(flags: list[str], has_theory: bool) -> None:
    metrics = reference(config_of(*flags))
    measured = metrics["propagation"]
    assert isinstance(measured, dict)
    assert (theory_peak(config_of(*flags)) is not None) == has_theory == (measured["gamma_hinf"] is not None)
    if has_theory:
        assert measured["max_l2_ratio"] <= measured["gamma_hinf"] * 1.01


def test_a_comparison_puts_each_run_in_a_row_beside_its_theory_and_draws_the_norms(tmp_path: Path) -> None:
    rows = [
        reference(config_of(*flags, "--name", name))
        for name, flags in (("acc", ["--law", "acc:h=0.8", "--dynamics", "lag:tau=0.5"]), ("bd", ["--law", "linear", "--topology", "bd"]))
    ]
    report = compare.write_comparison(rows, tmp_path)
    text = report.read_text()
    assert "| acc | acc:h=0.8,lambda=0.5 | lag:tau=0.5 | pf |" in text and "| bd | linear:kp=1,kv=2,h=0 | double-integrator | bd |" in text
    assert f"{rows[0]['propagation']['gamma_hinf']:.4g}" in text and "—" in text  # the theory's peak, and none for bd
    assert (tmp_path / "compare_l2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "flags",
    [
        ["--law", "linear", "--topology", "bd", "--m", "1,1.2,0.8,1,1.1,0.9,1,1.3"],  # the run's own masses
        ["--law", "linear:kp=0.5,kv=1", "--topology", "tpf", "--dynamics", "lag:tau=0.2", "--delay-steps", "5"],
        ["--law", "path", "--dynamics", "lag:tau=0.5", "--delay-steps", "3"],
        ["--law", "ploeg", "--dynamics", "lag:tau=0.1", "--delay-steps", "5"],
        ["--law", "acc:h=0.8", "--dynamics", "lag:tau=0.5"],
    ],
)
def test_the_theory_s_head_to_tail_gain_of_the_run_s_own_string_bounds_its_ratio(flags: list[str]) -> None:
    measured = reference(config_of(*flags))["propagation"]
    assert isinstance(measured, dict)
    assert measured["head_to_tail_theory"] is not None
    assert 0 < measured["head_to_tail_l2"] <= measured["head_to_tail_theory"] * 1.01


def test_the_paper_s_own_string_has_its_own_theory_not_a_head_to_tail_gain() -> None:
    assert reference(config_of())["propagation"]["head_to_tail_theory"] is None  # type: ignore[index]
