"""What a run's links gave its vehicles, from the recorded states: how old the samples its laws used were, and how
long and how often the vehicles drove by their fallback law (:mod:`platoon_core.model.fallback`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from platoon_core.model.trajectory import Trajectory


def link_metrics(trajectory: Trajectory) -> dict[str, Any]:
    """The oldest sample used [s]; the share of vehicle-steps on the fallback law, the switches to it and back, and
    the vehicles that switched. None where the run does not say (perfect links; no fallback)."""
    age, fallen = trajectory.link_age, trajectory.fallback
    result: dict[str, Any] = {"max_link_age": float(age.max()) if age is not None and age.size else None}
    if fallen is None or not fallen.size:
        return result | dict.fromkeys(("fallback_share", "fallback_switches", "fallback_vehicles"))
    switches = np.abs(np.diff(fallen.astype(np.int64), axis=0, prepend=0)).sum(axis=0)  # it starts on its own law
    return result | {
        "fallback_share": float(fallen.mean()),
        "fallback_switches": int(switches.sum()),
        "fallback_vehicles": [int(i) + 1 for i in np.flatnonzero(switches)],
    }
