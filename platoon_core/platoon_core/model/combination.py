"""A run's law, vehicle model and topology, together: each parsed, and each checked against the others and the
string's length, once for every place that builds a run (its config, a vehicle node's parameters, the theory)."""

from __future__ import annotations

from typing import NamedTuple

from platoon_core.model.dynamics import Dynamics, parse_dynamics
from platoon_core.model.laws import Law, parse_law
from platoon_core.model.topologies import Topology, parse_topology


class Combination(NamedTuple):
    law: Law
    dynamics: Dynamics
    topology: Topology


def combine(law: str, dynamics: str, topology: str | None, num_vehicles: int) -> Combination:
    """The plug-ins of a run of ``num_vehicles``: ``topology`` None (or "") is the law's own. A ParameterError names
    the flag: a topology the law does not run on, one in which a vehicle does not reach the leader, a per-vehicle
    list of another length, or a model the law cannot run on."""
    chosen = parse_law(law)
    wiring = parse_topology(topology) if topology else chosen.default_topology()
    chosen.check_topology(wiring)
    wiring.check(num_vehicles)
    model = parse_dynamics(dynamics)
    model.check(num_vehicles)
    chosen.check_model(model, wiring)
    return Combination(chosen, model, wiring)
