"""Vehicle models as plug-ins: each step exact for an input held over dt, as its matrix exponential gives it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.linalg import expm

from platoon_core.common.errors import ParameterError
from platoon_core.model.control import hold_step
from platoon_core.model.dynamics import DYNAMICS, DoubleIntegrator, Lag, VehicleStates, parse_dynamics
from platoon_core.model.params import PlatoonParams
from tests.fuzzing import budget


def test_the_registry_holds_the_double_integrator_and_the_lag() -> None:
    assert set(DYNAMICS) == {"double-integrator", "lag"}
    assert str(parse_dynamics("lag").spec) == "lag:tau=0.5" and parse_dynamics("lag:tau=0.3") == Lag(tau=0.3)


@pytest.mark.parametrize(
    ("text", "said"),
    [
        ("lag:tau=0", "lag: tau must be > 0 s"),
        ("engine", "unknown vehicle model 'engine'"),
        ("lag:tau=[0.4,-1]", "lag: tau must be > 0 s"),
        ("lag:tau=[0.4,]", "option tau must be a list of numbers such as [0.4,0.5]"),
        ("lag:tau=[0.4,0.5", "unbalanced brackets"),
        ("lag:tau=[[0.4]]", "unbalanced brackets"),
        ("double-integrator:tau=[1]", "unknown option"),
        ("double-integrator:accel_min=0", "accel_min must be < 0 m/s²"),
        ("lag:accel_max=[3,-1]", "accel_max must be > 0 m/s²"),
        ("lag:accel_max=inf", "option accel_max must be finite"),
    ],
)
def test_a_bad_model_is_refused_naming_the_flag(text: str, said: str) -> None:
    with pytest.raises(ParameterError) as refused:
        parse_dynamics(text)
    assert refused.value.name == "dynamics" and said in refused.value.reason


def test_the_double_integrator_steps_as_the_paper_s_vehicles_always_did() -> None:
    params = PlatoonParams.create(3, m=[1.0, 2.0, 0.5])
    state, force = VehicleStates(np.array([0.0, -1.0, -2.0]), np.array([1.0, 0.5, 2.0]), np.zeros(3)), np.array([0.3, -1.0, 2.0])
    stepped = DoubleIntegrator().step(params, state, force, 0.05)
    x, v = hold_step(state.position, state.velocity, force / params.m, 0.05)
    assert np.array_equal(stepped.position, x) and np.array_equal(stepped.velocity, v)


@budget(200)
@given(
    st.floats(0.01, 10), st.floats(1e-3, 2), st.floats(-10, 10), st.floats(-5, 5), st.floats(-3, 3), st.floats(-20, 20), st.floats(0.5, 3)
)
def test_a_lag_step_is_the_matrix_exponential_of_the_three_state_model(
    tau: float, dt: float, x: float, v: float, a: float, force: float, m: float
) -> None:
    """Van Loan's form: the state and the held input w = force / m together, exp of [[A, B], [0, 0]] dt."""
    generator = np.zeros((4, 4))
    generator[0, 1] = generator[1, 2] = 1.0
    generator[2, 2], generator[2, 3] = -1.0 / tau, 1.0 / tau
    expected = expm(generator * dt) @ np.array([x, v, a, force / m])
    params = PlatoonParams.create(1, m=m)
    state = VehicleStates(np.array([x]), np.array([v]), np.array([a]))
    stepped = Lag(tau=tau).step(params, state, np.array([force]), dt)
    scale = 1 + np.abs(expected[:3])
    assert np.all(np.abs(np.array([stepped.position[0], stepped.velocity[0], stepped.acceleration[0]]) - expected[:3]) <= 1e-9 * scale)


def test_a_lag_s_right_hand_side_is_what_its_step_integrates() -> None:
    params, model = PlatoonParams.create(2, m=[1.0, 2.0]), Lag(tau=0.4)
    state, force = VehicleStates(np.array([0.0, -3.0]), np.array([1.0, 2.0]), np.array([0.2, -0.1])), np.array([1.0, -0.5])
    dt = 1e-6
    stepped, slope = model.step(params, state, force, dt), model.rhs(params, state, force)
    for now, then, derivative in zip(state, stepped, slope, strict=True):
        assert np.allclose((then - now) / dt, derivative, rtol=1e-5, atol=1e-6)


def test_a_lag_takes_one_tau_a_vehicle_printed_as_a_list_and_parsed_back() -> None:
    model = parse_dynamics("lag:tau=[0.4, 0.5,0.75]")
    assert model == Lag(tau=(0.4, 0.5, 0.75)) and str(model.spec) == "lag:tau=[0.4,0.5,0.75]"
    assert parse_dynamics(str(model.spec)) == model
    assert [model.of_vehicle(i) for i in (1, 3)] == [Lag(tau=0.4), Lag(tau=0.75)] and Lag(tau=0.3).of_vehicle(2) == Lag(tau=0.3)
    model.check(3)
    with pytest.raises(ParameterError) as refused:
        model.check(4)
    assert refused.value.name == "dynamics" and "a list of N = 4 values, got 3" in refused.value.reason


@budget(100)
@given(st.lists(st.floats(0.01, 5), min_size=1, max_size=8), st.floats(1e-3, 0.5), st.integers(0, 2**32 - 1))
def test_each_vehicle_s_own_lag_steps_as_the_string_s_step_does_for_it(taus: list[float], dt: float, seed: int) -> None:
    """Bit for bit: vehicle i's node runs of_vehicle(i), the reference engine the whole list."""
    N, rng = len(taus), np.random.default_rng(seed)
    params = PlatoonParams.create(N, m=rng.uniform(0.5, 2, N))
    state, force = VehicleStates(*(rng.normal(size=N) for _ in range(3))), rng.normal(size=N)
    model = Lag(tau=tuple(taus))
    stepped = model.step(params, state, force, dt)
    for i in range(N):
        one = model.of_vehicle(i + 1).vehicle_form(float(params.m[i]), dt)(*(float(s[i]) for s in state), float(force[i]))
        assert one == (stepped.position[i], stepped.velocity[i], stepped.acceleration[i])


def test_every_model_takes_actuator_limits_spelt_after_its_own_options_and_only_when_it_has_them() -> None:
    assert str(parse_dynamics("lag").spec) == "lag:tau=0.5" and str(parse_dynamics("double-integrator").spec) == "double-integrator"
    limited = parse_dynamics("lag:accel_max=2,tau=[0.4,0.5],accel_min=[-8,-6]")
    assert str(limited.spec) == "lag:tau=[0.4,0.5],accel_min=[-8,-6],accel_max=2" and parse_dynamics(str(limited.spec)) == limited
    assert limited.limited and not parse_dynamics("lag").limited
    assert limited.of_vehicle(2) == Lag(tau=0.5, accel_min=-6.0, accel_max=2.0)
    with pytest.raises(ParameterError, match="accel_min must be one value or a list of N = 3 values, got 2"):
        limited.check(3)


@budget(100)
@given(
    st.lists(st.floats(-1e4, 1e4), min_size=4, max_size=4),
    st.lists(st.floats(0.2, 5), min_size=4, max_size=4),
    st.lists(st.floats(-10, -0.1), min_size=4, max_size=4),
    st.floats(0.1, 10),
    st.sampled_from(sorted(DYNAMICS)),
)
def test_a_vehicle_applies_its_law_s_force_clipped_to_its_limits_as_the_string_does(
    forces: list[float], masses: list[float], lows: list[float], high: float, kind: str
) -> None:
    """The string's clip and each vehicle's own agree to the last bit, and a force within the limits passes unchanged."""
    model = parse_dynamics(f"{kind}:accel_min=[{','.join(map(repr, lows))}],accel_max={high!r}")
    params = PlatoonParams.create(4, m=masses)
    applied = model.clip(params, np.array(forces))
    for i in range(1, 5):
        clip = model.of_vehicle(i).vehicle_clip(masses[i - 1])
        assert clip is not None and clip(forces[i - 1]) == applied[i - 1]
    low, top = params.m * np.array(lows), params.m * high
    assert np.all(applied >= low) and np.all(applied <= top)
    inside = (np.array(forces) >= low) & (np.array(forces) <= top)
    assert np.array_equal(applied[inside], np.array(forces)[inside])
    assert parse_dynamics(kind).vehicle_clip(1.0) is None and parse_dynamics(kind).clip(params, applied) is applied
