"""Reference simulators and scenarios."""

from __future__ import annotations

import numpy as np
import pytest

from platoon_core.common.errors import ParameterError
from platoon_core.model.params import PlatoonParams
from platoon_core.run.simulate import simulate_continuous, simulate_sampled
from platoon_core.scenarios import parse_disturbance, parse_leader


def test_sampled_data_converges_to_continuous_time_as_dt_shrinks() -> None:
    p = PlatoonParams.create(6, 0.5, r=[2, 2, 1.5, 1, 1, 1], m=[1, 2, 1, 1, 1, 3])
    leader = parse_leader("step:speed=1")
    errors = []
    for dt in (0.1, 0.05, 0.025):
        K = int(round(20 / dt))
        none = parse_disturbance("none", p, dt, K)
        sampled = simulate_sampled(p, leader, none, dt, K)
        continuous = simulate_continuous(p, leader, none, dt, K)
        errors.append(np.max(np.abs(sampled.position - continuous.position)))
    assert errors[0] > errors[1] > errors[2]
    assert errors[1] / errors[2] == pytest.approx(2.0, rel=0.1)  # first order in dt (zero-order hold)


def test_platoon_starts_in_equilibrium_and_follows_a_constant_leader() -> None:
    p = PlatoonParams.create(4, 0.5, spacing=[5, 5, 6, 7])
    dt, K = 0.05, 200
    run = simulate_sampled(p, parse_leader("constant:speed=2"), parse_disturbance("none", p, dt, K), dt, K)
    assert np.abs(run.spacing_errors_at_states()).max() < 1e-9
    assert np.abs(run.velocity - 2.0).max() < 1e-12


@pytest.mark.parametrize(
    "text",
    ["constant:speed=3", "step:speed=1,time=2", "ramp:accel=1,end=3", "sine:amplitude=1", "brake:time=1,decel=2", "emergency:time=1"],
)
def test_leader_positions_integrate_their_velocities(text: str) -> None:
    leader = parse_leader(text)
    t = np.linspace(0, 10, 20001)
    states = np.array([leader.state(x) for x in t])
    integral = np.concatenate(([0.0], np.cumsum((states[1:, 1] + states[:-1, 1]) / 2 * np.diff(t))))
    assert states[:, 0] - states[0, 0] == pytest.approx(integral, abs=1e-3)


@pytest.mark.parametrize(
    "text", ["pulse:vehicle=9", "step:vehicle=0", "warp", "pulse:colour=1", "sine:frequency=x", "worst:tf=0", "pulse:width=-1"]
)
def test_bad_disturbances_name_the_argument(text: str) -> None:
    with pytest.raises(ParameterError, match=r"^disturbance:"):
        parse_disturbance(text, PlatoonParams.create(3), 0.1, 10)


def test_noise_is_seeded_and_scaled_to_its_l2_norm() -> None:
    p = PlatoonParams.create(3)
    a = parse_disturbance("noise:norm=2", p, 0.1, 100, seed=4)
    b = parse_disturbance("noise:norm=2", p, 0.1, 100, seed=4)
    table = np.array([a.forces(k) for k in range(100)])
    assert np.array_equal(table, np.array([b.forces(k) for k in range(100)]))
    assert np.sum(table**2) * 0.1 == pytest.approx(4.0)


def test_unstable_settings_are_reported_as_diverged() -> None:
    p = PlatoonParams.create(20, 0.0, 0.9, warn=False)
    dt, K = 0.05, 20000
    run = simulate_sampled(p, parse_leader("step"), parse_disturbance("none", p, dt, K), dt, K)
    assert run.diverged_at is not None and run.diverged_at[0] < K
