"""How a run's spacing error propagates along the string, measured, beside what the theory predicts.

Per vehicle, the L2 norm (sqrt of the integral of e_i^2) and the L-infinity norm (max |e_i|) of its spacing error
(the law's own, as the run recorded it), and their ratios vehicle to predecessor and head to tail. Where the run
is a predecessor-following string of one vehicle model whose Gamma the theory gives
(:mod:`platoon_core.model.string_stability`), its peak ||Gamma||_inf stands beside the measured ratios: the L2
ratio of any vehicle to its predecessor is at most that peak. Over any topology, the theory's head-to-tail gain
||E_N / E_1||_inf of the run's own string (its parameters, its link's delay K dt) bounds the measured head-to-tail
ratio of a run driven by its leader alone.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from platoon_core.common.errors import ParameterError
from platoon_core.model.params import FloatArray
from platoon_core.model.string_stability import head_to_tail, peak, string_transfer
from platoon_core.model.trajectory import Trajectory
from platoon_core.run.config import RunConfig


def theory_peak(config: RunConfig, delay: float = 0.0) -> float | None:
    """||Gamma||_inf of the run's law and vehicle model from predecessor to vehicle, what is received ``delay`` [s]
    late, where the theory has it: a ``pf`` run of one vehicle model (None otherwise, as for a per-vehicle list of
    time constants). The theory is of the linear loop: a model with actuator limits has none."""
    if config.topology.kind != "pf" or config.dynamics.limited:
        return None
    try:
        model = config.dynamics.of_vehicle(1)
        if any(config.dynamics.of_vehicle(i) != model for i in range(2, config.params.N + 1)):
            return None
        return peak(string_transfer(config.law, model, delay)).gain
    except (ParameterError, ValueError):
        return None


#: The longest string whose head-to-tail gain an analysis computes (600 sparse solves: 0.1 s at N = 20, 6 s at 1000).
MAX_HEAD_TO_TAIL = 200


def theory_head_to_tail(config: RunConfig) -> float | None:
    """sup |E_N / E_1 (j w)| of the run's string, what it receives K dt late: over the run's topology for a law
    without a state of its own, Gamma^(N-1) over ``pf`` for one with it (Ploeg's). None where the theory has none
    (N < 2 or beyond :data:`MAX_HEAD_TO_TAIL`, a law that reads what its model has no state for) or where it is the
    paper's own (its law on its vehicles: the analysis's energy and bound), or a model with actuator limits (the
    theory is of the linear loop)."""
    N, delay = config.params.N, config.delay_steps * config.dt
    if not 2 <= N <= MAX_HEAD_TO_TAIL or config.paper_model or config.dynamics.limited:
        return None
    try:
        if config.law.time_invariant:
            return head_to_tail(config.params, config.law, config.dynamics, config.topology, delay, spacing=True).gain
        gamma = theory_peak(config, delay)
        return None if gamma is None else gamma ** (N - 1)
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
    with np.errstate(all="ignore"):  # NaN: a vehicle outside the platoon, which adds nothing
        l2 = np.sqrt(np.nansum(errors**2, axis=0) * dt) if errors.size else np.zeros(config.vehicles)
        linf = np.nanmax(np.abs(errors), axis=0, initial=0.0) if errors.size else np.zeros(config.vehicles)
    if config.roster is not None:  # the string has no fixed order to propagate along, nor a theory of its own
        none = dict.fromkeys(
            ("l2_ratios", "linf_ratios", "max_l2_ratio", "head_to_tail_l2", "head_to_tail_linf", "gamma_hinf", "head_to_tail_theory")
        )
        return {"spacing_error_l2": [_finite(x) for x in l2], "spacing_error_linf": [_finite(x) for x in linf], **none}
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
            "gamma_hinf": theory_peak(config, config.delay_steps * config.dt),
            "head_to_tail_theory": theory_head_to_tail(config),
        }
