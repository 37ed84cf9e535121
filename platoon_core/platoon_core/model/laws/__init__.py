"""Control laws as plug-ins: one class per kind (one file each), parsed from ``--law kind:key=value,...``.

:mod:`.base` says what a law is; :data:`LAWS` is the registry. ``bidirectional`` (the paper's law) is the default.
"""

from __future__ import annotations

from platoon_core.model.laws.acc import Acc
from platoon_core.model.laws.base import Heard, Law, NeighbourState, StringControl, StringState, VehicleControl, gather, received, sees
from platoon_core.model.laws.bidirectional import Bidirectional
from platoon_core.model.laws.linear import Linear
from platoon_core.model.laws.path import PathCacc
from platoon_core.model.laws.ploeg import Ploeg
from platoon_core.model.spec import parse_written

__all__ = [
    "DEFAULT_LAW",
    "LAWS",
    "Acc",
    "Bidirectional",
    "Heard",
    "Law",
    "Linear",
    "NeighbourState",
    "PathCacc",
    "Ploeg",
    "StringControl",
    "StringState",
    "VehicleControl",
    "gather",
    "parse_law",
    "received",
    "sees",
]

#: Every law, by its kind.
LAWS: dict[str, type[Law]] = {law.kind: law for law in (Bidirectional, Acc, Linear, PathCacc, Ploeg)}
DEFAULT_LAW = Bidirectional.kind


def parse_law(text: str) -> Law:
    """Check a ``--law`` value such as ``acc:h=1.2,lambda=0.5`` and build the law (a ParameterError names --law)."""
    return parse_written("law", text, LAWS, what="law")
