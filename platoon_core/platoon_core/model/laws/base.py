"""What a control law is to the rest of the testbed: what it reads, its options, its equilibrium, its two forms.

A law is a frozen dataclass whose fields are its options (with defaults), registered by its ``kind``; its written
form is the scenarios' ``kind:key=value,...`` and ``str(law.spec)`` is what a run records. Each law computes the
input u_i [N] and its spacing error e_i [m] of every vehicle at once (:meth:`Law.string_control`, the reference
engine's form) from one kernel over floats or arrays, so that a vehicle's own form evaluates the same expression
in the same order and agrees to the last bit.
"""

from __future__ import annotations

import abc
import enum
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from platoon_core.common.errors import ParameterError
from platoon_core.model.control import LocalGains
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.spec import Written


class Neighbour(enum.StrEnum):
    """Whom a vehicle's law reads, relative to it: the topology follows from these."""

    PREDECESSOR = "predecessor"  # vehicle i - 1; the leader for vehicle 1
    FOLLOWER = "follower"  # vehicle i + 1; none for the last vehicle


#: A vehicle's law with its gains bound (:meth:`Law.vehicle_form`).
VehicleControl = Callable[[float, float, float, float, float | None, float | None], tuple[float, float]]


class StringState(NamedTuple):
    """The state of the whole string at one step, as a law reads it (arrays of N, vehicle 1 first)."""

    leader: tuple[float, float, float]  # x0, v0, a0
    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray  # the dynamics' state where it has one, else the last step's (u + d) / m


@dataclass(frozen=True, kw_only=True)
class Law(Written, abc.ABC):
    """A control law: options as fields, what it reads, its equilibrium gaps, and its input for the whole string."""

    kind: ClassVar[str]
    #: Whom it reads (the information topology it runs on).
    reads: ClassVar[frozenset[Neighbour]]

    def gaps(self, params: PlatoonParams, speed: float) -> FloatArray:
        """The gaps x_{i-1} - x_i of its equilibrium at the leader's speed ``speed``: where a run starts."""
        return np.asarray(params.spacing, dtype=float)

    @abc.abstractmethod
    def string_control(self, params: PlatoonParams, state: StringState) -> tuple[FloatArray, FloatArray]:
        """(u, e): every vehicle's input [N] and spacing error [m] at ``state``."""

    @abc.abstractmethod
    def vehicle_form(self, gains: LocalGains) -> VehicleControl:
        """One vehicle's law, its gains bound: (x, v, x_pred, v_pred, x_follower, v_follower) -> (u_i, e_i), the
        follower's None where it has none or the law does not read it. Bit for bit the string form's value for that
        vehicle; a vehicle node calls it every step, so it binds what it can once."""

    def reads_follower(self, index: int, num_vehicles: int) -> bool:
        """Whether vehicle ``index`` reads a follower's state: it has one, and the law reads it."""
        return Neighbour.FOLLOWER in self.reads and index < num_vehicles

    def readers(self, index: int, num_vehicles: int) -> int:
        """How many vehicles read vehicle ``index``'s state (0: the leader's): its follower, and its predecessor."""
        follower_reads = Neighbour.PREDECESSOR in self.reads and index < num_vehicles
        return int(follower_reads) + int(index > 1 and self.reads_follower(index - 1, num_vehicles))

    def _refuse(self, message: str) -> None:
        raise ParameterError("law", f"{self.kind}: {message}")


def predecessors(leader_value: float, values: FloatArray) -> FloatArray:
    """Each vehicle's predecessor's value: the leader's for vehicle 1."""
    return np.concatenate(([leader_value], values[:-1]))
