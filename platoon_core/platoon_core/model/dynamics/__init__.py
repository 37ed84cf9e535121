"""Vehicle models as plug-ins: one class per kind (one file each), parsed from ``--dynamics kind:key=value,...``.

:mod:`.base` says what a model is; :data:`DYNAMICS` is the registry. ``double-integrator`` (the paper's) is the default.
"""

from __future__ import annotations

from platoon_core.model.dynamics.base import Dynamics, VehicleStates
from platoon_core.model.dynamics.double_integrator import DoubleIntegrator
from platoon_core.model.dynamics.lag import Lag
from platoon_core.model.spec import parse_written

__all__ = ["DEFAULT_DYNAMICS", "DYNAMICS", "DoubleIntegrator", "Dynamics", "Lag", "VehicleStates", "parse_dynamics"]

#: Every vehicle model, by its kind.
DYNAMICS: dict[str, type[Dynamics]] = {model.kind: model for model in (DoubleIntegrator, Lag)}
DEFAULT_DYNAMICS = DoubleIntegrator.kind


def parse_dynamics(text: str) -> Dynamics:
    """Check a ``--dynamics`` value such as ``lag:tau=0.5`` and build the model (a ParameterError names --dynamics)."""
    return parse_written("dynamics", text, DYNAMICS, what="vehicle model")
