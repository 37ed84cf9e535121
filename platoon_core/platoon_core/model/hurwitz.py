"""Stability of a homogeneous string in exact arithmetic: its characteristic polynomial and the Routh test.

Floating-point eigenvalues of the closed loop are not to be trusted for long asymmetric strings: the matrix is
graded like ((1 - h) / (1 + h))^i along the string, and for (hp, hd) = (0.5, 0.5) at N = 150 LAPACK returns a
spectral abscissa of +5.5e-3 for a string that is stable. Here the polynomial det(s^2 M + s Lv + P B^T) is
built exactly (rationals, the three-term recurrence of a tridiagonal determinant) and its Routh array is
computed in decimal arithmetic at two precisions, which must agree on every sign.
"""

from __future__ import annotations

import decimal
import math
from fractions import Fraction
from typing import TypeVar

#: A polynomial in s: its integer coefficients, lowest degree first.
Polynomial = list[int]
Number = TypeVar("Number", int, Fraction)


def multiply(a: list[Number], b: list[Number]) -> list[Number]:
    """The product of two polynomials (lowest degree first), over the integers or the rationals."""
    out = [a[0] - a[0]] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] += x * y
    return out


def subtract(a: list[Number], b: list[Number]) -> list[Number]:
    """a - b, polynomials lowest degree first, the shorter one padded with zeros; not trimmed."""
    size, zero = max(len(a), len(b)), a[0] - a[0]
    return [x - y for x, y in zip(a + [zero] * (size - len(a)), b + [zero] * (size - len(b)), strict=True)]


def exact(value: float) -> Fraction:
    """A parameter as the number it was written as (0.1 is 1/10, not the binary float nearest to it)."""
    return Fraction(repr(float(value)))


def characteristic_polynomial(N: int, hp: float, hd: float, r: float = 1.0, a: float = 1.0, m: float = 1.0) -> Polynomial:
    """det(s^2 M + s Lv + P B^T) for N vehicles with equal gains, times a positive integer: the closed loop's roots.

    Q(s) is tridiagonal: Q_ii = m s^2 + 2 r s + 2 a (the last vehicle: (1 + hp) r s + (1 + hd) a), and
    Q_i,i+1 Q_i+1,i = (r (1 - hp) s + a (1 - hd)) (r (1 + hp) s + a (1 + hd)). Every entry is scaled by D^2 (D the
    parameters' common denominator) so that the recurrence runs on integers: measured 10x faster than rationals.
    """
    values = [exact(x) for x in (hp, hd, r, a, m)]
    D = math.lcm(*(v.denominator for v in values))
    hp_, hd_, r_, a_, m_ = (int(v * D) for v in values)  # each times D
    inner = [2 * a_ * D, 2 * r_ * D, m_ * D]
    last = [(D + hd_) * a_, (D + hp_) * r_, m_ * D]
    coupling = multiply([a_ * (D - hd_), r_ * (D - hp_)], [a_ * (D + hd_), r_ * (D + hp_)])
    previous, current = [1], last if N == 1 else inner
    for i in range(1, N):
        diagonal = last if i == N - 1 else inner
        previous, current = current, subtract(multiply(diagonal, current), multiply(coupling, previous))
    return current


def _routh_signs(coefficients: Polynomial, digits: int) -> list[int] | None:
    """Signs of the Routh array's first column at ``digits`` digits; None if a pivot is zero (not Hurwitz)."""
    context = decimal.Context(prec=digits)
    c = [context.plus(decimal.Decimal(x)) for x in reversed(coefficients)]
    upper, lower = c[0::2], c[1::2]
    lower += [decimal.Decimal(0)] * (len(upper) - len(lower))
    signs = [1 if upper[0] > 0 else -1]
    for _ in range(len(c) - 1):
        if lower[0] == 0:
            return None
        signs.append(1 if lower[0] > 0 else -1)
        pivot = lower[0]
        row = [context.divide(context.subtract(context.multiply(pivot, upper[j + 1]), context.multiply(upper[0], lower[j + 1])), pivot)
               for j in range(len(upper) - 1)]  # fmt: skip
        upper, lower = lower, [*row, decimal.Decimal(0)]
    return signs


def is_hurwitz(coefficients: Polynomial) -> bool:
    """Every root in the open left half-plane: the Routh array's first column has one sign.

    Computed at 30 + (degree) digits and at twice that; if the two disagree on a sign (a pivot lost in
    rounding), the precision doubles again until they agree.
    """
    degree = len(coefficients) - 1
    digits = 30 + degree
    signs = _routh_signs(coefficients, digits)
    while True:
        finer = _routh_signs(coefficients, 2 * digits)
        if finer == signs:
            return signs is not None and all(s == signs[0] for s in signs)
        signs, digits = finer, 2 * digits


def is_stable_string(N: int, hp: float, hd: float, r: float = 1.0, a: float = 1.0, m: float = 1.0) -> bool:
    """The string of N vehicles with equal gains is asymptotically stable (exactly)."""
    return is_hurwitz(characteristic_polynomial(N, hp, hd, r, a, m))
