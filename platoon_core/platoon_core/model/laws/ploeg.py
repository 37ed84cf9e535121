"""Ploeg's CACC (Ploeg et al., "Design and experimental evaluation of cooperative adaptive cruise control", 2011):
predecessor following with a time headway, the predecessor's input fed forward through the vehicle's own state,

    h u_dot_i = -u_i + kp e_i + kd e_dot_i + u_{i-1},   e_i = x_{i-1} - x_i - delta_ref_i - h v_i,
    e_dot_i = v_{i-1} - v_i - h a_i,

u_i the desired acceleration, a controller state of the vehicle; u_{i-1} is the predecessor's, its published
control force over its mass (vehicle 1 takes the leader's acceleration). Over each period the state follows the
exact solution of its filter for the right-hand side held, u <- E u + (1 - E) w with E = exp(-dt/h), and the
advanced u is applied: F_i = m_i u_i. It reads its own acceleration, so it runs on the ``lag``. Options and
defaults are Plexe's (h = 0.5 s, kp = 0.2, kd = 0.7). Its equilibrium keeps the gaps delta_ref_i + h v with u = 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numpy.polynomial import Polynomial

from platoon_core.model.control import LocalGains
from platoon_core.model.dynamics import Dynamics
from platoon_core.model.laws.base import Law, NeighbourState, StringControl, StringState, VehicleControl, sensed_predecessor
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.topologies import NeighbourTable, Topology
from platoon_core.model.transfer import Transfer, vehicle_transfer

Number = TypeVar("Number", float, FloatArray)


def ploeg_kernel(
    filter_: tuple[float, float, float, float, float],
    state: Number,
    own: tuple[Number, Number, Number],
    predecessor: tuple[Number, Number],
    spacing: Number,
    feedforward: Number,
) -> tuple[Number, Number]:
    """(the advanced controller state u_i, e_i): one expression for a vehicle and for the string. ``filter_``:
    h, kp, kd, E and 1 - E."""
    h, kp, kd, decay, gain = filter_
    x, v, a = own
    x_pred, v_pred = predecessor
    e = x_pred - x - spacing - h * v
    e_dot = v_pred - v - h * a
    return decay * state + gain * (kp * e + kd * e_dot + feedforward), e


@dataclass(frozen=True, kw_only=True)
class Ploeg(Law):
    """``ploeg:h=,kp=,kd=``: the time headway h [s] > 0, the gains kp [1/s^2] and kd [1/s] >= 0."""

    kind = "ploeg"
    topologies = ("pf",)
    time_invariant = False  # a controller state of its own

    h: float = 0.5
    kp: float = 0.2
    kd: float = 0.7

    def __post_init__(self) -> None:
        if not self.h > 0:
            self._refuse(f"h must be > 0 s, got {self.h}")
        for name in ("kp", "kd"):
            if not getattr(self, name) >= 0:
                self._refuse(f"{name} must be >= 0, got {getattr(self, name)}")

    def check_model(self, dynamics: Dynamics, topology: Topology) -> None:
        if "acceleration" not in dynamics.states:
            self._refuse(f"it reads the vehicle's acceleration, a state of --dynamics lag, not of {dynamics.spec}", "dynamics")

    def string_transfer(self, dynamics: Dynamics, delay: float) -> Transfer:
        """Ploeg et al.'s Gamma: with X = G U (G = num / den), u_{i-1} = X_{i-1} / G received after ``delay``,

            Gamma = ((kp + kd s) num + den e^(-delay s)) / ((h s + 1) (den + (kp + kd s) num)),

        1 / (h s + 1) without a delay, whatever the vehicle model."""
        numerator, denominator = vehicle_transfer(dynamics)
        pd = Polynomial([self.kp, self.kd])
        return Transfer(pd * numerator, denominator, Polynomial([1.0, self.h]) * (denominator + pd * numerator), delay)

    def gaps(self, params: PlatoonParams, speed: float) -> FloatArray:
        return np.asarray(params.spacing + self.h * speed, dtype=float)

    def filter(self, dt: float) -> tuple[float, float, float, float, float]:
        one_minus_decay = -math.expm1(-dt / self.h)
        return self.h, self.kp, self.kd, 1.0 - one_minus_decay, one_minus_decay

    def string_control(self, params: PlatoonParams, topology: Topology, state: StringState) -> tuple[FloatArray, FloatArray]:
        raise TypeError("ploeg keeps a controller state: take string_form(params, topology, dt), once a run")

    def string_form(
        self, params: PlatoonParams, topology: Topology, dt: float, controller_state: FloatArray | None = None
    ) -> StringControl:
        return _PloegString(
            self.filter(dt), params, topology.table(params.N), np.zeros(params.N) if controller_state is None else controller_state.copy()
        )

    def controller_state_of(self, control: StringControl) -> FloatArray | None:
        return control.desired.copy() if isinstance(control, _PloegString) else None

    def vehicle_form(self, gains: LocalGains, index: int, neighbours: tuple[int, ...], dt: float) -> VehicleControl:
        return self.resumed_vehicle_form(gains, index, neighbours, dt, None)

    def resumed_vehicle_form(
        self, gains: LocalGains, index: int, neighbours: tuple[int, ...], dt: float, controller_state: float | None
    ) -> VehicleControl:
        return _PloegVehicle(self.filter(dt), gains, index == 1, 0.0 if controller_state is None else controller_state)

    def vehicle_controller_state(self, control: VehicleControl) -> float | None:
        return control.desired if isinstance(control, _PloegVehicle) else None

    def entering_controller_state(self, force: float, mass: float) -> float:
        """The desired acceleration u = F / m that the force of the vehicle it enters beside commands."""
        return force / mass


class _PloegVehicle:
    """Ploeg's law of one vehicle: its controller state u_i (``desired``) advanced at every call."""

    def __init__(self, filter_: tuple[float, float, float, float, float], gains: LocalGains, first: bool, desired: float) -> None:
        self.filter, self.mass, self.spacing, self.first, self.desired = filter_, gains.m, gains.spacing, first, desired
        self.predecessor_mass = gains.neighbour_masses[0] if gains.neighbour_masses else 1.0

    def __call__(self, x: float, v: float, a: float, states: Sequence[NeighbourState]) -> tuple[float, float]:
        (predecessor,) = states
        feedforward = predecessor.acceleration if self.first else predecessor.control_force / self.predecessor_mass
        self.desired, e = ploeg_kernel(
            self.filter, self.desired, (x, v, a), (predecessor.position, predecessor.velocity), self.spacing, feedforward
        )
        return self.mass * self.desired, e


class _PloegString:
    """Ploeg's law over the whole string: its controller state u_i (``desired``) advanced at every call."""

    def __init__(
        self, filter_: tuple[float, float, float, float, float], params: PlatoonParams, table: NeighbourTable, desired: FloatArray
    ) -> None:
        self.filter, self.params, self.table, self.desired = filter_, params, table, desired

    def __call__(self, state: StringState) -> tuple[FloatArray, FloatArray]:
        p = self.params
        heard = state.hearing(self.table)  # the predecessor's input and the leader's acceleration are received
        feedforward = np.concatenate((heard.acceleration[:1, 0], heard.force[1:, 0] / p.m[:-1]))
        own = (state.position, state.velocity, state.acceleration)
        self.desired, e = ploeg_kernel(self.filter, self.desired, own, sensed_predecessor(state), p.spacing, feedforward)
        return p.m * self.desired, e
