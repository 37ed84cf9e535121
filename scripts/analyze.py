#!/usr/bin/env python3
"""Metrics of recorded runs, and how they scale with N.

    python scripts/analyze.py runs/RUN [runs/OTHER ...]       metrics.json per run, a table
    python scripts/analyze.py runs/sweep --scaling            + report.md / report.html with fits and figures
    python scripts/analyze.py runs/acc runs/ploeg --compare   + compare.md: the runs side by side, with the theory

A directory that is not a run itself stands for the runs directly inside it; a bad run among them (not a
readable run, or partial without --partial) is reported and skipped, and the others are analysed and shown.

Exit status: 0 when every run was analysed and its metrics.json written; 2 when a run was refused (not a
readable run, or its metrics.json could not be written: its metrics are still shown), 3 when a bag was partial
and --partial not given. A run named itself that cannot be read ends the command with its code; in a
directory of runs, the code is the worst of the runs skipped (2 before 3), after the others' metrics and table.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _venv import ensure_venv, exit_with

ensure_venv()

import numpy as np  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from platoon_core.bag.file import BagError  # noqa: E402
from platoon_core.common.paths import write_text_atomic  # noqa: E402
from platoon_core.run.bagread import read_run  # noqa: E402
from platoon_core.study import compare, figures, scaling  # noqa: E402
from platoon_core.study.analysis import DEFAULT_THRESHOLD, run_metrics  # noqa: E402
from platoon_core.study.report import GroupResult, study, write_report  # noqa: E402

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


@dataclass(frozen=True)
class Run:
    """A run directory to analyse, and whether it was named itself (its failure is the command's) or found
    inside a directory of runs named (its failure is reported, and the other runs are still analysed)."""

    directory: Path
    named: bool


def run_directories(paths: list[str]) -> list[Run]:
    """The run directories named, or found one level inside the directories named."""
    found: list[Run] = []
    for text in paths:
        path = Path(text)
        if not path.is_dir():
            raise BagError(f"{path}: no such directory")
        if (path / "metadata.yaml").exists():
            found.append(Run(path, named=True))
            continue
        inside = sorted(p for p in path.iterdir() if (p / "metadata.yaml").exists())
        if not inside:
            raise BagError(f"{path}: neither a run (no metadata.yaml) nor a directory of runs")
        found += (Run(p, named=False) for p in inside)
    return found


#: Exit code for a bag that holds less than its run recorded (damaged or cut), unless --partial is given.
PARTIAL = 3
#: Exit code for a run that is not a readable platoon run, or whose metrics.json cannot be written.
REFUSED = 2
METRICS = "metrics.json"


def metrics_file(directory: Path, out: Path | None) -> Path:
    """Where a run's metrics go: beside its bag, or OUT/<run directory's name>/ with --out."""
    return directory / METRICS if out is None else out / directory.name / METRICS


def cached_metrics(directory: Path, cached: Path, threshold: float) -> dict[str, Any] | None:
    """The metrics ``cached`` holds if it is newer than the run's files and of this threshold; else None (a
    missing, stale, unreadable or damaged file is computed again)."""
    try:
        newest = max((p.stat().st_mtime for p in directory.iterdir() if p != cached), default=0.0)
        if cached.stat().st_mtime < newest:
            return None
        metrics = json.loads(cached.read_text())
    except (OSError, ValueError):
        return None
    current = isinstance(metrics, dict) and metrics.get("threshold") == threshold and "propagation" in metrics
    return metrics if current else None


def run_row(directory: Path, threshold: float, partial_ok: bool) -> dict[str, Any]:
    """A run's metrics; BagError if it is no run, PartialBagError if partial and not ``partial_ok`` (else its
    metrics say "partial")."""
    run = read_run(directory)
    if not run.counts.any():
        raise BagError(f"{directory}: no state of run {run.config.run_id!r} in it (it stopped before its first step?)")
    if not (started := run.counts[:, 0] > 0).all():  # the metrics start from step 0: the initial state of every vehicle
        missing = ", ".join(str(i) for i in np.flatnonzero(~started))
        raise BagError(f"{directory}: step 0 of vehicle {missing} is not in it, so no step of the run is whole (0 is the leader)")
    if run.partial and not partial_ok:
        raise PartialBagError(f"{directory}: partial: {run.partial}")
    metrics = run_metrics(run.config, run.trajectory(), run.status, threshold)
    metrics["partial"] = run.partial
    if run.partial:
        metrics["status"] = f"partial ({metrics['status']})"
    return metrics


@dataclass
class Analysis:
    """The metrics of the runs analysed (each with its run directory), and the exit code of those that failed."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    directories: dict[str, Path] = field(default_factory=dict)
    failed: list[int] = field(default_factory=list)

    @property
    def code(self) -> int:
        """0 if every run was analysed and its metrics written; else REFUSED if any was, else PARTIAL."""
        return REFUSED if REFUSED in self.failed else PARTIAL if self.failed else 0


class NamedRunError(Exception):
    """A run named itself failed: the command ends with ``code``, as it did for that run alone."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


def analyze(runs: list[Run], threshold: float, reuse: bool, partial_ok: bool, out: Path | None = None) -> Analysis:
    """Each run's metrics, written to its metrics file (see metrics_file). A failing run is reported on
    stderr: one named itself raises NamedRunError, one found in a directory of runs is skipped."""
    analysis = Analysis()
    for run in runs:
        cached = metrics_file(run.directory, out)
        try:
            metrics = cached_metrics(run.directory, cached, threshold) if reuse else None
            if metrics is None:
                metrics = run_row(run.directory, threshold, partial_ok)
                write_metrics(cached, metrics, analysis)
        except PartialBagError as error:
            code, message = PARTIAL, f"{error}; give --partial to analyse what it holds"
        except BagError as error:
            code, message = REFUSED, f"error: {error}"
        else:
            analysis.rows.append(metrics)
            analysis.directories[metrics["name"]] = run.directory
            continue
        if run.named:
            print(f"analyze.py: {message}", file=sys.stderr)
            raise NamedRunError(code)
        print(f"analyze.py: {message} (skipped; the other runs are analysed)", file=sys.stderr)
        analysis.failed.append(code)
    return analysis


def write_metrics(path: Path, metrics: dict[str, Any], analysis: Analysis) -> None:
    """Write a run's metrics.json; if it cannot be, say so and count the run as failed (its metrics are shown)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, json.dumps(metrics, indent=2) + "\n")  # two analyses of one run may race
    except OSError as error:
        print(
            f"analyze.py: error: cannot write {path} ({error.strerror or error}); its metrics are shown only; "
            "give --out DIR to write them to DIR/<run>/metrics.json",
            file=sys.stderr,
        )
        analysis.failed.append(REFUSED)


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
    parser.add_argument(
        "--compare", action="store_true", help="write compare.md: the runs side by side, the theory's ||Gamma|| beside each"
    )
    parser.add_argument("--reuse", action="store_true", help="keep a run's metrics.json if it is newer than its bag")
    parser.add_argument(
        "--out", default=None, help="where everything written goes: OUT/<run>/metrics.json, and the report in OUT "
        "(default: metrics.json beside each bag, the report in <first RUN_DIR>/analysis)"
    )  # fmt: skip
    parser.add_argument("--partial", action="store_true", help=f"analyse what a damaged or cut bag holds (else such a bag exits {PARTIAL})")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.threshold) and args.threshold > 0):
        parser.error(f"argument --threshold: must be > 0, got {args.threshold}")
    out = Path(args.out) if args.out else None
    console = Console(width=None if sys.stdout.isatty() else 200)
    try:
        runs = run_directories(args.runs)
    except BagError as error:
        print(f"analyze.py: error: {error}", file=sys.stderr)
        return REFUSED
    if out is not None:
        named: dict[str, list[Path]] = defaultdict(list)
        for run in runs:
            named[run.directory.name].append(run.directory)
        for name, same in named.items():
            if len(same) > 1:
                parser.error(f"argument --out: the runs {' and '.join(map(str, same))} would share {out / name / METRICS}")
    try:
        analysis = analyze(runs, args.threshold, args.reuse, args.partial, out)
    except NamedRunError as failed:
        return failed.code
    if analysis.rows:
        show(analysis.rows, console)
    if args.scaling and analysis.rows:
        report_dir = out or Path(args.runs[0]) / "analysis"
        try:
            groups = study(analysis.rows)
            extra = time_plots(groups, analysis.directories, report_dir)
            report = write_report(groups, report_dir, " ".join((scaling.__doc__ or "").split()), extra)
        except OSError as error:
            print(
                f"analyze.py: error: cannot write the report in {report_dir} ({error.strerror or error}); give --out DIR", file=sys.stderr
            )
            return REFUSED
        console.print(f"report: {report} (and report.html, figures)")
    if args.compare and analysis.rows:
        report_dir = out or Path(args.runs[0]) / "analysis"
        try:
            comparison = compare.write_comparison(analysis.rows, report_dir)
        except OSError as error:
            print(
                f"analyze.py: error: cannot write the comparison in {report_dir} ({error.strerror or error}); give --out DIR",
                file=sys.stderr,
            )
            return REFUSED
        console.print(f"comparison: {comparison} (and compare_l2.png)")
    return analysis.code


if __name__ == "__main__":
    exit_with(main)
