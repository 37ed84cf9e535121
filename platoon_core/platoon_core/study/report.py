"""The scaling study: runs grouped by (hp, hd, scenario), fitted against N, written as Markdown and HTML."""

from __future__ import annotations

import html
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from platoon_core.common.paths import write_text_atomic
from platoon_core.study import figures
from platoon_core.study.scaling import Fit, best_fit, growth, predicted_region

#: Metrics fitted against N, with their labels in the report.
SCALING_METRICS = {
    "inverse_sigma_min": "1 / σ_min (the bound's scaling factor)",
    "h_max": "H_max [J]",
    "max_spacing_error": "max overshoot [m]",
    "max_control_effort": "max control effort [N]",
    "convergence_time": "convergence time [s]",
    "total_error": "total error [m² s]",
}


@dataclass
class GroupResult:
    """One configuration (hp, hd, scenario) across N."""

    hp: float
    hd: float
    scenario: str
    rows: list[dict[str, Any]]
    fits: dict[str, tuple[Fit, Fit] | str]  # metric -> (chosen, rejected), or why there is no fit

    @property
    def label(self) -> str:
        return f"hp={self.hp:g}, hd={self.hd:g}"

    @property
    def stable_up_to(self) -> int | None:
        """Largest N that completed, if a larger one diverged (region E), else None."""
        diverged = [r["N"] for r in self.rows if r["status"] == "diverged"]
        if not diverged:
            return None
        stable = [r["N"] for r in self.rows if r["status"] == "completed" and r["N"] < min(diverged)]
        return max(stable) if stable else 0

    def observed(self, metric: str) -> str:
        fit = self.fits.get(metric)
        return growth(fit[0]) if isinstance(fit, tuple) else "n/a"


def study(rows: Sequence[Mapping[str, Any]]) -> list[GroupResult]:
    groups: dict[tuple[float, float, str], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["hp"], row["hd"], row["scenario"]), []).append(dict(row))
    results = []
    for (hp, hd, scenario), members in sorted(groups.items()):
        members.sort(key=lambda r: r["N"])
        fits: dict[str, tuple[Fit, Fit] | str] = {}
        completed = [r for r in members if r["status"] == "completed"]
        for metric in SCALING_METRICS:
            N = np.array([r["N"] for r in completed], dtype=float)
            y = np.array([math.nan if r.get(metric) is None else r[metric] for r in completed], dtype=float)
            try:
                fits[metric] = best_fit(N, y)
            except ValueError as error:
                fits[metric] = str(error)
        results.append(GroupResult(hp, hd, scenario, members, fits))
    return results


#: The metric that carries the paper's claim in each region: the bound's scaling factor where hd = 0
#: (regions A and B), the errors where the position coupling is asymmetric (C, D).
CLAIM_METRIC = {"A": "inverse_sigma_min", "B": "inverse_sigma_min", "C": "max_spacing_error", "D": "max_spacing_error"}


def _verdict(group: GroupResult) -> tuple[str, str, str]:
    """(region, what the paper claims there, what the runs show and whether it agrees)."""
    region, claim = predicted_region(group.hp, group.hd)
    if group.stable_up_to is not None:
        observed = f"unstable beyond N = {group.stable_up_to}"
        return region, claim, f"{observed} ({'agrees' if region == 'E' else 'differs'})"
    if region == "E":
        return region, claim, "stable for every N run (differs, or N_stab is beyond the runs)"
    metric = CLAIM_METRIC[region]
    observed = group.observed(metric)
    agrees = observed == claim.split(" ")[0]
    return region, claim, f"{SCALING_METRICS[metric].split(' (')[0]}: {observed} ({'agrees' if agrees else 'differs'})"


def figure_jobs(groups: list[GroupResult], out: Path) -> list[tuple[str, Callable[..., Path], tuple[Any, ...]]]:
    """The report's own figures as (title, function, arguments): each drawn by whoever maps over them."""
    by_label = {f"{g.label} ({g.scenario})": g.rows for g in groups}
    return [
        ("H_max vs N, with the bound", figures.h_max_with_bound, (by_label, out / "h_max.png")),
        ("Other quantities vs N", figures.other_quantities, (by_label, out / "other_quantities.png")),
        ("σ_min vs N", figures.metric_vs_n, (by_label, "sigma_min", "σ_min((B + hp|B|) R Bᵀ)", out / "sigma_min.png")),
    ]


#: The order of the report's figures (its text is the same whoever drew them, in whatever order).
FIGURE_ORDER = ("σ_min vs N", "H_max vs N, with the bound", "Other quantities vs N")


def write_report(groups: list[GroupResult], out: Path, criterion_note: str, pictures: Mapping[str, Path]) -> Path:
    """report.md and report.html with tables and the figures ``pictures`` (title -> file, drawn in ``out``), the
    report's own first in :data:`FIGURE_ORDER`."""
    out.mkdir(parents=True, exist_ok=True)
    pictures = {**{t: pictures[t] for t in FIGURE_ORDER if t in pictures}, **{t: p for t, p in pictures.items() if t not in FIGURE_ORDER}}
    short = {"inverse_sigma_min": "1/σ_min", "h_max": "H_max", "max_spacing_error": "overshoot", "max_control_effort": "effort"}
    short |= {"convergence_time": "t_conv", "total_error": "total error"}
    summary_rows = [["configuration", "scenario", "runs (N)", "region", "paper claims", "verdict", *short.values()]]
    for g in groups:
        region, claim, observed = _verdict(g)
        growths = [g.observed(metric) for metric in short]
        summary_rows.append([g.label, g.scenario, ", ".join(str(r["N"]) for r in g.rows), region, claim, observed, *growths])
    fit_rows = [["configuration", "metric", "chosen fit", "other fit", "growth"]]
    for g in groups:
        for metric, label in SCALING_METRICS.items():
            fit = g.fits[metric]
            if isinstance(fit, tuple):
                fit_rows.append([g.label, label, fit[0].describe(), fit[1].describe(), growth(fit[0])])
            else:
                fit_rows.append([g.label, label, fit, "", "n/a"])
    run_rows = [["run", "N", "hp", "hd", "status", "H_max", "bound", "held", "max Δ", "max |F|", "t_conv", "total error"]]
    for g in groups:
        for r in g.rows:
            run_rows.append([r["name"], r["N"], r["hp"], r["hd"], r["status"], *(_number(r.get(k)) for k in _RUN_KEYS)])
    sections = [
        ("Scaling with N", summary_rows),
        ("Fits", fit_rows),
        ("Runs", run_rows),
    ]
    write_text_atomic(out / "scaling.json", json.dumps([_group_json(g) for g in groups], indent=2) + "\n")
    write_text_atomic(out / "report.md", _markdown(sections, pictures, criterion_note))
    write_text_atomic(out / "report.html", _html(sections, pictures, criterion_note))
    return out / "report.md"


def _group_json(group: GroupResult) -> dict[str, Any]:
    region, claim, observed = _verdict(group)
    fits: dict[str, Any] = {}
    for metric, fit in group.fits.items():
        if isinstance(fit, tuple):
            chosen, other = fit
            fits[metric] = {"growth": growth(chosen), "chosen": asdict(chosen), "rejected": asdict(other)}
        else:
            fits[metric] = {"growth": "n/a", "reason": fit}
    return {
        "hp": group.hp,
        "hd": group.hd,
        "scenario": group.scenario,
        "N": [r["N"] for r in group.rows],
        "paper_region": region,
        "paper_claim": claim,
        "observed": observed,
        "stable_up_to": group.stable_up_to,
        "fits": fits,
    }


_RUN_KEYS = ("h_max", "energy_bound", "bound_held", "max_spacing_error", "max_control_effort", "convergence_time", "total_error")


def _number(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _markdown(sections: list[tuple[str, list[list[Any]]]], pictures: Mapping[str, Path], note: str) -> str:
    lines = ["# Scaling report", "", note, ""]
    for title, table in sections:
        lines += [f"## {title}", "", "| " + " | ".join(map(str, table[0])) + " |", "|" + "---|" * len(table[0])]
        lines += ["| " + " | ".join(map(str, row)) + " |" for row in table[1:]]
        lines.append("")
    lines += ["## Figures", ""] + [f"![{title}]({path.name})\n" for title, path in pictures.items()]
    return "\n".join(lines)


def _html(sections: list[tuple[str, list[list[Any]]]], pictures: Mapping[str, Path], note: str) -> str:
    parts = ["<!doctype html><meta charset='utf-8'><title>Scaling report</title>", "<h1>Scaling report</h1>", f"<p>{html.escape(note)}</p>"]
    for title, table in sections:
        head = "".join(f"<th>{html.escape(str(c))}</th>" for c in table[0])
        body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in table[1:])
        parts.append(f"<h2>{html.escape(title)}</h2><table border='1' cellpadding='3'><tr>{head}</tr>{body}</table>")
    parts += [f"<h2>{html.escape(t)}</h2><img src='{p.name}' alt='{html.escape(t)}'>" for t, p in pictures.items()]
    return "\n".join(parts)
