"""Leader and disturbance scenarios, shared by the reference simulator and the supervisor node.

A scenario is written like ``step:speed=1,time=0`` (kind, colon, comma-separated key=value options, see
:mod:`platoon_core.model.spec`); each kind is a small class with its options as typed fields (:mod:`.leaders`,
:mod:`.disturbances`, and ``bag:RUN_DIR`` in :mod:`.recorded`). :func:`parse_leader` and
:func:`parse_disturbance` check a written scenario and build it; the canonical spelling, ``str(profile.spec)``,
is what runs record.
"""

from __future__ import annotations

from platoon_core.model.params import PlatoonParams
from platoon_core.model.spec import BAG, OPTION_LIMIT, Spec, parse_spec
from platoon_core.scenarios.disturbances import DISTURBANCE_KINDS, DISTURBANCES, GRAMIAN_MEMORY, DisturbanceProfile, StateFn
from platoon_core.scenarios.leaders import LEADER_KINDS, LEADERS, LeaderProfile
from platoon_core.scenarios.recorded import RecordedDisturbance, RecordedInputs, RecordedLeader, check_recorded, recorded_inputs

__all__ = [
    "BAG",
    "DISTURBANCES",
    "DISTURBANCE_KINDS",
    "GRAMIAN_MEMORY",
    "LEADERS",
    "LEADER_KINDS",
    "OPTION_LIMIT",
    "DisturbanceProfile",
    "LeaderProfile",
    "RecordedInputs",
    "Spec",
    "StateFn",
    "check_recorded",
    "parse_disturbance",
    "parse_leader",
    "parse_spec",
    "recorded_inputs",
]


def parse_leader(text: str) -> LeaderProfile:
    """Check a ``--leader`` value such as ``step:speed=1`` and build its profile."""
    spec = parse_spec("leader", text, LEADER_KINDS)
    return RecordedLeader.from_spec(spec) if spec.kind == BAG else LEADERS[spec.kind].from_spec(spec)


def parse_disturbance(text: str, params: PlatoonParams, dt: float, num_steps: int, seed: int = 0) -> DisturbanceProfile:
    """Check a ``--disturbance`` value such as ``pulse:vehicle=3,force=1`` and build its profile (tables on first use)."""
    spec = parse_spec("disturbance", text, DISTURBANCE_KINDS)
    kind = RecordedDisturbance if spec.kind == BAG else DISTURBANCES[spec.kind]
    return kind.from_spec(spec, params, dt, num_steps, seed)
