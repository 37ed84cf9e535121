"""Per-run metrics of the paper's Section "Examples and simulations", from a trajectory.

Every metric is computed from the recorded states alone (a bag from the
distributed platoon or from the reference simulator), so that both engines are
judged by the same code.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from platoon_core.model.params import FloatArray
from platoon_core.model.trajectory import Trajectory
from platoon_core.run.config import RunConfig
from platoon_core.study.links import link_metrics
from platoon_core.study.metrics import summary
from platoon_core.study.propagation import propagation
from platoon_core.study.safety import safety

#: |Delta_i| and |v_i - v0| below this [m, m/s] count as converged.
DEFAULT_THRESHOLD = 0.01


def convergence_time(time: FloatArray, errors: FloatArray, threshold: float = DEFAULT_THRESHOLD) -> float:
    """The first time after which every |error| stays <= threshold; inf if the last sample is still above it.

    ``errors`` has one row per sample of ``time`` (any number of columns).
    """
    above = np.flatnonzero((np.abs(errors) > threshold).any(axis=1))
    if above.size == 0:
        return float(time[0])
    if above[-1] == len(time) - 1:
        return math.inf
    return float(time[above[-1] + 1])


def total_error(time: FloatArray, spacing_error: FloatArray, velocity_error: FloatArray) -> float:
    """sum_i int (Delta_i^2 + (v_i - v0)^2) dt, by the trapezoidal rule over the recorded samples."""
    integrand = np.nansum(spacing_error**2, axis=1) + np.nansum(velocity_error**2, axis=1)  # NaN: not in the platoon
    return float(np.trapezoid(integrand, time))  # numpy's: scipy.integrate costs every launcher 0.5 s to import


def scenario(config: RunConfig) -> str:
    """Leader and disturbance of a run, as the grouping key of a scaling study; the law, the vehicle model and the
    topology first where they are not the paper's (runs of different laws are never fitted together)."""
    inputs = f"{config.leader.spec} / {config.disturbance.spec}"
    if config.paper_model:
        return inputs
    own = config.topology == config.law.default_topology()
    return f"{config.law.spec}{'' if own else f' over {config.topology.spec}'} on {config.dynamics.spec} / {inputs}"


def run_metrics(config: RunConfig, trajectory: Trajectory, status: str, threshold: float = DEFAULT_THRESHOLD) -> dict[str, Any]:
    """The metrics of one run (JSON-ready: inf and NaN become None).

    The spacing errors are the law's own (the paper's Delta_i; a time-headway law's e_i, as recorded). The paper's
    energy, its bound and sigma_min are about the paper's law on its vehicles: for any other, they are None.
    """
    p = config.params
    t = trajectory.complete_prefix()
    base = summary(t)
    if config.paper_model:
        time, spacing, velocity = t.time, t.spacing_errors_at_states(), t.velocity_errors()
    else:  # the law's errors at t_k, k < K, as the run recorded them
        time, spacing, velocity = t.time[:-1], t.spacing_error, t.velocity_errors()[:-1]
        base |= dict.fromkeys(("h_max", "sigma_min", "energy_bound", "bound_held"))
        base["max_abs_spacing_error"] = float(np.nanmax(np.abs(spacing))) if spacing.size else None
    metrics: dict[str, Any] = {
        "name": config.name,
        "run_id": config.run_id,
        "status": status,
        "N": p.N,
        "hp": p.hp,
        "hd": p.hd,
        "law": str(config.law.spec),
        "dynamics": str(config.dynamics.spec),
        "topology": str(config.topology.spec),
        "scenario": scenario(config),
        "mode": str(config.mode),
        "dt": config.dt,
        "steps": t.num_steps,
        "threshold": threshold,
        "h_max": base["h_max"],
        "h_kind": "H_Delta" if p.hd != 0.0 else "H",
        "max_spacing_error": float(np.nanmax(spacing)) if spacing.size else None,
        "manoeuvres": None if config.roster is None else str(config.roster),
        "max_abs_spacing_error": base["max_abs_spacing_error"],
        "max_control_effort": base["max_abs_control_force"],
        "convergence_time": convergence_time(time, np.hstack((spacing, velocity)), threshold),
        "total_error": total_error(time, spacing, velocity),
        "sigma_min": base["sigma_min"],
        "inverse_sigma_min": 1.0 / base["sigma_min"] if base["sigma_min"] else None,
        "disturbance_energy": base["disturbance_energy"],
        "energy_bound": base["energy_bound"],
        "bound_held": base["bound_held"],
        "propagation": propagation(config, t),
    }
    safe = safety(t)  # None for a formation at zero gaps (the paper's relative coordinates)
    metrics |= {"min_gap": safe and safe["min_gap"], "min_time_to_collision": safe and safe["min_time_to_collision"]}
    metrics |= {"collisions": safe and len(safe["collisions"]), "safety": safe}
    metrics |= {"links": str(config.links), "fallback": None if config.fallback is None else str(config.fallback), **link_metrics(t)}
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in metrics.items()}
