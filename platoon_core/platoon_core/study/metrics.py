"""Per-run metrics computed from a trajectory (the analysis builds on these)."""

from __future__ import annotations

from typing import Any

import numpy as np

from platoon_core.model.matrices import hamiltonian
from platoon_core.model.theory import energy_bound, sigma_min, sigma_min_scaled
from platoon_core.model.trajectory import Trajectory


def summary(trajectory: Trajectory) -> dict[str, Any]:
    """max |Delta|, max |F|, H_max (H_Delta where hd != 0) and the theory's sigma_min and bound."""
    p = trajectory.params
    spacing = trajectory.spacing_errors_at_states()
    if trajectory.roster is not None:  # the energy, sigma_min and the bound are a fixed string's: none of them applies
        return {
            "max_abs_spacing_error": float(np.nanmax(np.abs(spacing))),
            "max_abs_control_force": float(np.nanmax(np.abs(trajectory.force))) if trajectory.force.size else 0.0,
            **dict.fromkeys(("h_max", "sigma_min", "energy_bound"), float("nan")),
            "disturbance_energy": float(np.nansum(trajectory.disturbance**2) * trajectory.dt),
            "bound_held": None,
        }
    valid = np.isfinite(spacing).all(axis=1) & np.isfinite(trajectory.velocity).all(axis=1)
    h = hamiltonian(p, trajectory.velocity_errors()[valid], spacing[valid])
    disturbance_energy = float(np.nansum(trajectory.disturbance**2) * trajectory.dt)
    sigma = sigma_min(p) if p.hd == 0.0 or not -1 < p.hd < 1 else sigma_min_scaled(p)
    h0 = float(h[0]) if h.size else float("nan")
    bound = energy_bound(p, disturbance_energy, h0, sigma) if (p.hd == 0.0 or -1 < p.hd < 1) else float("nan")
    h_max = float(np.max(h)) if h.size else float("nan")
    return {
        "max_abs_spacing_error": float(np.nanmax(np.abs(spacing))),
        "max_abs_control_force": float(np.nanmax(np.abs(trajectory.force))) if trajectory.force.size else 0.0,
        "h_max": h_max,
        "sigma_min": sigma,
        "disturbance_energy": disturbance_energy,
        "energy_bound": bound,
        "bound_held": bool(h_max <= bound * (1 + 1e-9)) if np.isfinite(bound) else None,
    }


def diagnostic_totals(reports: dict[str, dict[str, str]]) -> dict[str, float]:
    """Sum (counts), maximum (``max_*``), minimum (``min_*``, ``first_*``) and mean (``mean_*``) of the vehicles' last
    diagnostics."""
    totals: dict[str, float] = {"vehicles": float(len(reports))}
    count = max(len(reports), 1)
    for values in reports.values():
        for key, text in values.items():
            try:
                value = float(text)
            except ValueError:
                continue
            if key.startswith("max_"):
                totals[key] = max(totals.get(key, value), value)
            elif key.startswith(("min_", "first_")):
                totals[key] = min(totals.get(key, value), value)
            elif key.startswith("mean_"):
                totals[key] = totals.get(key, 0.0) + value / count
            elif key not in ("step", "num_steps", "sequence", "tag"):  # a report's number and tag are not counts
                totals[key] = totals.get(key, 0.0) + value
    return totals
