"""Linear feedback over any topology: each vehicle drives its gap and relative speed to every vehicle it reads.

    u_i = m_i sum_{j in N_i} [kp (x_j - x_i - D_ij) + kv (v_j - v_i)],

N_i the vehicles i reads (the topology's, the leader once), D_ij = p_j - p_i the signed distance between their
places in the formation (p_0 = 0, p_i = -sum_{k <= i} delta_ref_k). With a time headway h > 0 (predecessor-type
topologies only, on a model whose acceleration is a state) an edge to a predecessor j < i keeps (i - j) headways
more: its error is x_j - x_i - D_ij - (i - j) h v_i, and its rate v_j - v_i - (i - j) h a_i; on ``pf`` that is
e_i = x_{i-1} - x_i - delta_ref_i - h v_i and its derivative. The edges are summed in the topology's order, in
both forms, so the network equals the reference to the last bit. The spacing error it reports is e_i.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar, cast

import numpy as np

from platoon_core.common.errors import ParameterError
from platoon_core.model.control import LocalGains, places
from platoon_core.model.dynamics import Dynamics
from platoon_core.model.laws.base import Law, NeighbourState, StringState, VehicleControl, predecessors
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.topologies import Topology

Number = TypeVar("Number", float, FloatArray)

#: The topologies whose edges all point to predecessors: where a time headway is defined.
PREDECESSOR_TYPE = ("pf", "r-pf")


def edge_term(kp: float, kv: float, gap: Number, rate: Number, headways: Number, v: Number, a: Number) -> Number:
    """One edge's term, kp (gap - headways v) + kv (rate - headways a): one expression for a vehicle and the string."""
    return kp * (gap - headways * v) + kv * (rate - headways * a)


@dataclass(frozen=True, kw_only=True)
class Linear(Law):
    """``linear:kp=,kv=,h=``: the gains kp [1/s^2] > 0 and kv [1/s] >= 0, the time headway h [s] >= 0."""

    kind = "linear"
    topologies = ("pf", "bd", "plf", "bdl", "tpf", "r-pf", "graph")

    kp: float = 1.0
    kv: float = 2.0
    h: float = 0.0

    def __post_init__(self) -> None:
        if not self.kp > 0:
            self._refuse(f"kp must be > 0, got {self.kp}")
        if not self.kv >= 0:
            self._refuse(f"kv must be >= 0, got {self.kv}")
        if not self.h >= 0:
            self._refuse(f"h must be >= 0 s, got {self.h}")

    def check_model(self, dynamics: Dynamics, topology: Topology) -> None:
        if self.h and topology.kind not in PREDECESSOR_TYPE:
            kinds = ", ".join(PREDECESSOR_TYPE)
            self._refuse(f"a time headway h > 0 needs a predecessor-type --topology ({kinds}), not {topology.spec}", "topology")
        if self.h and "acceleration" not in dynamics.states:
            why = f"a time headway h > 0 reads the vehicle's acceleration, a state of --dynamics lag, not of {dynamics.spec}"
            self._refuse(why, "dynamics")

    def gaps(self, params: PlatoonParams, speed: float) -> FloatArray:
        return np.asarray(params.spacing + self.h * speed, dtype=float)

    def string_control(self, params: PlatoonParams, topology: Topology, state: StringState) -> tuple[FloatArray, FloatArray]:
        N = params.N
        x0 = state.leader[0]
        x, v, a = state.position, state.velocity, state.acceleration
        formation, table, index = places(params), topology.table(N), np.arange(1, N + 1)
        heard = state.hearing(table)  # a neighbour next to it is sensed; any other one's state comes over the link
        total: FloatArray = np.zeros(N)
        for slot in range(table.vehicle.shape[1]):
            j, present = table.vehicle[:, slot], table.present[:, slot]
            xj, vj = heard.position[:, slot], heard.velocity[:, slot]
            gap = xj - x - (formation[j] - formation[1:])
            headways = np.where(j < index, index - j, 0) * self.h
            term = edge_term(self.kp, self.kv, gap, vj - v, headways, v, a)
            total = term if slot == 0 else cast(FloatArray, np.where(present, total + term, total))
        return params.m * total, predecessors(x0, x) - x - params.spacing - self.h * v

    def vehicle_form(self, gains: LocalGains, index: int, neighbours: tuple[int, ...], dt: float) -> VehicleControl:
        if len(gains.neighbour_places) != len(neighbours):
            raise ParameterError(
                "neighbour_places", f"must hold the place of each of the {len(neighbours)} vehicles read, got {len(gains.neighbour_places)}"
            )
        kp, kv, h, m, spacing = self.kp, self.kv, self.h, gains.m, gains.spacing
        desired = [place - gains.place for place in gains.neighbour_places]
        headways = [(index - j if j < index else 0) * h for j in neighbours]
        edges = list(zip(desired, headways, strict=True))

        def control(x: float, v: float, a: float, states: Sequence[NeighbourState]) -> tuple[float, float]:
            total = 0.0
            for slot, (state, (distance, headway)) in enumerate(zip(states, edges, strict=True)):
                term = edge_term(kp, kv, state.position - x - distance, state.velocity - v, headway, v, a)
                total = term if slot == 0 else total + term
            return m * total, states[0].position - x - spacing - h * v

        return control
