"""The scenario registry: one class per kind, typed options, the canonical spelling, heavy tables on demand."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.common.errors import ParameterError
from platoon_core.model.params import PlatoonParams
from platoon_core.scenarios import DISTURBANCE_KINDS, DISTURBANCES, LEADER_KINDS, LEADERS, parse_disturbance, parse_leader
from platoon_core.scenarios.disturbances import GramianWorst, Tabulated
from platoon_core.scenarios.recorded import RecordedDisturbance, RecordedLeader
from tests.fuzzing import budget

PARAMS = PlatoonParams.create(4, hp=0.5)


def test_every_kind_is_a_class_whose_fields_are_its_options() -> None:
    for registry, table in ((LEADERS, LEADER_KINDS), (DISTURBANCES, DISTURBANCE_KINDS)):
        assert set(registry) == set(table)
        for kind, cls in registry.items():
            assert cls.kind == kind and list(cls.defaults()) == list(table[kind])
    assert DISTURBANCES["pulse"].defaults() == {"vehicle": 1, "force": 1.0, "start": 0.0, "width": 1.0}
    assert "params" not in DISTURBANCES["noise"].defaults()  # the run's context is not an option


@pytest.mark.parametrize("kind", sorted(LEADER_KINDS))
def test_a_leader_prints_as_it_parses(kind: str) -> None:
    profile = parse_leader(kind)
    again = parse_leader(str(profile.spec))
    assert again == profile and str(again.spec) == str(profile.spec)
    assert str(profile.spec).startswith(f"{kind}:") and all(math.isfinite(v) for v in profile.state(1.5))


@pytest.mark.parametrize("kind", sorted(DISTURBANCE_KINDS))
def test_a_disturbance_prints_as_it_parses_and_gives_N_forces(kind: str) -> None:
    profile = parse_disturbance(kind, PARAMS, 0.1, 20, seed=3)
    again = parse_disturbance(str(profile.spec), PARAMS, 0.1, 20, seed=3)
    assert str(again.spec) == str(profile.spec) and type(again) is type(profile)
    forces = np.array([profile.forces(k, lambda: np.ones(PARAMS.N)) for k in range(20)])
    assert forces.shape == (20, PARAMS.N) and np.isfinite(forces).all()
    assert np.array_equal(forces, [again.forces(k, lambda: np.ones(PARAMS.N)) for k in range(20)])


@given(vehicle=st.integers(0, 4), value=st.floats(-5, 5, allow_nan=False))
@budget(100)
def test_the_vehicle_option_is_an_index_and_the_force_lands_on_it(vehicle: int, value: float) -> None:
    profile = parse_disturbance(f"sine:vehicle={vehicle}.0,amplitude={value},frequency=0.25", PARAMS, 0.1, 10)
    assert profile.vehicle == vehicle and isinstance(profile.vehicle, int)
    d = profile.forces(1)
    expected = value * math.sin(2 * math.pi * 0.25 * 0.1)
    on = slice(None) if vehicle == 0 else vehicle - 1
    assert np.allclose(d[on], expected) and (vehicle == 0 or np.count_nonzero(d) <= 1)
    assert f"vehicle={vehicle}," in str(profile.spec)  # printed as the integer it is


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("pulse:vehicle=1.5", "vehicle must be an integer in 1..4"),
        ("pulse:vehicle=0", "vehicle must be an integer in 1..4, got 0"),
        ("noise:vehicle=5", "vehicle must be an integer in 1..4 or 0 for all"),
        ("pulse:width=0", "width must be > 0"),
        ("worst:tf=0", "tf must be > 0"),
        ("worst:seeded=0.5", "seeded must be 0 .* or 1"),
        ("gramian-worst:tf=-1", "tf must be >= 0"),
        ("gramian-worst:tf=1e9", "too large"),
    ],
)
def test_a_bad_option_is_refused_by_its_class_naming_the_kind(text: str, message: str) -> None:
    with pytest.raises(ParameterError, match=f"^disturbance: {text.partition(':')[0]}: .*{message}"):
        parse_disturbance(text, PARAMS, 0.1, 20)


def test_the_worst_case_starts_from_rest_along_1_over_sqrt_n_or_a_direction_drawn_from_the_seed() -> None:
    at_rest = np.zeros(PARAMS.N)
    uniform = parse_disturbance("worst:tf=2", PARAMS, 0.1, 20, seed=3).forces(0, lambda: at_rest)
    assert np.allclose(uniform, 1 / np.sqrt(PARAMS.N) / np.sqrt(2))
    drawn = {seed: parse_disturbance("worst:tf=2,seeded=1", PARAMS, 0.1, 20, seed=seed).forces(0, lambda: at_rest) for seed in (1, 2)}
    for d in drawn.values():
        assert np.linalg.norm(d) == pytest.approx(1 / np.sqrt(2))  # unit energy over tf, as the uniform start
    assert not np.allclose(drawn[1], drawn[2]) and not np.allclose(drawn[1], uniform)
    again = parse_disturbance("worst:tf=2,seeded=1", PARAMS, 0.1, 20, seed=1).forces(0, lambda: at_rest)
    assert np.array_equal(again, drawn[1])  # the seed decides it: a network run and its reference agree
    moving = np.arange(1.0, PARAMS.N + 1)
    assert np.allclose(parse_disturbance("worst:tf=2,seeded=1", PARAMS, 0.1, 20, seed=1).forces(1, lambda: moving), uniform_along(moving))


def uniform_along(momentum: np.ndarray) -> np.ndarray:
    """The worst case's force once the platoon moves: along the momentum (m = 1), unit energy over tf = 2 s."""
    return momentum / np.linalg.norm(momentum) / np.sqrt(2)


def test_the_gramian_worst_case_is_computed_on_demand_and_once() -> None:
    profile = parse_disturbance("gramian-worst:tf=2", PARAMS, 0.1, 20)
    assert isinstance(profile, GramianWorst) and "table" not in profile.__dict__  # parsing (reading a bag) is cheap
    profile.prepare()
    table = profile.__dict__["table"]
    assert table.shape == (20, PARAMS.N) and np.isclose(np.sum(table**2) * 0.1, 1.0)
    assert profile.forces(3) is not table[3] and np.array_equal(profile.forces(3), table[3])
    assert profile.__dict__["table"] is table


def test_recorded_kinds_read_nothing_until_used() -> None:
    leader = parse_leader("bag:/nonexistent/run")
    disturbance = parse_disturbance("bag:/nonexistent/run", PARAMS, 0.1, 20)
    assert isinstance(leader, RecordedLeader) and isinstance(disturbance, RecordedDisturbance) and isinstance(disturbance, Tabulated)
    assert str(leader.spec) == "bag:/nonexistent/run" == str(disturbance.spec)
    assert dataclasses.is_dataclass(leader)
