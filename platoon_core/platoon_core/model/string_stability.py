"""String stability of a homogeneous predecessor-following string: the transfer from predecessor to vehicle.

For a law on ``pf``, vehicle i's position follows its predecessor's through one transfer,
X_i(s) = Gamma(s) X_{i-1}(s), the same for every vehicle of a homogeneous string, and the string is string stable
(in the L2 sense) when |Gamma(j w)| <= 1 at every frequency. Gamma comes from the law's linear model: its input
per unit mass reads the vehicle's own motion through k_own(s) and its predecessor's through k_pred(s) (polynomials
in s, position, velocity and acceleration the derivatives), and the vehicle model turns it into motion,
X = G(s) W, so Gamma = k_pred G / (1 - k_own G). A law with a state of its own gives Gamma itself
(:meth:`Law.string_transfer`).

Inputs are split into sensed and communicated: the predecessor's position and velocity relative to the vehicle's
own are what a radar measures; its acceleration and its input are received over the link. A communication delay
theta multiplies the communicated part by e^(-theta s) (Ploeg et al. 2011).

Without a delay Gamma is rational, and its peak is found exactly: |Gamma(j w)|^2 is a ratio of polynomials in w,
whose maximum over w >= 0 is at 0, at infinity or at a real root of the derivative's numerator. With a delay it
is not, and the peak is searched on a logarithmic grid of 20 000 frequencies refined around its largest values.

Over any other topology a vehicle's motion is not one transfer of its predecessor's, and the string's figure is
head to tail: T_{N,0}(s) from the leader's position to the last vehicle's, through the whole loop
(:class:`platoon_core.model.string_model.StringLoop`), its peak searched the same way; over ``pf`` it is Gamma^N.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.optimize as opt
import scipy.sparse as sp
from numpy.polynomial import Polynomial
from scipy.sparse.linalg import spsolve

from platoon_core.common.errors import ParameterError
from platoon_core.model.control import LocalGains
from platoon_core.model.dynamics import Dynamics
from platoon_core.model.laws import Law
from platoon_core.model.params import PlatoonParams
from platoon_core.model.string_model import feedback, string_loop
from platoon_core.model.topologies import PredecessorFollowing, Topology
from platoon_core.model.transfer import Transfer, vehicle_transfer

#: The frequencies searched where Gamma is not rational [rad/s].
GRID = np.logspace(-4, 4, 20_000)


@dataclass(frozen=True)
class Peak:
    """sup over w >= 0 of |Gamma(j w)|, and a frequency where it is reached (inf: approached as w grows)."""

    gain: float
    frequency: float


def string_stable(transfer: Transfer) -> bool:
    """|Gamma(j w)| <= 1 at every frequency. Where Gamma is rational, exactly: |den(j w)|^2 - |num(j w)|^2, a
    polynomial in w, is >= 0 for every w >= 0 (its lowest term positive, no sign change at a positive root); a
    peak of 1 + 1e-10 near w = 0, as a headway just below the smallest stable one gives, is found unstable. With
    a delay: the searched peak at most 1 + 1e-9."""
    if not transfer.rational:
        return peak(transfer).gain <= 1 + 1e-9
    margin = _squared_magnitude(transfer.denominator) - _squared_magnitude(transfer.sensed + transfer.communicated)
    scale = max(float(np.abs(margin.coef).max()), 1e-300)
    coefficients = np.where(np.abs(margin.coef) <= 1e-12 * scale, 0.0, margin.coef)
    if not np.any(coefficients):
        return True  # |Gamma| = 1 at every frequency
    if coefficients[np.flatnonzero(coefficients)[0]] < 0:
        return False  # above 1 just above w = 0
    margin = Polynomial(coefficients)
    found: npt.NDArray[np.complex128] = np.asarray(margin.roots(), dtype=complex)
    roots = sorted(float(r.real) for r in found if abs(r.imag) <= 1e-9 * max(1.0, abs(r)) and r.real > 0)
    probes = [*(a + (b - a) / 2 for a, b in zip([0.0, *roots], roots, strict=False)), (roots[-1] * 2 if roots else 1.0)]
    return all(margin(w) >= -1e-12 * scale * max(1.0, w) ** margin.degree() for w in probes)


def string_transfer(law: Law, dynamics: Dynamics, delay: float = 0.0) -> Transfer:
    """Gamma of ``law`` on ``dynamics`` over ``pf``, a communication delay ``delay`` [s] on what it receives."""
    if "pf" not in law.topologies:
        raise ParameterError("law", f"{law.kind} does not run on --topology pf: string stability here is from predecessor to vehicle")
    law.check_model(dynamics, PredecessorFollowing())
    if not (math.isfinite(delay) and delay >= 0):
        raise ParameterError("delay", f"must be >= 0 s, got {delay}")
    own_transfer = law.string_transfer(dynamics, delay)
    if own_transfer is not None:
        return own_transfer
    params = PlatoonParams.create(2)  # vehicle 2 behind vehicle 1: a vehicle with a predecessor, m = 1
    own, (predecessor,) = feedback(law, LocalGains.of_vehicle(params, 2, (1,)), 2, (1,))
    if own[3] or predecessor[3]:
        raise ParameterError("law", f"{law.kind} reads a control force: it gives no transfer here")
    numerator, denominator = vehicle_transfer(dynamics)
    n = len(dynamics.states)
    for name, coefficients in (("its own", own), ("its predecessor's", predecessor)):
        if np.any(coefficients[n:3]):
            raise ParameterError("dynamics", f"--law {law.kind} reads {name} acceleration, not a state of --dynamics {dynamics.spec}")
    closed = denominator - Polynomial(own[:3]) * numerator
    return Transfer(Polynomial(predecessor[:2]) * numerator, Polynomial([0.0, 0.0, predecessor[2]]) * numerator, closed, delay)


def peak(transfer: Transfer) -> Peak:
    """sup |Gamma(j w)| over w >= 0: exactly where Gamma is rational, else on :data:`GRID`, refined."""
    if not transfer.rational:
        return _searched_peak(transfer)
    top = transfer.sensed + transfer.communicated
    squared_top, squared_bottom = _squared_magnitude(top), _squared_magnitude(transfer.denominator)
    slope = squared_top.deriv() * squared_bottom - squared_top * squared_bottom.deriv()
    roots: npt.NDArray[np.complex128] = np.asarray(slope.roots() if slope.degree() > 0 else [], dtype=complex)
    candidates = [0.0, *(float(r.real) for r in roots if abs(r.imag) <= 1e-9 * max(1.0, abs(r)) and r.real > 0)]
    gains = [float(abs(transfer(np.array([w]))[0])) for w in candidates]
    at = int(np.argmax(gains))
    best = Peak(gains[at], candidates[at])
    if top.degree() == transfer.denominator.degree():  # a gain that is approached as w grows
        limit = abs(top.coef[-1] / transfer.denominator.coef[-1])
        if limit > best.gain:
            return Peak(float(limit), math.inf)
    return best


def _squared_magnitude(p: Polynomial) -> Polynomial:
    """|p(j w)|^2 as a polynomial in w."""
    real = Polynomial([c * (-1) ** (k // 2) if k % 2 == 0 else 0.0 for k, c in enumerate(p.coef)])
    imaginary = Polynomial([c * (-1) ** (k // 2) if k % 2 == 1 else 0.0 for k, c in enumerate(p.coef)])
    return real * real + imaginary * imaginary


def _searched_peak(transfer: Transfer) -> Peak:
    gains = np.abs(transfer(GRID))
    best = Peak(float(gains.max()), float(GRID[gains.argmax()]))
    for index in np.argsort(gains)[-5:]:
        low, high = GRID[max(index - 1, 0)], GRID[min(index + 1, len(GRID) - 1)]
        found = opt.minimize_scalar(lambda w: -abs(transfer(np.array([w]))[0]), bounds=(low, high), method="bounded")
        if -found.fun > best.gain:
            best = Peak(float(-found.fun), float(found.x))
    return best


def smallest_headway(law: Law, dynamics: Dynamics, delay: float = 0.0, tolerance: float = 1e-6, largest: float = 100.0) -> float:
    """The smallest time headway h of ``law`` (an option of it) with |Gamma| <= 1 at every frequency: bisection
    between a headway that is string unstable and one that is stable (a ParameterError where none is below
    ``largest`` seconds)."""
    if "h" not in {field.name for field in dataclasses.fields(law)}:
        raise ParameterError("law", f"{law.kind} has no time headway h to search")

    def stable(h: float) -> bool:
        return string_stable(string_transfer(dataclasses.replace(law, h=h), dynamics, delay))  # type: ignore[call-arg]

    low, high = 0.0, 0.01
    while not stable(high):
        low, high = high, 2 * high
        if high > largest:
            raise ParameterError("law", f"{law.kind} is not string stable with any headway up to {largest:g} s here")
    while high - low > tolerance:
        middle = (low + high) / 2
        low, high = (low, middle) if stable(middle) else (middle, high)
    return high


#: The frequencies a head-to-tail peak is searched on [rad/s]: one sparse solve each.
HEAD_TO_TAIL_GRID = np.logspace(-3, 2, 600)


def head_to_tail_transfer(
    params: PlatoonParams, law: Law, dynamics: Dynamics, topology: Topology, delay: float = 0.0, spacing: bool = False
) -> Callable[[float], complex]:
    """w -> T_{N,0}(j w), the last vehicle's position over the leader's, what is received ``delay`` [s] late;
    ``spacing``: the last vehicle's spacing error over the first's, e_N / e_1 (N >= 2), as a run's ratios measure it."""
    if not (math.isfinite(delay) and delay >= 0):
        raise ParameterError("delay", f"must be >= 0 s, got {delay}")
    if spacing and params.N < 2:
        raise ParameterError("N", "a spacing error's head-to-tail ratio needs N >= 2")
    loop = string_loop(params, law, dynamics, topology)
    size, n = loop.sensed.shape[0], len(dynamics.states)
    identity = sp.identity(size, dtype=complex, format="csc")
    last = size - n  # the last vehicle's position

    def at(w: float) -> complex:
        s, lag = 1j * w, np.exp(-1j * w * delay)
        system = (s * identity - loop.sensed - loop.communicated * lag).tocsc()
        drive = (loop.leader_sensed + loop.leader_communicated * lag) @ np.array([1.0, s, s * s])
        z = np.atleast_1d(spsolve(system, drive))
        if spacing:  # deviations: e_i = x_{i-1} - x_i (its equilibrium gap drops out), the leader's x_0 = 1
            return complex((z[last - n] - z[last]) / (1.0 - z[0]))
        return complex(z[last])

    return at


def head_to_tail(
    params: PlatoonParams, law: Law, dynamics: Dynamics, topology: Topology, delay: float = 0.0, spacing: bool = False
) -> Peak:
    """sup over w >= 0 of |T_{N,0}(j w)| (or of e_N / e_1, ``spacing``): at 0 and on :data:`HEAD_TO_TAIL_GRID`,
    refined around its five largest values."""
    transfer = head_to_tail_transfer(params, law, dynamics, topology, delay, spacing)

    def gain(w: float) -> float:
        return abs(transfer(w))

    gains = np.array([gain(w) for w in HEAD_TO_TAIL_GRID])
    best = Peak(float(gains.max()), float(HEAD_TO_TAIL_GRID[gains.argmax()]))
    if not spacing and (steady := gain(0.0)) >= best.gain:  # a string that tracks its leader: 1 at w = 0
        best = Peak(steady, 0.0)
    last = len(HEAD_TO_TAIL_GRID) - 1
    for index in np.argsort(gains)[-5:]:
        low, high = HEAD_TO_TAIL_GRID[max(index - 1, 0)], HEAD_TO_TAIL_GRID[min(index + 1, last)]
        found = opt.minimize_scalar(lambda w: -gain(w), bounds=(low, high), method="bounded", options={"xatol": 1e-9 * high})
        if -found.fun > best.gain:
            best = Peak(float(-found.fun), float(found.x))
    return best
