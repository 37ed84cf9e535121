"""Several runs side by side (``analyze.py A B C --compare``): laws, models and topologies under the same inputs.

One row a run: what ran, the largest spacing error, how the error's L2 norm grows from vehicle to vehicle and
from head to tail, and the theory's ||Gamma||_inf and head-to-tail gain beside the measured ratios where the theory
has them (:mod:`platoon_core.study.propagation`); one figure of each run's L2 norm against the vehicle index.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from platoon_core.common.paths import write_text_atomic
from platoon_core.study import figures

Rows = Sequence[Mapping[str, Any]]

#: The comparison's columns: (metrics key or propagation key, header).
COLUMNS = (
    ("name", "run"),
    ("law", "law"),
    ("dynamics", "vehicle model"),
    ("topology", "topology"),
    ("scenario", "inputs"),
    ("max_abs_spacing_error", "max |e| [m]"),
    ("max_l2_ratio", "max ‖e_i‖₂ / ‖e_i−1‖₂"),
    ("gamma_hinf", "theory ‖Γ‖∞"),
    ("head_to_tail_l2", "‖e_N‖₂ / ‖e_1‖₂"),
    ("head_to_tail_theory", "theory ‖E_N / E_1‖∞"),
    ("min_gap", "min gap [m]"),
    ("min_time_to_collision", "min TTC [s]"),
    ("collisions", "collisions"),
    ("max_link_age", "max link age [s]"),
    ("fallback_share", "on fallback"),
)


def cell(row: Mapping[str, Any], key: str) -> str:
    value = row.get(key, row.get("propagation", {}).get(key))
    if value is None:
        return "—"
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def table(rows: Rows) -> str:
    """The comparison as a Markdown table."""
    lines = ["| " + " | ".join(header for _, header in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(cell(row, key) for key, _ in COLUMNS) + " |" for row in rows]
    return "\n".join(lines)


def l2_along_the_string(rows: Rows, path: Path) -> Path:
    """Each run's spacing-error L2 norm against the vehicle index (log scale)."""
    plt = figures.pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for row in rows:
        norms = row["propagation"]["spacing_error_l2"]
        ax.semilogy(range(1, len(norms) + 1), norms, "o-", markersize=3, label=f"{row['name']}: {row['law']} / {row['topology']}")
    ax.set(xlabel="vehicle i", ylabel="‖e_i‖₂ [m·s^½]", title="the spacing error along the string")
    ax.legend(fontsize=7)
    return figures.save(fig, path)


def write_comparison(rows: Rows, out: Path) -> Path:
    """compare.md and compare_l2.png in ``out``; the Markdown's path."""
    out.mkdir(parents=True, exist_ok=True)
    figure = l2_along_the_string(rows, out / "compare_l2.png")
    notes = (
        "Each run's spacing error is its law's own. The measured ratio of a vehicle's L2 norm to its predecessor's "
        "is at most the theory's ‖Γ‖∞ where the theory has one (a predecessor-following string of one vehicle model); "
        "over any topology, the head-to-tail ratio of a run its leader alone drives is at most the theory's ‖E_N / E_1‖∞ "
        "of the run's own string. The theory is of the linear loop: a run whose vehicle model has actuator limits has "
        "none. The gap is x_i−1 − x_i (the leader's position for vehicle 1; vehicles are points), the time to collision "
        "the gap over the closing speed, and a collision a gap at or below 0."
    )
    text = f"# Runs compared\n\n{table(rows)}\n\n{notes}\n\n![the spacing error along the string]({figure.name})\n"
    write_text_atomic(out / "compare.md", text)
    return out / "compare.md"
