"""How a run's spacing error propagates along the string, measured, beside what the theory predicts.

Per vehicle, the L2 norm (sqrt of the integral of e_i^2) and the L-infinity norm (max |e_i|) of its spacing error
(the law's own, as the run recorded it), and their ratios vehicle to predecessor and head to tail. Where the run
is a predecessor-following string of one vehicle model whose Gamma the theory gives
(:mod:`platoon_core.model.string_stability`), its peak ||Gamma||_inf stands beside the measured ratios: the L2
ratio of any vehicle to its predecessor is at most that peak.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from platoon_core.common.errors import ParameterError
from platoon_core.model.params import FloatArray
from platoon_core.model.string_stability import peak, string_transfer
from platoon_core.model.trajectory import Trajectory
from platoon_core.run.config import RunConfig


def theory_peak(config: RunConfig) -> float | None:
    """||Gamma||_inf of the run's law and vehicle model from predecessor to vehicle, where the theory has it: a
    ``pf`` run of one vehicle model (None otherwise, as for a per-vehicle list of time constants)."""
    if config.topology.kind != "pf":
        return None
    try:
        model = config.dynamics.of_vehicle(1)
        if any(config.dynamics.of_vehicle(i) != model for i in range(2, config.params.N + 1)):
            return None
        return peak(string_transfer(config.law, model)).gain
    except (ParameterError, ValueError):
        return None


def _finite(value: float) -> float | None:
    """A value as JSON takes it: None for what is not finite (a diverged run)."""
    return float(value) if math.isfinite(value) else None


def _ratios(norms: FloatArray) -> list[float | None]:
    return [_finite(b / a) if a > 0 else None for a, b in itertools.pairwise(norms)]


def propagation(config: RunConfig, trajectory: Trajectory) -> dict[str, Any]:
    """The run's spacing-error norms per vehicle, their ratios along the string, and the theory's peak (JSON-ready)."""
    errors, dt = trajectory.spacing_error, trajectory.dt
    with np.errstate(all="ignore"):
        l2 = np.sqrt((errors**2).sum(axis=0) * dt) if errors.size else np.zeros(config.params.N)
        linf = np.abs(errors).max(axis=0) if errors.size else np.zeros(config.params.N)
    l2_ratios = _ratios(l2)
    finite = [r for r in l2_ratios if r is not None]
    with np.errstate(all="ignore"):  # a diverged run's norms overflow: None, not a warning
        return {
            "spacing_error_l2": [_finite(x) for x in l2],
            "spacing_error_linf": [_finite(x) for x in linf],
            "l2_ratios": l2_ratios,
            "linf_ratios": _ratios(linf),
            "max_l2_ratio": max(finite) if finite else None,
            "head_to_tail_l2": _finite(l2[-1] / l2[0]) if l2[0] > 0 else None,
            "head_to_tail_linf": _finite(linf[-1] / linf[0]) if linf[0] > 0 else None,
            "gamma_hinf": theory_peak(config),
        }
