"""Graceful degradation: a vehicle whose communicated inputs grow too old drives by a law that reads only what it
senses, and returns to its own law when fresh samples come (``--fallback LAW --fallback-after SECONDS``).

A vehicle computes both laws at every step, so that a law with a controller state of its own (Ploeg's) goes on
integrating it while the other drives; it applies the fallback's input at each step at which the oldest sample it
holds over a link is more than ``after`` seconds old (more than :meth:`Fallback.limit` steps in lockstep). The
fallback runs on its law's own topology, whose every neighbour the run's law reads too.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from platoon_core.common import run_rules
from platoon_core.common.errors import ParameterError
from platoon_core.model.control import LocalGains
from platoon_core.model.dynamics import Dynamics
from platoon_core.model.laws import Law, NeighbourState, VehicleControl, parse_law, sees
from platoon_core.model.params import PlatoonParams
from platoon_core.model.topologies import Topology

SENSED_ONLY = "a fallback reads only what a vehicle senses (its predecessor's and follower's gap and speed), as acc does"

#: ``--fallback-after`` when not given [s].
DEFAULT_AFTER = 0.5


@dataclass(frozen=True)
class Fallback:
    """The law a vehicle falls back on, the topology it reads, and after how long without fresh samples [s]."""

    law: Law
    topology: Topology
    after: float = DEFAULT_AFTER

    @classmethod
    def parse(cls, text: str, after: float, num_vehicles: int, dynamics: Dynamics) -> Fallback | None:
        """``--fallback`` and ``--fallback-after`` checked; None for no fallback (an empty text)."""
        checked_after = run_rules.finite("fallback_after", after, 0.0, low_open=True)
        if not text:
            return None
        try:
            law = parse_law(text)
            topology = law.default_topology()
            topology.check(num_vehicles)
            law.check_model(dynamics, topology)
        except ParameterError as error:  # the same rules as --law's, on the fallback's flag
            raise ParameterError("fallback", error.reason) from error
        return cls(law, topology, checked_after)

    def __str__(self) -> str:
        return str(self.law.spec)

    def limit(self, dt: float) -> int:
        """The largest age [steps] of a sample at which a lockstep vehicle still drives by its own law."""
        return int(np.floor(self.after / dt + 1e-9))

    def slots(self, index: int, neighbours: tuple[int, ...], num_vehicles: int) -> tuple[int, ...]:
        """Where, among what vehicle ``index`` reads (``neighbours``), are the vehicles its fallback reads."""
        wanted = self.topology.neighbours(index, num_vehicles)
        missing = [j for j in wanted if j not in neighbours]
        if missing:
            raise ParameterError(
                "fallback",
                f"{self}: vehicle {index} would read vehicle {missing[0]}, which the run's --topology does not give it "
                f"(it reads {', '.join(map(str, neighbours))})",
            )
        return tuple(neighbours.index(j) for j in wanted)

    def string_slots(self, topology: Topology, num_vehicles: int) -> npt.NDArray[np.intp]:
        """:meth:`slots` of every vehicle over the run's ``topology``, (N, widest), padded with slot 0: what the
        reference engine hands the fallback of what each vehicle hears."""
        rows = [self.slots(i, topology.neighbours(i, num_vehicles), num_vehicles) for i in range(1, num_vehicles + 1)]
        table = np.zeros((num_vehicles, max(map(len, rows))), dtype=np.intp)
        for row, slots in enumerate(rows):
            table[row, : len(slots)] = slots
        return table

    def vehicle_form(
        self, gains: LocalGains, index: int, neighbours: tuple[int, ...], num_vehicles: int, dt: float
    ) -> tuple[VehicleControl, tuple[int, ...]]:
        """Vehicle ``index``'s fallback law, bound, and the slots of ``neighbours`` it reads."""
        slots = self.slots(index, neighbours, num_vehicles)
        own = dataclasses.replace(
            gains,
            neighbour_places=tuple(gains.neighbour_places[s] for s in slots),
            neighbour_masses=tuple(gains.neighbour_masses[s] for s in slots),
        )
        return self.law.vehicle_form(own, index, tuple(neighbours[s] for s in slots), dt), slots

    def check(self, params: PlatoonParams, topology: Topology, dt: float) -> None:
        """Refuse a fallback a vehicle cannot run: one that reads a vehicle the run's topology does not give it, or
        anything that comes over the link (what it would fall back from)."""
        N = params.N
        for index in range(1, N + 1):
            self.slots(index, topology.neighbours(index, N), N)
        for index in sorted({1, min(2, N), N}):
            neighbours = self.topology.neighbours(index, N)
            unseen = [j for j in neighbours if not sees(index, j)]
            if unseen:
                why = f"{self}: vehicle {index} reads vehicle {unseen[0]} over the link; {SENSED_ONLY}"
                raise ParameterError("fallback", why)
            gains = LocalGains.of_vehicle(params, index, neighbours)
            # what it senses the same, what comes over the link different: a fallback's input must not change
            sensed = [NeighbourState(0, -1.0 * j, 1.0, 0.0, 0.0) for j in neighbours]
            heard = [state._replace(acceleration=0.7, control_force=-1.3) for state in sensed]
            first = self.law.vehicle_form(gains, index, neighbours, dt)(-1.0 * index, 0.9, 0.1, sensed)
            second = self.law.vehicle_form(gains, index, neighbours, dt)(-1.0 * index, 0.9, 0.1, heard)
            if first != second:
                why = f"{self} reads accelerations or control forces, which come over the link; {SENSED_ONLY}"
                raise ParameterError("fallback", why)
