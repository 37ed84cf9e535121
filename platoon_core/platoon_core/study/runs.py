"""The metrics of recorded runs: each computed once from its bag and kept beside it (metrics.json), by whichever
process ran it or first needs it, and the scaling report's figures drawn as independent jobs.

A sweep's worker computes a run's metrics right after the run (:func:`keep_metrics`), so that only a small file
travels back; ``analyze.py`` and the sweep's own analysis reuse what is current and compute the rest. The
figures of a scaling report are jobs (:func:`report_figures`) that any map (the builtin one, or a process pool's)
draws: each job is one figure, the same bytes whoever draws it.
"""

from __future__ import annotations

import io
import json
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rich.progress import Progress
from rich.table import Table

from platoon_core.bag.file import BagError
from platoon_core.common.paths import write_bytes_atomic, write_text_atomic
from platoon_core.run.bagread import RecordedRun, read_run
from platoon_core.study import figures, scaling
from platoon_core.study.analysis import DEFAULT_THRESHOLD, run_metrics
from platoon_core.study.report import GroupResult, figure_jobs, study, write_report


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


def _leader_step(metrics: dict[str, Any]) -> bool:
    """Whether a run's leader steps (its scenario is "[law ... / ]leader / disturbance"): the response figure's runs."""
    return str(metrics.get("scenario", "")).split(" / ")[-2:][0].startswith("step")


#: The response figure's curves of a run (:class:`platoon_core.study.figures.ResponseSeries`), beside its bag.
RESPONSE = "response.npz"


def metrics_file(directory: Path, out: Path | None) -> Path:
    """Where a run's metrics go: beside its bag, or OUT/<run directory's name>/ with --out."""
    return directory / METRICS if out is None else out / directory.name / METRICS


def newest_bag_file(directory: Path, *besides: Path) -> float:
    """The latest modification time of a run directory's own files: not what an analysis keeps beside them."""
    kept = {directory / METRICS, directory / RESPONSE, *besides}
    return max((p.stat().st_mtime for p in directory.iterdir() if p not in kept), default=0.0)


def cached_metrics(directory: Path, cached: Path, threshold: float) -> dict[str, Any] | None:
    """The metrics ``cached`` holds if it is newer than the run's files and of this threshold; else None (a
    missing, stale, unreadable or damaged file is computed again)."""
    try:
        if cached.stat().st_mtime < newest_bag_file(directory, cached):
            return None
        metrics = json.loads(cached.read_text())
    except (OSError, ValueError):
        return None
    current = isinstance(metrics, dict) and metrics.get("threshold") == threshold and "propagation" in metrics and "max_link_age" in metrics
    return metrics if current else None


def recorded_metrics(
    directory: Path, threshold: float = DEFAULT_THRESHOLD, partial_ok: bool = False, run: RecordedRun | None = None
) -> dict[str, Any]:
    """A run's metrics (of ``run``, its bag read already, if given); BagError if it is no run, PartialBagError if
    partial and not ``partial_ok`` (else its metrics say "partial")."""
    run = run or read_run(directory)
    if not run.counts.any():
        raise BagError(f"{directory}: no state of run {run.config.run_id!r} in it (it stopped before its first step?)")
    if not (started := (run.counts[:, 0] > 0) | ~run.expected[:, 0]).all():  # the metrics start from every vehicle's step 0
        missing = ", ".join(str(i) for i in np.flatnonzero(~started))
        raise BagError(f"{directory}: step 0 of vehicle {missing} is not in it, so no step of the run is whole (0 is the leader)")
    if run.partial and not partial_ok:
        raise PartialBagError(f"{directory}: partial: {run.partial}")
    metrics = run_metrics(run.config, run.trajectory(), run.status, threshold)
    metrics["partial"] = run.partial
    # what the recorder refused on the run's topics and kept aside (a network run's bag; the reference's has none)
    metrics["quarantined"] = int(run.metadata.get("custom_data", {}).get("quarantined_messages", 0))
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


def analyze(
    runs: list[Run],
    threshold: float,
    reuse: bool,
    partial_ok: bool,
    out: Path | None = None,
    advance: Callable[[], None] = lambda: None,
) -> Analysis:
    """Each run's metrics, written to its metrics file (see metrics_file); ``advance`` is called as each run begins. A
    failing run is reported on stderr: one named itself raises NamedRunError, one found in a directory of runs is
    skipped."""
    analysis = Analysis()
    for run in runs:
        advance()
        cached = metrics_file(run.directory, out)
        try:
            metrics = cached_metrics(run.directory, cached, threshold) if reuse else None
            if metrics is None and reuse and out is not None:  # what the run's own process kept beside its bag
                metrics = cached_metrics(run.directory, run.directory / METRICS, threshold)
                if metrics is not None:
                    write_metrics(cached, metrics, analysis)
            if metrics is None:
                metrics = recorded_metrics(run.directory, threshold, partial_ok)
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


#: The columns of a table of runs' metrics: (key, header).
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
    ("min_gap", "min gap [m]"),
    ("collisions", "collisions"),
    ("fallback_share", "on fallback"),
    ("quarantined", "quarantined"),
)


def metrics_table(rows: list[dict[str, Any]]) -> Table:
    """The runs' metrics as a table, a row a run."""
    table = Table("run", *(title for _, title in COLUMNS))
    for row in rows:
        cells = []
        for key, _ in COLUMNS:
            value = row.get(key)
            cells.append("—" if value is None else f"{value:.4g}" if isinstance(value, float) else str(value))
        table.add_row(row["name"], *cells)
    return table


def scaling_report(
    rows: list[dict[str, Any]],
    directories: dict[str, Path],
    out: Path,
    mapped: Callable[..., Iterator[Path]] = map,
    progress: Progress | None = None,
) -> Path:
    """The fits against N and report.md / report.html; ``mapped`` (a map: the builtin one, or a pool's) draws the
    figures, the report the same whichever, and ``progress`` gets a task for them."""
    groups = study(rows)
    out.mkdir(parents=True, exist_ok=True)
    wanted = report_figures(groups, directories, out)
    drawing = progress.add_task("figures", total=len(wanted)) if progress is not None else None
    pictures = {}
    for figure, path in zip(wanted, mapped(draw, wanted), strict=True):
        pictures[figure.title] = path
        if progress is not None and drawing is not None:
            progress.advance(drawing)
    return write_report(groups, out, " ".join((scaling.__doc__ or "").split()), pictures)


def keep_metrics(directory: Path) -> None:
    """A sweep point's metrics (at the default threshold), computed where its run ran unless they are current, and
    for a leader's step the curves the report's response figure draws (:data:`RESPONSE`): what the analysis after
    the sweep reads, rather than the bag. A run that cannot be analysed is left for that analysis to report."""
    cached = directory / METRICS
    current = cached_metrics(directory, cached, DEFAULT_THRESHOLD)
    if current is not None and (not _leader_step(current) or response_of(directory) is not None):
        return
    try:
        run = read_run(directory)
        metrics = recorded_metrics(directory, run=run)
    except BagError:
        return
    write_metrics(cached, metrics, Analysis())
    if _leader_step(metrics) and not run.partial:
        series = figures.ResponseSeries.of(run.trajectory())
        write_bytes_atomic(directory / RESPONSE, _npz(series))


def _npz(series: figures.ResponseSeries) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **series._asdict())
    return buffer.getvalue()


def response_of(directory: Path) -> figures.ResponseSeries | None:
    """The response curves a sweep's worker kept beside the run's bag, if they are newer than it."""
    kept = directory / RESPONSE
    try:
        if kept.stat().st_mtime < newest_bag_file(directory):
            return None
        with np.load(kept) as arrays:
            return figures.ResponseSeries(*(arrays[name] for name in figures.ResponseSeries._fields))
    except (OSError, ValueError, KeyError):
        return None


def report_figures(groups: list[GroupResult], directories: dict[str, Path], out: Path) -> list[Figure]:
    """The scaling report's figures as jobs, the slowest first: the leader-step figure (which reads its runs' bags)
    if a group has a leader step, then the report's own (:func:`platoon_core.study.report.figure_jobs`)."""
    chosen = {}
    for group in groups:
        if group.scenario.startswith("step") and group.rows:
            largest = max(group.rows, key=lambda r: r["N"])
            chosen[f"{group.label}, N = {largest['N']}"] = directories[largest["name"]]
    response = [Figure("Response to the leader's step", time_response_of_runs, (chosen, out / "time_response.png"))] if chosen else []
    return [*response, *(Figure(title, draw, arguments) for title, draw, arguments in figure_jobs(groups, out))]


@dataclass(frozen=True)
class Figure:
    """One figure to draw: its title in the report, and the function and arguments that draw it (picklable)."""

    title: str
    draw: Callable[..., Path]
    arguments: tuple[Any, ...]


def draw(figure: Figure) -> Path:
    """Draw one figure (what a map over :func:`report_figures` calls)."""
    return figure.draw(*figure.arguments)


def time_response_of_runs(runs: dict[str, Path], path: Path) -> Path:
    """The leader-step figure of the runs recorded in ``runs`` (title -> run directory): from the curves a sweep's
    worker kept beside each run (:func:`keep_metrics`: reading four bags of 80 vehicles took 2 s, this 0.01 s),
    else from its bag (the same curves)."""
    series = {}
    for title, directory in runs.items():
        series[title] = response_of(directory) or figures.ResponseSeries.of(read_run(directory).trajectory())
    return figures.time_response(series, path)
