"""The characteristic polynomial of any time-invariant law's string, in exact arithmetic, and N_stab from it.

In the Laplace domain each vehicle's model turns its input per unit mass into its position, den_i(s) X_i =
num_i(s) W_i, and a time-invariant law's input is a polynomial in s on each position it reads (its speed s X, its
acceleration s^2 X): W_i = own_i(s) X_i + sum_j k_ij(s) X_j, the leader's terms being the loop's input. The loop's
roots are those of det P(s), P_ii = den_i - num_i own_i and P_ij = -num_i k_ij: the same as the eigenvalues of
:func:`platoon_core.model.string_model.closed_loop`, whose state is each model's minimal one.

Every coefficient is taken as the number its float prints as (:func:`platoon_core.model.hurwitz.exact`: 0.1 is
1/10), each row of P scaled to integers (a positive factor of the determinant), and the determinant computed over
each group of vehicles that read each other (the strongly connected components of who reads whom) exactly: by the
three-term recurrence where the group reads only next neighbours (bd, bdl, the paper's law), by fraction-free
(Bareiss) elimination otherwise. The Routh test then decides (:func:`platoon_core.model.hurwitz.is_hurwitz`).
Floating-point eigenvalues are not trusted here for the reason hurwitz.py gives.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import TypeVar

import numpy as np

from platoon_core.model.control import LocalGains, places
from platoon_core.model.dynamics import Dynamics
from platoon_core.model.hurwitz import Polynomial, exact, is_hurwitz, multiply, subtract
from platoon_core.model.laws import Law
from platoon_core.model.params import PlatoonParams
from platoon_core.model.string_model import check_reads, feedback, reading_groups
from platoon_core.model.theory import StabilityScan
from platoon_core.model.topologies import Topology

#: A polynomial in s with rational coefficients, lowest degree first.
Rational = list[Fraction]
Coefficient = TypeVar("Coefficient", int, Fraction)


def model_polynomials(dynamics: Dynamics) -> tuple[Rational, Rational]:
    """(num, den) of X = num / den W for one vehicle, exactly: den = det(sI - A), num = det(sI - A + B C) - den
    (C the position), by the Faddeev-LeVerrier recurrence on the model's matrices."""
    a, b = dynamics.linear_model()
    matrix = [[exact(x) for x in row] for row in a]
    n = len(matrix)
    closed = [[matrix[i][j] - (exact(b[i]) if j == 0 else 0) for j in range(n)] for i in range(n)]
    den, both = _characteristic(matrix), _characteristic(closed)
    return _trim([y - x for x, y in zip(den, both, strict=True)]), den


def _characteristic(a: list[list[Fraction]]) -> Rational:
    """det(sI - a), lowest degree first (Faddeev-LeVerrier: exact in rationals)."""
    n = len(a)
    coefficients = [Fraction(0)] * n + [Fraction(1)]
    m = [[Fraction(0)] * n for _ in range(n)]
    for k in range(1, n + 1):
        m = [[sum((a[i][t] * m[t][j] for t in range(n)), Fraction(0)) + (coefficients[n - k + 1] if i == j else 0) for j in range(n)]
             for i in range(n)]  # fmt: skip
        am = [[sum((a[i][t] * m[t][j] for t in range(n)), Fraction(0)) for j in range(n)] for i in range(n)]
        coefficients[n - k] = -sum((am[i][i] for i in range(n)), Fraction(0)) / k
    return coefficients


def _trim(p: list[Coefficient]) -> list[Coefficient]:
    """p without its zero coefficients of the highest degrees (a zero polynomial keeps one)."""
    while len(p) > 1 and p[-1] == 0:
        p = p[:-1]
    return p


def _difference(a: Rational, b: Rational) -> Rational:
    return _trim(subtract(a, b))


def _exact_quotient(a: Polynomial, b: Polynomial) -> Polynomial:
    """a / b in Z[s], where b divides a (Bareiss's divisions are exact)."""
    a, quotient = list(a), [0] * max(len(a) - len(b) + 1, 1)
    for k in range(len(a) - len(b), -1, -1):
        q, remainder = divmod(a[k + len(b) - 1], b[-1])
        if remainder:
            raise ArithmeticError("an inexact division in the Bareiss elimination")
        quotient[k] = q
        for j, c in enumerate(b):
            a[k + j] -= q * c
    return _trim(quotient)


def loop_matrix(params: PlatoonParams, law: Law, dynamics: Dynamics, topology: Topology) -> dict[tuple[int, int], Polynomial]:
    """P(s)'s nonzero entries (vehicles 1-based), each row scaled to integer coefficients."""
    N = params.N
    entries: dict[tuple[int, int], Polynomial] = {}
    models: dict[str, tuple[Rational, Rational]] = {}
    formation = places(params)
    for i in range(1, N + 1):
        neighbours = topology.neighbours(i, N)
        own, each = feedback(law, LocalGains.of_vehicle(params, i, neighbours, formation), i, neighbours)
        model = dynamics.of_vehicle(i)
        num, den = models.setdefault(str(model.spec), model_polynomials(model))
        n = len(den) - 1
        row: dict[int, Rational] = {}
        for j, coefficients in [(i, own), *zip(neighbours, each, strict=True)]:
            if not j:
                continue  # the leader's terms are the loop's input
            check_reads(law, dynamics, coefficients, n)
            term = multiply(num, [exact(c) for c in coefficients[:3]])
            row[j] = _difference(row.get(j, [Fraction(0)]), term)
        row[i] = _difference(den, [-c for c in row[i]])  # den - num own
        scale = math.lcm(*(c.denominator for p in row.values() for c in p))
        for j, p in row.items():
            if any(p):
                entries[i, j] = _trim([int(c * scale) for c in p])
    return entries


def characteristic_polynomial(params: PlatoonParams, law: Law, dynamics: Dynamics, topology: Topology) -> Polynomial:
    """det P(s) times a positive integer: the string's closed-loop roots, integer coefficients lowest degree first."""
    N = params.N
    entries = loop_matrix(params, law, dynamics, topology)
    group = reading_groups(topology, N)
    total: Polynomial = [1]
    for component in range(int(group.max()) + 1):
        members = [int(v) + 1 for v in np.flatnonzero(group == component)]
        total = multiply(total, _determinant(members, entries))
    return total


def _determinant(members: list[int], entries: dict[tuple[int, int], Polynomial]) -> Polynomial:
    """det of P over ``members`` (sorted vehicle indices)."""
    at = {v: k for k, v in enumerate(members)}
    inside = [(at[i], at[j]) for (i, j) in entries if i in at and j in at and i != j]
    if all(abs(r - c) == 1 for r, c in inside):  # tridiagonal: the three-term recurrence
        previous, current = [1], entries.get((members[0], members[0]), [0])
        for k in range(1, len(members)):
            i, before = members[k], members[k - 1]
            coupling = multiply(entries.get((i, before), [0]), entries.get((before, i), [0]))
            previous, current = current, _trim(subtract(multiply(entries.get((i, i), [0]), current), multiply(coupling, previous)))
        return current
    return _bareiss([[entries.get((i, j), [0]) for j in members] for i in members])


def _bareiss(matrix: list[list[Polynomial]]) -> Polynomial:
    """det of a square matrix over Z[s] by fraction-free elimination."""
    m, n, sign, previous = [list(row) for row in matrix], len(matrix), 1, [1]
    for k in range(n - 1):
        if not any(m[k][k]):
            swap = next((r for r in range(k + 1, n) if any(m[r][k])), None)
            if swap is None:
                return [0]
            m[k], m[swap], sign = m[swap], m[k], -sign
        for i in range(k + 1, n):
            for j in range(k + 1, n):
                m[i][j] = _exact_quotient(_trim(subtract(multiply(m[k][k], m[i][j]), multiply(m[i][k], m[k][j]))), previous)
        previous = m[k][k]
    return [sign * c for c in m[n - 1][n - 1]]


def is_stable(params: PlatoonParams, law: Law, dynamics: Dynamics, topology: Topology) -> bool:
    """The string's closed loop is asymptotically stable, decided exactly."""
    return is_hurwitz(characteristic_polynomial(params, law, dynamics, topology))


def critical_length(law: Law, dynamics: Dynamics, topology: Topology, n_max: int, hp: float = 0.0, hd: float = 0.0) -> StabilityScan:
    """N_stab of ``law`` on ``dynamics`` over ``topology`` with equal vehicles (r = a = m = 1, the paper's law's
    ``hp`` and ``hd``), scanning N = 1..n_max, each length decided exactly."""
    unstable = []
    for N in range(1, n_max + 1):
        topology.check(N)
        dynamics.check(N)
        if not is_stable(PlatoonParams.create(N, hp, hd, warn=False), law, dynamics, topology):
            unstable.append(N)
    return StabilityScan(n_stab=(unstable[0] - 1) if unstable else None, unstable=unstable, n_max=n_max)
