"""Exact step-response metrics against the reference simulators' runs, the closed form, and the dt -> 0 limit."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from platoon_core.model.params import PlatoonParams
from platoon_core.run.simulate import Model, simulate_continuous, simulate_sampled
from platoon_core.scenarios import parse_disturbance, parse_leader
from platoon_core.study.analysis import convergence_time, total_error
from platoon_core.study.exact import StepMetrics, UnstableError, step_metrics
from platoon_core.study.metrics import summary

#: The paper's three set-ups (SPSV, SPAV, APAV), with gains that are not all 1 to be sure nothing assumes it.
CASES = {"SPSV": {"hp": 0.0, "hd": 0.0}, "SPAV": {"hp": 0.5, "hd": 0.0}, "APAV": {"hp": 0.5, "hd": 0.2}}
#: What a run's samples show, and the exact propagation must equal.
FIELDS = ("max_spacing_error", "max_speed_error", "max_position_error", "max_control_effort", "convergence_time", "h_max")


def run_metrics(params: PlatoonParams, model: Model, dt: float, steps: int, speed: float) -> StepMetrics:
    """The same metrics, from a reference run of ``steps`` steps (what analysis.py reads from its bag)."""
    simulate = simulate_sampled if model == Model.SAMPLED else simulate_continuous
    run = simulate(params, parse_leader(f"step:speed={speed}"), parse_disturbance("none", params, dt, steps), dt, steps)
    spacing, velocity = run.spacing_errors_at_states(), run.velocity_errors()
    force = np.vstack((run.force, [np.nan] * params.N))  # the force at the last state is not part of the run
    return StepMetrics(
        max_spacing_error=float(np.max(spacing)),
        max_speed_error=float(np.max(np.abs(velocity))),
        max_position_error=float(np.max(np.abs(run.position_errors()))),
        max_control_effort=float(np.nanmax(np.abs(force))),
        convergence_time=convergence_time(run.time, np.hstack((spacing, velocity))),
        total_error=total_error(run.time, spacing, velocity),
        h_max=summary(run)["h_max"],
        steps=steps,
    )


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_sampled_data_step_equals_the_reference_run_that_the_network_matches(case: str) -> None:
    params = PlatoonParams.create(
        5, r=[1.0, 1.2, 0.9, 1.1, 1.0], m=[1.0, 2.0, 1.5, 1.0, 0.8], spacing=[5.0, 6.0, 4.0, 8.0, 7.0], warn=False, **CASES[case]
    )
    exact = step_metrics(params, Model.SAMPLED, 0.1, speed=2.0)
    run = run_metrics(params, Model.SAMPLED, 0.1, exact.steps + 100, speed=2.0)  # past the proof: nothing left to see
    for field in FIELDS:
        assert getattr(exact, field) == pytest.approx(getattr(run, field), rel=1e-9), field
    assert exact.total_error == pytest.approx(run.total_error, rel=1e-6)  # the run's trapezoid stops; the sum does not


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_continuous_step_equals_the_integrated_run_to_a_thousandth(case: str) -> None:
    params = PlatoonParams.create(6, warn=False, **CASES[case])
    exact = step_metrics(params, Model.CONTINUOUS, 0.1)
    run = run_metrics(params, Model.CONTINUOUS, 0.1, exact.steps + 100, speed=1.0)
    for field in FIELDS:
        assert getattr(exact, field) == pytest.approx(getattr(run, field), rel=1e-6), field
    # the integral itself against the run's trapezoid of it: equal to the trapezoid's error, O(dt^2)
    assert exact.total_error == pytest.approx(run.total_error, rel=1e-3)


@pytest.mark.parametrize("N", [1, 2, 7, 30])
def test_the_symmetric_platoon_s_total_error_is_its_closed_form(N: int) -> None:
    """SPSV with unit gains: sum_i int (Delta_i^2 + (v_i - v0)^2) dt = 1' (B B')^-1 1 = N (N + 1) (2N + 1) / 6."""
    exact = step_metrics(PlatoonParams.create(N), Model.CONTINUOUS, 0.1)
    assert exact.total_error == pytest.approx(N * (N + 1) * (2 * N + 1) / 6, rel=1e-9)


def test_the_sampled_data_platoon_tends_to_the_continuous_one_at_first_order_in_dt() -> None:
    params = PlatoonParams.create(10, hp=0.5, hd=0.2, warn=False)
    continuous = step_metrics(params, Model.CONTINUOUS, 0.01).total_error
    gaps = [step_metrics(params, Model.SAMPLED, dt).total_error - continuous for dt in (0.2, 0.1, 0.05, 0.025)]
    ratios = [a / b for a, b in itertools.pairwise(gaps)]
    assert all(gap > 0 for gap in gaps) and all(1.9 < ratio < 2.2 for ratio in ratios), ratios  # halving dt halves it


def test_an_unstable_string_is_refused_and_a_zero_step_has_nothing_to_measure() -> None:
    with pytest.raises(UnstableError, match="unstable"):
        step_metrics(PlatoonParams.create(20, hp=0.0, hd=0.5, warn=False), Model.CONTINUOUS, 0.1)
    still = step_metrics(PlatoonParams.create(3), Model.SAMPLED, 0.1, speed=0.0)
    assert still.convergence_time == 0.0 and still.total_error == 0.0 and still.h_max == 0.0
    assert math.isfinite(still.max_spacing_error)
