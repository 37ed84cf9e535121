"""The report's response figure draws each curve from the extremes of its time bins, kept beside the run by the
sweep's worker, and draws the same picture from them as from the bag."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.model.params import PlatoonParams
from platoon_core.model.trajectory import Trajectory
from platoon_core.run.record import reference_run
from platoon_core.study import figures, runs
from tests.fuzzing import budget
from tests.protocol_platoon import config_of


def trajectory_of(velocity: np.ndarray) -> Trajectory:
    K, N = velocity.shape[0] - 1, velocity.shape[1]
    time = np.arange(K + 1) * 0.1
    leader = np.column_stack((time, np.ones(K + 1), np.zeros(K + 1)))
    position = np.cumsum(velocity, axis=0) * 0.1
    zeros = np.zeros((K, N))
    return Trajectory(PlatoonParams.create(N), 0.1, time, leader, position, velocity, zeros, zeros, zeros)


@budget(50)
@given(st.integers(2 * figures.RESPONSE_BINS + 1, 9000), st.integers(1, 4), st.integers(0, 2**32 - 1))
def test_a_long_curve_keeps_the_extremes_of_every_time_bin_in_their_order(samples: int, N: int, seed: int) -> None:
    velocity = np.random.default_rng(seed).normal(size=(samples, N))
    series = figures.ResponseSeries.of(trajectory_of(velocity))
    assert series.momentum.shape == (2 * figures.RESPONSE_BINS, N) and series.time.shape == (2 * figures.RESPONSE_BINS,)
    edges = np.linspace(0, samples, figures.RESPONSE_BINS + 1).astype(int)
    for b, (a, z) in enumerate(itertools.pairwise(edges)):
        pair = series.momentum[2 * b : 2 * b + 2]
        assert np.array_equal(np.sort(pair, axis=0), np.stack((velocity[a:z].min(axis=0), velocity[a:z].max(axis=0))))
        first_low = velocity[a:z].argmin(axis=0) < velocity[a:z].argmax(axis=0)
        assert np.array_equal(pair[0] <= pair[1], first_low | (pair[0] == pair[1]))


def test_a_short_curve_is_drawn_whole() -> None:
    velocity = np.random.default_rng(1).normal(size=(50, 3))
    series = figures.ResponseSeries.of(trajectory_of(velocity))
    assert np.array_equal(series.momentum, velocity) and series.time.shape == (50,)


def test_the_worker_keeps_the_curves_and_the_figure_from_them_is_the_figure_from_the_bag(tmp_path: Path) -> None:
    config = config_of("--N", "6", "--hp", "0.5", "--leader", "step:speed=1", "--dt", "0.05", "--duration", "150")
    reference_run(config, tmp_path / "run")
    runs.keep_metrics(tmp_path / "run")
    kept = runs.response_of(tmp_path / "run")
    assert kept is not None and (tmp_path / "run" / runs.METRICS).exists()
    assert runs.cached_metrics(tmp_path / "run", tmp_path / "run" / runs.METRICS, 0.01) is not None, "the curves do not stale it"
    kept_png = runs.time_response_of_runs({"run": tmp_path / "run"}, tmp_path / "kept.png").read_bytes()
    (tmp_path / "run" / runs.RESPONSE).unlink()
    assert runs.time_response_of_runs({"run": tmp_path / "run"}, tmp_path / "bag.png").read_bytes() == kept_png


def test_a_run_whose_leader_does_not_step_keeps_no_curves_and_is_not_analysed_again(tmp_path: Path) -> None:
    config = config_of("--N", "3", "--hp", "0.5", "--leader", "sine:speed=1", "--duration", "2")
    reference_run(config, tmp_path / "run")
    runs.keep_metrics(tmp_path / "run")
    kept = (tmp_path / "run" / runs.METRICS).stat().st_mtime_ns
    runs.keep_metrics(tmp_path / "run")  # a resumed sweep: the metrics are current
    assert (tmp_path / "run" / runs.METRICS).stat().st_mtime_ns == kept and not (tmp_path / "run" / runs.RESPONSE).exists()


def test_a_metric_no_run_has_is_drawn_as_an_empty_panel_that_says_so(tmp_path: Path) -> None:
    """Another law's runs have no energy (None), and a log axis with no value > 0 cannot be drawn: the figure says so."""
    groups = {"acc": [{"N": 5, "h_max": None}, {"N": 10, "h_max": 0.0}], "linear": [{"N": 5, "h_max": None}]}
    path = figures.metric_vs_n(groups, "h_max", "H_max [J]", tmp_path / "h_max.png")
    assert path.read_bytes().startswith(b"\x89PNG")
    drawn = figures.metric_vs_n(
        {**groups, "bidirectional": [{"N": 5, "h_max": 2.0}, {"N": 10, "h_max": 3.0}]}, "h_max", "H", tmp_path / "b.png"
    )
    assert drawn.stat().st_size > path.stat().st_size, "a panel with a line holds more than one with a sentence"
