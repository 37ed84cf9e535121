"""The bidirectional control law and the sampled-data vehicle update.

The local law (what a vehicle node computes from what its neighbours publish)
and the vectorised law (what the reference simulator computes for the whole
string) evaluate the same expression in the same order, so they agree to the
last bit; a test checks it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Generic, NamedTuple, Protocol, TypeVar

import numpy as np
import numpy.typing as npt

from platoon_core.model.params import FloatArray, PlatoonParams

Number = TypeVar("Number", float, FloatArray)


@dataclass(frozen=True)
class LocalGains:
    """What vehicle i must know of itself and of the vehicles it reads to compute its input.

    ``r_follower`` and ``a_follower`` are r_{i+1} and a_{i+1}; ``spacing_follower``
    is delta_ref_{i+1}. The last vehicle has no follower: its terms vanish.
    ``place`` and ``neighbour_places`` are the places p of vehicle i and of each
    vehicle it reads (in the topology's order) in the formation (:func:`places`), so
    that a law's desired distance to a neighbour j is p_j - p_i; ``neighbour_masses``
    their masses m_j (1 for the leader), so that a neighbour's input per unit mass is
    its published control force over m_j.
    """

    hp: float
    hd: float
    r: float
    a: float
    m: float
    spacing: float
    r_follower: float = 0.0
    a_follower: float = 0.0
    spacing_follower: float = 0.0
    place: float = 0.0
    neighbour_places: tuple[float, ...] = ()
    neighbour_masses: tuple[float, ...] = ()

    @classmethod
    def of_vehicle(
        cls, params: PlatoonParams, index: int, neighbours: tuple[int, ...] = (), formation: FloatArray | None = None
    ) -> LocalGains:
        """Gains of vehicle ``index`` (1-based) taken from the whole-string parameters, with the places of the
        vehicles it reads (``neighbours``, 0 the leader); ``formation``: :func:`places`, where the caller has it
        (for every vehicle of a long string, O(N) each)."""
        i = index - 1
        last = index == params.N
        formation = places(params) if formation is None else formation
        return cls(
            hp=params.hp,
            hd=params.hd,
            r=float(params.r[i]),
            a=float(params.a[i]),
            m=float(params.m[i]),
            spacing=float(params.spacing[i]),
            r_follower=0.0 if last else float(params.r[i + 1]),
            a_follower=0.0 if last else float(params.a[i + 1]),
            spacing_follower=0.0 if last else float(params.spacing[i + 1]),
            place=float(formation[index]),
            neighbour_places=tuple(float(formation[j]) for j in neighbours),
            neighbour_masses=tuple(float(params.m[j - 1]) if j else 1.0 for j in neighbours),
        )

    @cached_property
    def coefficients(self) -> LawCoefficients[float]:
        """The law's gains of this vehicle (computed once: a vehicle node uses them every step)."""
        return law_coefficients(self.hp, self.hd, self.r, self.r_follower, self.a, self.a_follower)


def places(params: PlatoonParams) -> FloatArray:
    """Each vehicle's place in the formation, the leader's first: p_0 = 0, p_i = -(delta_ref_1 + ... + delta_ref_i)."""
    return np.concatenate(([0.0], -np.cumsum(params.spacing)))


class LawCoefficients(NamedTuple, Generic[Number]):
    """The law's four gains, (1+hp) r_i, (1-hp) r_{i+1}, (1+hd) a_i and (1-hd) a_{i+1}: floats for one vehicle, arrays for a string.

    Computed once per vehicle (or string) instead of once per step; the products are the ones the law's formula
    evaluates first, so a force is bit for bit what the formula gives (tests/core/model/test_control.py).
    """

    predecessor_velocity: Number
    follower_velocity: Number
    predecessor_spacing: Number
    follower_spacing: Number


def law_coefficients(hp: float, hd: float, r: Number, r_follower: Number, a: Number, a_follower: Number) -> LawCoefficients[Number]:
    return LawCoefficients((1.0 + hp) * r, (1.0 - hp) * r_follower, (1.0 + hd) * a, (1.0 - hd) * a_follower)


def _law(
    k: LawCoefficients[Number],
    relative_velocity: Number,
    follower_relative_velocity: Number,
    spacing_error: Number,
    follower_spacing_error: Number,
) -> Number:
    """F_i = (1+hp) r_i (v_{i-1}-v_i) - (1-hp) r_{i+1} (v_i-v_{i+1}) + (1+hd) a_i D_i - (1-hd) a_{i+1} D_{i+1}."""
    return (
        k.predecessor_velocity * relative_velocity
        - k.follower_velocity * follower_relative_velocity
        + k.predecessor_spacing * spacing_error
        - k.follower_spacing * follower_spacing_error
    )


class Motion(Protocol):
    """What the law reads of a neighbour's published state."""

    @property
    def position(self) -> float: ...

    @property
    def velocity(self) -> float: ...


def local_control_force(
    gains: LocalGains, position: float, velocity: float, _acceleration: float, neighbours: Sequence[Motion]
) -> tuple[float, float]:
    """Control force F_i and spacing error Delta_i of one vehicle from its neighbours' states: (predecessor,
    follower), or (predecessor,) for the last vehicle.

    With its gains bound (``functools.partial``) it is the law's vehicle form, called once per step by a vehicle
    node: one Python frame, no closure around it (bench/hot_path.py).
    """
    if len(neighbours) == 2:
        predecessor, follower = neighbours
        follower_relative_velocity = velocity - follower.velocity
        follower_spacing_error = position - follower.position - gains.spacing_follower
    else:
        (predecessor,) = neighbours
        follower_relative_velocity = 0.0
        follower_spacing_error = 0.0
    spacing_error = predecessor.position - position - gains.spacing
    force = _law(gains.coefficients, predecessor.velocity - velocity, follower_relative_velocity, spacing_error, follower_spacing_error)
    return float(force), float(spacing_error)


def spacing_errors(params: PlatoonParams, leader_position: float, positions: FloatArray) -> FloatArray:
    """Delta_i = x_{i-1} - x_i - delta_ref_i for i = 1..N."""
    predecessors = np.concatenate(([leader_position], positions[:-1]))
    return predecessors - positions - params.spacing


def control_forces(
    params: PlatoonParams,
    leader_position: float,
    leader_velocity: float,
    positions: FloatArray,
    velocities: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Control forces F and spacing errors Delta of the whole string (vectorised)."""
    spacing_error = spacing_errors(params, leader_position, positions)
    relative_velocity = np.concatenate(([leader_velocity], velocities[:-1])) - velocities
    follower_relative_velocity = np.append(relative_velocity[1:], 0.0)
    follower_spacing_error = np.append(spacing_error[1:], 0.0)
    return _string_law(params, relative_velocity, follower_relative_velocity, spacing_error, follower_spacing_error), spacing_error


def _string_law(
    params: PlatoonParams,
    relative_velocity: FloatArray,
    follower_relative_velocity: FloatArray,
    spacing_error: FloatArray,
    follower_spacing_error: FloatArray,
) -> FloatArray:
    """The law's formula for every vehicle of the string, with the string's gains."""
    coefficients = law_coefficients(params.hp, params.hd, params.r, params.follower("r"), params.a, params.follower("a"))
    return _law(coefficients, relative_velocity, follower_relative_velocity, spacing_error, follower_spacing_error)


def sensed_control_forces(
    params: PlatoonParams,
    positions: FloatArray,
    velocities: FloatArray,
    predecessor: tuple[FloatArray, FloatArray],
    follower: tuple[FloatArray, FloatArray] | None,
    has_follower: npt.NDArray[np.bool_] | None,
) -> tuple[FloatArray, FloatArray]:
    """:func:`control_forces` from the position and speed each vehicle's radars measure of its predecessor and its
    follower (where ``has_follower``): the vehicle form's expression, vectorised."""
    spacing_error = predecessor[0] - positions - params.spacing
    relative_velocity = predecessor[1] - velocities
    follower_relative_velocity, follower_spacing_error = np.zeros_like(positions), np.zeros_like(positions)
    if follower is not None and has_follower is not None:
        has = has_follower
        follower_relative_velocity[has] = velocities[has] - follower[1][has]
        follower_spacing_error[has] = positions[has] - follower[0][has] - params.follower("spacing")[has]
    return _string_law(params, relative_velocity, follower_relative_velocity, spacing_error, follower_spacing_error), spacing_error


def hold_step(position: Number, velocity: Number, acceleration: Number, dt: float) -> tuple[Number, Number]:
    """Exact update of a double integrator whose acceleration is held over dt."""
    return position + velocity * dt + 0.5 * acceleration * dt * dt, velocity + acceleration * dt
