"""What a control law is to the rest of the testbed: what it reads, its options, its equilibrium, its two forms.

A law is a frozen dataclass whose fields are its options (with defaults), registered by its ``kind``; its written
form is the scenarios' ``kind:key=value,...`` and ``str(law.spec)`` is what a run records. It names the
topologies it runs on; whom each vehicle reads, and so the run's wiring, is the topology's. Each law computes the
input u_i [N] and its spacing error e_i [m] of every vehicle at once (:meth:`Law.string_control`, the reference
engine's form) from one kernel over floats or arrays, so that a vehicle's own form evaluates the same expression
in the same order and agrees to the last bit.

What a law reads of a neighbour is sensed or communicated. A vehicle senses the gap to and the speed of the
vehicles next to it, its predecessor (the leader, for vehicle 1) and its follower, as a radar does; everything
else comes over the link: accelerations, control forces, and any state of a vehicle it does not see (the leader,
for every vehicle but the first; a second predecessor). A run's communication delay of K steps (``--delay-steps``)
gives a law at step k the communicated values published for step k - K and the sensed ones of step k, and a lossy
link (:mod:`platoon_core.model.links`) the last sample it delivered (:func:`received` for a vehicle,
:meth:`StringState.hearing` for the string); so a law declares its inputs by the fields it reads.
"""

from __future__ import annotations

import abc
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from platoon_core.common.errors import ParameterError
from platoon_core.model.control import LocalGains
from platoon_core.model.dynamics import Dynamics
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.spec import Written
from platoon_core.model.topologies import NeighbourTable, Topology, parse_topology
from platoon_core.model.transfer import Transfer


class NeighbourState(NamedTuple):
    """What a neighbour published for one step, as a vehicle's law reads it (a tuple: several are made every step)."""

    step: int
    position: float
    velocity: float
    acceleration: float
    control_force: float  # the input it applied over the period before [N]: m_j u_j
    received: float = 0.0  # realtime: monotonic time [s] it arrives over the emulated link


#: The string's law for one run (:meth:`Law.string_form`): the state at a step -> (u, e) of every vehicle.
StringControl = Callable[["StringState"], tuple[FloatArray, FloatArray]]

#: A vehicle's law with its gains and neighbours bound (:meth:`Law.vehicle_form`): (x, v, a, the states of its
#: neighbours in the topology's order) -> (u_i, e_i).
VehicleControl = Callable[[float, float, float, Sequence[NeighbourState]], tuple[float, float]]


class Heard(NamedTuple):
    """What each vehicle reads of each vehicle it reads, as (N, slots) arrays in the topology table's order
    (:class:`NeighbourTable`): of those next to it, the position and speed sensed at this step; the rest as the link
    last delivered them (a padded slot holds the leader's, and is not read)."""

    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    force: FloatArray


class StringState(NamedTuple):
    """The state of the whole string at one step, as a law reads it (arrays of N, vehicle 1 first)."""

    leader: tuple[float, float, float]  # x0, v0, a0
    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray  # the dynamics' state where it has one, else the last step's (u + d) / m
    force: FloatArray  # the control force each applied over the period before (0 at step 0): what it published
    heard: Heard | None = None  # over a late or lossy link, what each vehicle holds; None: this step's, as published

    def hearing(self, table: NeighbourTable) -> Heard:
        """What each vehicle reads of its neighbours in ``table``: what the link delivered, or this step's states."""
        return self.heard if self.heard is not None else gather(self, table)


def gather(state: StringState, table: NeighbourTable) -> Heard:
    """Each vehicle's neighbours' states at ``state``, as published (the leader's control force is 0)."""
    x0, v0, a0 = state.leader
    j = table.vehicle
    return Heard(
        np.concatenate(([x0], state.position))[j],
        np.concatenate(([v0], state.velocity))[j],
        np.concatenate(([a0], state.acceleration))[j],
        np.concatenate(([0.0], state.force))[j],
    )


def sees(index: int, neighbour: int) -> bool:
    """Whether vehicle ``index`` senses ``neighbour``'s position and speed: its predecessor or its follower."""
    return abs(index - neighbour) == 1


def received(now: NeighbourState, then: NeighbourState, seen: bool) -> NeighbourState:
    """What a vehicle reads of a neighbour over a late or lossy link: ``then`` is what the link last delivered,
    ``now`` what it senses this step; of a neighbour it sees, the position and speed are sensed (``now``'s), the
    rest the link's."""
    if not seen:
        return then
    return NeighbourState(now.step, now.position, now.velocity, then.acceleration, then.control_force, now.received)


@dataclass(frozen=True, kw_only=True)
class Law(Written, abc.ABC):
    """A control law: options as fields, what it reads, its equilibrium gaps, and its input for the whole string."""

    kind: ClassVar[str]
    #: The topologies it runs on (:mod:`platoon_core.model.topologies`), its default first.
    topologies: ClassVar[tuple[str, ...]]
    #: Whether its input is an affine function of the states it reads, with no state of its own: then its linear
    #: model is its vehicle form's (:mod:`platoon_core.model.string_model`).
    time_invariant: ClassVar[bool] = True

    def default_topology(self) -> Topology:
        return parse_topology(self.topologies[0])

    def check_topology(self, topology: Topology) -> None:
        """Refuse a topology the law does not run on, naming both flags."""
        if topology.kind not in self.topologies:
            allowed = ", ".join(self.topologies)
            raise ParameterError("topology", f"--law {self.kind} runs on --topology {allowed}, not {topology.spec}")

    def gaps(self, params: PlatoonParams, speed: float) -> FloatArray:
        """The gaps x_{i-1} - x_i of its equilibrium at the leader's speed ``speed``: where a run starts."""
        return np.asarray(params.spacing, dtype=float)

    @abc.abstractmethod
    def string_control(self, params: PlatoonParams, topology: Topology, state: StringState) -> tuple[FloatArray, FloatArray]:
        """(u, e): every vehicle's input [N] and spacing error [m] at ``state``, each reading its neighbours in ``topology``."""

    def string_form(
        self, params: PlatoonParams, topology: Topology, dt: float, controller_state: FloatArray | None = None
    ) -> StringControl:
        """The law of the whole string for one run, bound once: called every step in order, as the reference engine
        steps. A law with a controller state of its own keeps it in here (and in its vehicle form), from ``controller_state``
        (each vehicle's, front to back) where a run goes on from one (:meth:`controller_state_of`), else from rest."""
        return functools.partial(self.string_control, params, topology)

    def controller_state_of(self, control: StringControl) -> FloatArray | None:
        """The controller state ``control`` (of :meth:`string_form`) holds now, each vehicle's; None for a law
        without one."""
        return None

    @abc.abstractmethod
    def vehicle_form(self, gains: LocalGains, index: int, neighbours: tuple[int, ...], dt: float) -> VehicleControl:
        """Vehicle ``index``'s law, its gains and its neighbours (their indices, in the topology's order) bound. Bit
        for bit the string form's value for that vehicle; a vehicle node calls it every step, so it binds what it can
        once. A law that cannot run with what ``gains`` holds raises a ParameterError naming the parameter."""

    def vehicle_controller_state(self, control: VehicleControl) -> float | None:
        """The controller state vehicle form ``control`` holds now; None for a law without one."""
        return None

    def resumed_vehicle_form(
        self, gains: LocalGains, index: int, neighbours: tuple[int, ...], dt: float, controller_state: float | None
    ) -> VehicleControl:
        """:meth:`vehicle_form` going on from ``controller_state`` (a vehicle whose platoon changed; None: from rest)."""
        return self.vehicle_form(gains, index, neighbours, dt)

    def entering_controller_state(self, force: float, mass: float) -> float:
        """The controller state of a vehicle that enters beside one that published ``force`` and has mass ``mass``:
        what that force commands (a law without a controller state ignores it)."""
        return 0.0

    def string_transfer(self, dynamics: Dynamics, delay: float) -> Transfer | None:
        """Gamma(s) from predecessor to vehicle over ``pf`` where the law gives it itself (one with a state of its
        own); None: read off its linear model (:func:`platoon_core.model.string_stability.string_transfer`)."""
        return None

    def check_model(self, dynamics: Dynamics, topology: Topology) -> None:
        """Refuse a vehicle model or a topology the law cannot run with (a ParameterError naming the flag); the
        topology is one of :attr:`topologies` already."""

    def _refuse(self, message: str, flag: str = "law") -> None:
        """A ParameterError naming ``flag``: the law's own options, or another flag the law does not fit."""
        raise ParameterError(flag, f"{self.kind}: {message}" if flag == "law" else f"--law {self.kind}: {message}")


def predecessors(leader_value: float, values: FloatArray) -> FloatArray:
    """Each vehicle's predecessor's value: the leader's for vehicle 1."""
    return np.concatenate(([leader_value], values[:-1]))


def sensed_predecessor(state: StringState) -> tuple[FloatArray, FloatArray]:
    """Each vehicle's predecessor's position and speed as its radar measures them: the first slot of what it hears
    (every topology with a predecessor reads it first), or the string's own where radars are exact and links perfect."""
    if state.heard is None:
        x0, v0, _ = state.leader
        return predecessors(x0, state.position), predecessors(v0, state.velocity)
    return state.heard.position[:, 0], state.heard.velocity[:, 0]
