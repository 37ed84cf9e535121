#!/usr/bin/env python3
"""Metrics of recorded runs, and how they scale with N.

    python scripts/analyze.py runs/RUN [runs/OTHER ...]       metrics.json per run, a table
    python scripts/analyze.py runs/sweep --scaling            + report.md / report.html with fits and figures

A directory that is not a run itself stands for the runs directly inside it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _venv import ensure_venv, exit_with

ensure_venv()

from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from platoon_core import figures, scaling  # noqa: E402
from platoon_core.analysis import DEFAULT_THRESHOLD, run_metrics  # noqa: E402
from platoon_core.bagfile import BagError  # noqa: E402
from platoon_core.bagread import read_run  # noqa: E402
from platoon_core.report import GroupResult, study, write_report  # noqa: E402

COLUMNS = (
    ("N", "N"),
    ("hp", "hp"),
    ("hd", "hd"),
    ("status", "status"),
    ("h_max", "H_max [J]"),
    ("energy_bound", "bound [J]"),
    ("max_abs_spacing_error", "max |Δ| [m]"),
    ("max_control_effort", "max |F| [N]"),
    ("convergence_time", "t_conv [s]"),
    ("total_error", "total error"),
    ("sigma_min", "σ_min"),
)


class PartialBagError(BagError):
    """A bag that holds less than its run recorded."""


def run_directories(paths: list[str]) -> list[Path]:
    """The run directories named, or found one level inside the directories named."""
    found: list[Path] = []
    for text in paths:
        path = Path(text)
        if not path.is_dir():
            raise BagError(f"{path}: no such directory")
        if (path / "metadata.yaml").exists():
            found.append(path)
            continue
        inside = sorted(p for p in path.iterdir() if (p / "metadata.yaml").exists())
        if not inside:
            raise BagError(f"{path}: neither a run (no metadata.yaml) nor a directory of runs")
        found += inside
    return found


#: Exit code for a bag that holds less than its run recorded (damaged or cut), unless --partial is given.
PARTIAL = 3


def analyze(directories: list[Path], threshold: float, reuse: bool, partial_ok: bool) -> list[dict[str, Any]]:
    """Metrics of each run; a partial bag raises PartialBagError unless ``partial_ok`` (then its metrics say "partial")."""
    rows = []
    for directory in directories:
        cached = directory / "metrics.json"
        if reuse and cached.exists() and cached.stat().st_mtime >= max(p.stat().st_mtime for p in directory.iterdir() if p != cached):
            metrics = json.loads(cached.read_text())
            if metrics.get("threshold") == threshold:
                rows.append(metrics)
                continue
        run = read_run(directory)
        if not run.counts.any():
            raise BagError(f"{directory}: no state of run {run.config.run_id!r} in it (it stopped before its first step?)")
        if run.partial and not partial_ok:
            raise PartialBagError(f"{directory}: partial: {run.partial}")
        metrics = run_metrics(run.config, run.trajectory(), run.status, threshold)
        metrics["partial"] = run.partial
        if run.partial:
            metrics["status"] = f"partial ({metrics['status']})"
        cached.write_text(json.dumps(metrics, indent=2) + "\n")
        rows.append(metrics)
    return rows


def time_plots(groups: list[GroupResult], directories: dict[str, Path], out: Path) -> dict[str, Path]:
    """The paper's leader-step figure: momentum and spacing error of every vehicle, largest N of each group."""
    chosen = {}
    for group in groups:
        if group.scenario.startswith("step") and group.rows:
            largest = max(group.rows, key=lambda r: r["N"])
            chosen[f"{group.label}, N = {largest['N']}"] = read_run(directories[largest["name"]]).trajectory()
    if not chosen:
        return {}
    out.mkdir(parents=True, exist_ok=True)
    return {"Response to the leader's step": figures.time_response(chosen, out / "time_response.png")}


def show(rows: list[dict[str, Any]], console: Console) -> None:
    table = Table("run", *(title for _, title in COLUMNS))
    for row in rows:
        cells = []
        for key, _ in COLUMNS:
            value = row.get(key)
            cells.append("—" if value is None else f"{value:.4g}" if isinstance(value, float) else str(value))
        table.add_row(row["name"], *cells)
    console.print(table)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="analyze.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run directories, or directories of runs")
    parser.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD, help="convergence threshold [m, m/s] (default 0.01)")
    parser.add_argument("--scaling", action="store_true", help="fit the metrics against N and write report.md / report.html")
    parser.add_argument("--reuse", action="store_true", help="keep a run's metrics.json if it is newer than its bag")
    parser.add_argument("--out", default=None, help="where the report goes (default: <first RUN_DIR>/analysis)")
    parser.add_argument("--partial", action="store_true", help=f"analyse what a damaged or cut bag holds (else such a bag exits {PARTIAL})")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.threshold) and args.threshold > 0):
        parser.error(f"argument --threshold: must be > 0, got {args.threshold}")
    console = Console(width=None if sys.stdout.isatty() else 200)
    try:
        directories = run_directories(args.runs)
        rows = analyze(directories, args.threshold, args.reuse, args.partial)
    except PartialBagError as error:
        print(f"analyze.py: {error}; give --partial to analyse what it holds", file=sys.stderr)
        return PARTIAL
    except BagError as error:
        print(f"analyze.py: error: {error}", file=sys.stderr)
        return 2
    show(rows, console)
    if args.scaling:
        out = Path(args.out) if args.out else Path(args.runs[0]) / "analysis"
        groups = study(rows)
        extra = time_plots(groups, dict(zip((r["name"] for r in rows), directories)), out)
        report = write_report(groups, out, " ".join((scaling.__doc__ or "").split()), extra)
        console.print(f"report: {report} (and report.html, figures)")
    return 0


if __name__ == "__main__":
    exit_with(main)
