"""Per-run metrics on synthetic states whose answers are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platoon_core.model.params import PlatoonParams
from platoon_core.run.simulate import simulate_sampled
from platoon_core.scenarios import parse_disturbance, parse_leader
from platoon_core.study.analysis import convergence_time, total_error


def test_convergence_time_is_the_first_sample_after_the_last_excursion() -> None:
    time = np.arange(0, 10, 0.001)
    decaying = np.exp(-time)[:, None]
    # exp(-t) <= 0.01 from t = ln 100 on; the answer is the first sample past it
    assert convergence_time(time, decaying, 0.01) == pytest.approx(math.log(100), abs=1e-3)
    assert convergence_time(time, np.hstack((decaying, 2 * decaying)), 0.01) == pytest.approx(math.log(200), abs=1e-3)


def test_convergence_time_is_infinite_when_the_run_ends_above_the_threshold_and_zero_when_never_above() -> None:
    time = np.linspace(0, 1, 11)
    assert convergence_time(time, np.ones((11, 2)), 0.01) == math.inf
    assert convergence_time(time, np.zeros((11, 2)), 0.01) == 0.0


def test_total_error_integrates_squared_spacing_and_velocity_errors() -> None:
    time = np.linspace(0, 5, 50_001)
    spacing = np.exp(-time)[:, None] * np.array([1.0, 2.0])
    velocity = np.exp(-2 * time)[:, None] * np.array([1.0, 0.0])
    # sum_i int a_i^2 e^{-2t} + int e^{-4t} = (1 + 4)(1 - e^{-10})/2 + (1 - e^{-20})/4
    expected = 5 * (1 - math.exp(-10)) / 2 + (1 - math.exp(-20)) / 4
    assert total_error(time, spacing, velocity) == pytest.approx(expected, rel=1e-8)


def test_a_run_stopped_early_is_measured_up_to_its_last_complete_step() -> None:
    p = PlatoonParams.create(4, hp=0.5)
    steps = 100
    trajectory = simulate_sampled(p, parse_leader("step"), parse_disturbance("none", p, 0.1, steps), 0.1, steps)
    # what a bag of a run interrupted after step 60 reads back as: NaN where nothing was recorded
    trajectory.position[61:, 2] = np.nan
    trajectory.velocity[61:, 2] = np.nan
    prefix = trajectory.complete_prefix()
    assert prefix.num_steps == 60
    assert np.isfinite(prefix.position).all() and np.isfinite(prefix.velocity).all()
    assert prefix.force.shape == (60, 4) and prefix.leader.shape == (61, 3)
