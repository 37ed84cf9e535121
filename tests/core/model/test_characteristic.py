"""The exact characteristic polynomial of any time-invariant law's string, and N_stab from it."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.polynomial import Polynomial

from platoon_core.model import characteristic, hurwitz, string_model, theory
from platoon_core.model.combination import combine
from platoon_core.model.dynamics import parse_dynamics
from platoon_core.model.params import PlatoonParams
from platoon_core.model.transfer import vehicle_transfer
from tests.fuzzing import budget


@pytest.mark.parametrize("dynamics", ["double-integrator", "lag:tau=0.5", "lag:tau=0.3"])
def test_a_vehicle_s_polynomials_are_its_transfer_exactly(dynamics: str) -> None:
    num, den = characteristic.model_polynomials(parse_dynamics(dynamics))
    float_num, float_den = vehicle_transfer(parse_dynamics(dynamics))
    assert den[-1] == 1 and all(isinstance(c, Fraction) for c in (*num, *den))
    s = np.array([0.3j, 1.0, 2.0 + 1.0j])  # numpy's are from eigenvalues: a zero coefficient may come out as 1e-15
    assert np.allclose(Polynomial([float(c) for c in num])(s), float_num(s)) and np.allclose(
        Polynomial([float(c) for c in den])(s), float_den(s)
    )


@budget(40)
@given(st.integers(1, 14), st.sampled_from([0.0, 0.1, 0.2, 0.5, 0.9]), st.sampled_from([0.0, 0.3, 0.5, 0.9, 1.2]))
def test_the_paper_s_law_through_any_law_s_polynomial_is_the_paper_s_exact_test(N: int, hp: float, hd: float) -> None:
    c = combine("bidirectional", "double-integrator", "bd", N)
    exact = characteristic.is_stable(PlatoonParams.create(N, hp, hd, warn=False), *c)
    assert exact == hurwitz.is_stable_string(N, hp, hd)


def test_the_paper_s_critical_lengths_come_out_the_same_either_way() -> None:
    c = combine("bidirectional", "double-integrator", "bd", 1)
    for hp, hd in ((0.2, 0.5), (0.3, 0.9), (0.5, 0.5)):
        assert characteristic.critical_length(*c, 20, hp, hd) == theory.critical_length(hp, hd, 20)


@pytest.mark.parametrize("topology", ["bd", "bdl", "pf", "tpf"])
def test_linear_feedback_on_a_lag_is_stable_at_every_length_exactly_when_kv_exceeds_tau_kp(topology: str) -> None:
    """Each mode of the string (an eigenvalue lambda > 0 of its coupling) is tau s^3 + s^2 + kv lambda s + kp lambda:
    Hurwitz exactly when kv > tau kp, whatever lambda, and so whatever N."""
    for kv, stable in ((0.6, True), (0.4, False)):
        scan = characteristic.critical_length(*combine(f"linear:kp=1,kv={kv}", "lag:tau=0.5", topology, 1), 10)
        assert scan.n_stab == (None if stable else 0), (kv, scan)


@budget(40)
@given(
    st.integers(2, 7).flatmap(
        lambda N: st.tuples(*(st.lists(st.integers(0, N).filter(lambda j, i=i: j != i), max_size=3, unique=True) for i in range(1, N + 1)))
    ),
    st.sampled_from([0.2, 0.5, 1.5]),
    st.sampled_from(["double-integrator", "lag:tau=0.3"]),
)
def test_any_graph_s_exact_verdict_is_the_sign_of_its_eigenvalues(extra: tuple[list[int], ...], kv: float, dynamics: str) -> None:
    """Over any graph (groups of vehicles that read each other in any pattern: fraction-free elimination) the exact
    polynomial is the closed loop's, and its verdict and the floating-point margin agree wherever the margin is
    clear of zero."""
    rows = [[i - 1, *(j for j in more if j != i - 1)] for i, more in enumerate(extra, start=1)]
    topology = "graph:" + ",".join(f"{i}=[{','.join(map(str, row))}]" for i, row in enumerate(rows, start=1))
    N = len(rows)
    c = combine(f"linear:kp=1,kv={kv}", dynamics, topology, N)
    params = PlatoonParams.create(N)
    polynomial = np.array(characteristic.characteristic_polynomial(params, *c)[::-1], dtype=float)
    assert np.allclose(
        polynomial / polynomial[0],
        np.poly(string_model.closed_loop(params, *c).toarray()),
        rtol=1e-6,
        atol=1e-6 * np.abs(polynomial).max() / abs(polynomial[0]),
    )
    margin = string_model.stability_margin(params, *c)
    if abs(margin) > 1e-6:
        assert characteristic.is_stable(params, *c) == (margin > 0)
