"""The report's figures (matplotlib, PNG), with labelled axes in SI units and the paper's log scales."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from platoon_core.common.paths import replaced_whole
from platoon_core.model.params import FloatArray
from platoon_core.model.trajectory import Trajectory
from platoon_core.study.scaling import Fit

Rows = Sequence[Mapping[str, Any]]


def pyplot() -> Any:
    """matplotlib on the Agg backend; imported here, as only the figure commands need it (0.69 s to import)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _series(rows: Rows, key: str) -> tuple[np.ndarray, np.ndarray]:
    """(N, value) of the rows with a positive value (every figure here has a log scale), by N."""
    ordered = sorted((r for r in rows if r.get(key) is not None and r[key] > 0), key=lambda r: r["N"])
    return np.array([r["N"] for r in ordered], dtype=float), np.array([r[key] for r in ordered], dtype=float)


def save(fig: Any, path: Path) -> Path:
    """Grid lines, a tight layout, 110 dpi; the figure is closed."""
    for ax in fig.axes:
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    with replaced_whole(path) as temporary:  # two analyses into one --out leave whole figures
        fig.savefig(temporary, dpi=110)
    pyplot().close(fig)
    return path


def metric_vs_n(
    groups: Mapping[str, Rows], key: str, ylabel: str, path: Path, logx: bool = True, fits: Mapping[str, Fit] | None = None
) -> Path:
    """One metric against N, a line per configuration, with the chosen fit dashed."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    drawn = False
    for label, rows in groups.items():
        N, y = _series(rows, key)
        if not N.size:  # no run of it has the metric (another law's energy) or a value > 0
            continue
        drawn = True
        (line,) = ax.plot(N, y, "o-", label=label)
        if fits and label in fits:
            grid = np.linspace(N.min(), N.max(), 100)
            ax.plot(grid, fits[label](grid), "--", color=line.get_color(), alpha=0.7)
    if drawn:
        ax.set_yscale("log")
        if logx:
            ax.set_xscale("log")
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no run has a value > 0", transform=ax.transAxes, ha="center", va="center")
    ax.set(xlabel="N (vehicles)", ylabel=ylabel)
    return save(fig, path)


def h_max_with_bound(groups: Mapping[str, Rows], path: Path) -> Path:
    """H_max against N with the paper's bound H(0) + ||d||² / (2 sigma_min) dashed: a panel per (hp, hd).

    Runs driven by a disturbance are shown where there are any (the paper's figure); the leader-step
    runs only when nothing else is there.
    """
    plt = pyplot()
    rows = [r for group in groups.values() for r in group]
    disturbed = [r for r in rows if not str(r.get("scenario", "")).endswith("/ none")]
    rows = disturbed or rows
    configurations = sorted({(r["hp"], r["hd"]) for r in rows})
    fig, axes = plt.subplots(1, max(len(configurations), 1), figsize=(5 * max(len(configurations), 1), 4), squeeze=False)
    for ax, (hp, hd) in zip(axes[0], configurations):
        mine = [r for r in rows if (r["hp"], r["hd"]) == (hp, hd)]
        for scenario in sorted({r["scenario"] for r in mine}):
            N, h = _series([r for r in mine if r["scenario"] == scenario], "h_max")
            ax.loglog(N, h, "o-", label=scenario.split(" / ")[-1])
        Nb, bound = _series(sorted(mine, key=lambda r: r["N"]), "energy_bound")
        ax.loglog(Nb, bound, "k--", label="bound")
        ax.set(xlabel="N (vehicles)", ylabel="max_t H(t) [J]", title=f"hp = {hp:g}, hd = {hd:g}")
        ax.legend(fontsize=8)
    if not configurations:
        axes[0][0].text(0.5, 0.5, "no finite values", ha="center", va="center", transform=axes[0][0].transAxes)
    return save(fig, path)


OTHER_QUANTITIES = (
    ("max_spacing_error", "max overshoot max Δ_i [m]", False),
    ("max_control_effort", "max control effort max |F_i| [N]", False),  # the paper's max F_i, of a step from rest
    ("convergence_time", "convergence time [s]", True),
    ("total_error", "total error Σ∫Δ² + (v − v0)² dt [m² s]", True),
)


def other_quantities(groups: Mapping[str, Rows], path: Path) -> Path:
    """The paper's four panels: a) b) semilogarithmic, c) d) logarithmic.

    The paper draws them for the leader's step; those runs are shown where there are any.
    """
    plt = pyplot()
    stepped = {label: rows for label, rows in groups.items() if rows and str(rows[0].get("scenario", "")).endswith("/ none")}
    groups = stepped or groups
    fig, axes = plt.subplots(2, 2, figsize=(9, 7))
    for ax, (key, ylabel, logx) in zip(axes.flat, OTHER_QUANTITIES):
        plotted = 0
        for label, rows in groups.items():
            N, y = _series(rows, key)
            ax.plot(N, y, "o-", label=label)
            plotted += len(N)
        if plotted:
            ax.set_yscale("log")
            if logx:
                ax.set_xscale("log")
        else:  # e.g. no run converged within its duration
            ax.text(0.5, 0.5, "no finite values", ha="center", va="center", transform=ax.transAxes)
        ax.set(xlabel="N (vehicles)", ylabel=ylabel)
    axes.flat[0].legend(fontsize=7)
    return save(fig, path)


#: Time bins of a response figure's curves: two points a bin (its extremes) draw every curve as its full series would
#: at the figure's width (a panel is about 500 pixels wide), from a series of any length.
RESPONSE_BINS = 1000


class ResponseSeries(NamedTuple):
    """What the response figure draws of a run: momentum m_i v_i and spacing error Δ_i over time, each vehicle's curve
    reduced to the extremes of each of :data:`RESPONSE_BINS` time bins (small enough to keep beside the run)."""

    time: FloatArray  # (P,)
    momentum: FloatArray  # (P, N)
    spacing: FloatArray  # (P, N)

    @classmethod
    def of(cls, trajectory: Trajectory) -> ResponseSeries:
        time, momentum, spacing = trajectory.time, trajectory.velocity * trajectory.params.m, trajectory.spacing_errors_at_states()
        if len(time) <= 2 * RESPONSE_BINS:
            return cls(time, momentum, spacing)
        edges = np.linspace(0, len(time), RESPONSE_BINS + 1).astype(int)
        pairs = np.column_stack((time[edges[:-1]], time[edges[1:] - 1])).ravel()
        return cls(pairs, _extremes(momentum, edges), _extremes(spacing, edges))


def _extremes(values: FloatArray, edges: np.ndarray) -> FloatArray:
    """Each column's smallest and largest value in each bin [edges[b], edges[b+1]), in the order they occur."""
    low, high = np.minimum.reduceat(values, edges[:-1]), np.maximum.reduceat(values, edges[:-1])
    first_low = np.stack([np.argmin(values[a:b], axis=0) < np.argmax(values[a:b], axis=0) for a, b in itertools.pairwise(edges)])
    ordered = np.stack((np.where(first_low, low, high), np.where(first_low, high, low)), axis=1)  # (bins, 2, N)
    return ordered.reshape(-1, values.shape[1])


def time_response(runs: Mapping[str, ResponseSeries], path: Path) -> Path:
    """Momentum m_i v_i and spacing error Δ_i of every vehicle over time, a row per configuration."""
    plt = pyplot()
    fig, axes = plt.subplots(len(runs), 2, figsize=(10, 3.2 * len(runs)), squeeze=False)
    for (label, series), (ax_p, ax_d) in zip(runs.items(), axes):
        N = series.momentum.shape[1]
        colors = plt.cm.viridis(np.linspace(0, 1, N))
        for i in range(N):
            ax_p.plot(series.time, series.momentum[:, i], color=colors[i], lw=0.6)
            ax_d.plot(series.time, series.spacing[:, i], color=colors[i], lw=0.6)
        ax_p.set(xlabel="t [s]", ylabel="momentum p_i [kg m/s]", title=f"{label}: momentum")
        ax_d.set(xlabel="t [s]", ylabel="spacing error Δ_i [m]", title=f"{label}: spacing error")
    return save(fig, path)
