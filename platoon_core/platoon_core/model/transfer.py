"""A transfer from predecessor to vehicle, Gamma(s), and one vehicle's from its input to its position: the
polynomials both the laws (one that gives its own Gamma) and the string-stability tools build on."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Polynomial

from platoon_core.model.dynamics import Dynamics
from platoon_core.model.params import FloatArray


@dataclass(frozen=True)
class Transfer:
    """Gamma(s) = (sensed(s) + communicated(s) e^(-delay s)) / denominator(s), polynomials in s."""

    sensed: Polynomial
    communicated: Polynomial
    denominator: Polynomial
    delay: float = 0.0

    def __call__(self, omega: FloatArray) -> FloatArray:
        s = 1j * np.asarray(omega, dtype=float)
        return np.asarray((self.sensed(s) + self.communicated(s) * np.exp(-self.delay * s)) / self.denominator(s))

    @property
    def rational(self) -> bool:
        return self.delay == 0 or not np.any(self.communicated.coef)


def vehicle_transfer(dynamics: Dynamics) -> tuple[Polynomial, Polynomial]:
    """G(s) = X(s) / W(s) of one vehicle as (numerator, denominator), from its linear model (A, B, C = e_1).

    For one input and one output, C (sI - A)^-1 B = (det(sI - A + B C) - det(sI - A)) / det(sI - A); numpy's
    characteristic polynomials give both, where scipy.signal would cost every vehicle process 0.25 s to import
    (python -X importtime -c "import platoon_nodes.vehicle")."""
    a, b = dynamics.linear_model()
    c = np.zeros(len(dynamics.states))
    c[0] = 1.0
    denominator = np.poly(a)
    numerator = np.poly(a - np.outer(b, c)) - denominator
    return Polynomial(np.trim_zeros(numerator, "f")[::-1]), Polynomial(denominator[::-1])
