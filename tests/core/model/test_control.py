"""The local law (vehicle node) and the vectorised law (simulator) are one law."""

from __future__ import annotations

import numpy as np
import pytest

from platoon_core.model.control import LocalGains, control_forces, hold_step, local_control_force
from platoon_core.model.laws import NeighbourState
from platoon_core.model.params import PlatoonParams


@pytest.mark.parametrize("seed", range(5))
def test_local_and_vectorised_law_agree_bitwise(seed: int) -> None:
    rng = np.random.default_rng(seed)
    N = int(rng.integers(1, 12))
    p = PlatoonParams.create(
        N,
        rng.uniform(-0.5, 1.5),
        rng.uniform(-0.5, 1.5),
        rng.uniform(0.1, 3, N),
        rng.uniform(0.1, 3, N),
        rng.uniform(0.5, 2, N),
        rng.uniform(0, 5, N),
        warn=False,
    )
    x0, v0 = rng.normal(), rng.normal()
    x, v = rng.normal(size=N) * 3, rng.normal(size=N)
    forces, errors = control_forces(p, x0, v0, x, v)
    full_x, full_v = np.concatenate(([x0], x)), np.concatenate(([v0], v))
    for i in range(1, N + 1):
        last = i == N
        follower = [] if last else [NeighbourState(0, x[i], v[i], 0.0, 0.0)]
        neighbours = [NeighbourState(0, full_x[i - 1], full_v[i - 1], 0.0, 0.0), *follower]
        force, error = local_control_force(LocalGains.of_vehicle(p, i), x[i - 1], v[i - 1], 0.0, neighbours)
        assert force == forces[i - 1]
        assert error == errors[i - 1]


def test_law_matches_the_formula_by_hand() -> None:
    p = PlatoonParams.create(2, hp=0.5, hd=0.2, r=[2.0, 1.0], a=[3.0, 4.0], spacing=[1.0, 2.0], warn=False)
    x, v = np.array([-1.5, -3.0]), np.array([0.5, 0.25])
    forces, errors = control_forces(p, 0.0, 1.0, x, v)
    d1, d2 = 0.0 - (-1.5) - 1.0, -1.5 - (-3.0) - 2.0
    f1 = 1.5 * 2 * (1.0 - 0.5) - 0.5 * 1 * (0.5 - 0.25) + 1.2 * 3 * d1 - 0.8 * 4 * d2
    f2 = 1.5 * 1 * (0.5 - 0.25) + 1.2 * 4 * d2  # no follower: its terms vanish
    assert errors == pytest.approx([d1, d2])
    assert forces == pytest.approx([f1, f2])


def test_hold_step_is_exact_for_constant_acceleration() -> None:
    x, v = hold_step(1.0, 2.0, 3.0, 0.5)
    assert (x, v) == (1.0 + 2.0 * 0.5 + 0.5 * 3.0 * 0.25, 2.0 + 1.5)
