"""The exact stability test of a homogeneous string: its polynomial is the closed loop's, and it decides
where floating-point eigenvalues cannot."""

from __future__ import annotations

import numpy as np
import pytest

from platoon_core.model import theory
from platoon_core.model.hurwitz import characteristic_polynomial, is_hurwitz, is_stable_string
from platoon_core.model.matrices import closed_loop
from platoon_core.model.params import PlatoonParams


@pytest.mark.parametrize(
    ("N", "hp", "hd", "r", "a", "m"),
    [(1, 0.3, 0.7, 1, 1, 1), (2, 0.5, 0.2, 1, 1, 1), (5, 0.25, 1.3, 2.0, 0.5, 1.5), (8, 0, 0, 1, 1, 1), (6, 0.1, 0.05, 0.7, 3, 2)],
)
def test_the_polynomial_is_the_closed_loop_s(N: int, hp: float, hd: float, r: float, a: float, m: float) -> None:
    coefficients = np.array([float(c) for c in characteristic_polynomial(N, hp, hd, r, a, m)])[::-1]
    reference = np.poly(closed_loop(PlatoonParams.create(N, hp, hd, r, a, m, warn=False))[0].toarray())
    assert np.allclose(coefficients / coefficients[0], reference, rtol=1e-9, atol=1e-9)


def test_short_strings_are_decided_as_their_eigenvalues_say() -> None:
    """Where floating point is reliable (N <= 6, away from the border), both tests agree."""
    for hp in np.linspace(0, 2, 9):
        for hd in np.linspace(0, 4, 9):
            for N in (1, 2, 4, 6):
                params = PlatoonParams.create(N, float(hp), float(hd), warn=False)
                if abs(theory.spectral_abscissa(params)) < 1e-3:
                    continue
                assert is_stable_string(N, float(hp), float(hd)) == theory.is_stable(params), (N, hp, hd)


@pytest.mark.parametrize(("N", "hp", "hd"), [(100, 0.5, 0.95), (100, 1.0, 1.9), (150, 0.5, 0.5)])
def test_long_strings_that_floating_point_calls_unstable_are_stable(N: int, hp: float, hd: float) -> None:
    assert not theory.is_stable(PlatoonParams.create(N, hp, hd, warn=False))  # LAPACK's answer, wrong
    assert is_stable_string(N, hp, hd)


def test_the_critical_length_is_decided_exactly() -> None:
    """Floating point made N_stab(0.5, 0.95) = 58; the string is stable at every length."""
    assert theory.critical_length(0.5, 0.95, n_max=70).n_stab is None
    assert theory.critical_length(0.0, 0.1, n_max=30).n_stab == 17  # just above hd = 2 hp: unstable from N = 18


def test_the_border_of_the_n2_lemma_is_not_asymptotically_stable() -> None:
    """hp = 1: the Lemma's first bound is exactly hd = 5; there two roots sit on the imaginary axis."""
    assert theory.n2_instability_bounds(1.0)[0] == 5.0
    assert not is_stable_string(2, 1.0, 5.0) and is_stable_string(2, 1.0, 4.999) and not is_stable_string(2, 1.0, 5.001)


def test_a_polynomial_with_a_root_in_the_right_half_plane_is_not_hurwitz() -> None:
    assert is_hurwitz([6, 11, 6, 1])  # (s + 1)(s + 2)(s + 3)
    assert not is_hurwitz([-6, 1, 4, 1])  # (s - 1)(s + 2)(s + 3)
    assert not is_hurwitz([1, 0, 1])  # s^2 + 1: on the axis
