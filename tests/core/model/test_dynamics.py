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


@pytest.mark.parametrize(("text", "said"), [("lag:tau=0", "lag: tau must be > 0 s"), ("engine", "unknown vehicle model 'engine'")])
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
