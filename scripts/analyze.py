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
import functools
import math
import sys
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _venv import ensure_venv, exit_with

ensure_venv()

from rich.console import Console  # noqa: E402
from rich.progress import Progress  # noqa: E402

from platoon_core.bag.file import BagError  # noqa: E402
from platoon_core.common.children import forked_pool  # noqa: E402
from platoon_core.study import compare  # noqa: E402
from platoon_core.study.analysis import DEFAULT_THRESHOLD  # noqa: E402
from platoon_core.study.runs import METRICS, PARTIAL, REFUSED, NamedRunError, analyze, metrics_table, run_directories  # noqa: E402
from platoon_core.study.runs import scaling_report as write_scaling_report  # noqa: E402

__all__ = ["METRICS", "PARTIAL", "REFUSED", "main"]


@contextmanager
def figure_map(jobs: int) -> Iterator[Callable[..., Iterator[Any]]]:
    """A map that draws figures: here one after another (--jobs 1), else a figure a worker process, forked
    (:func:`forked_pool`) before the progress bar's thread exists."""
    if jobs == 1:
        yield map
        return
    with forked_pool(jobs) as pool:
        yield functools.partial(pool.map, chunksize=1)


def build_parser() -> argparse.ArgumentParser:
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
    parser.add_argument("--jobs", type=int, default=1, help="--scaling: figures drawn at once, one a process (default 1)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not (math.isfinite(args.threshold) and args.threshold > 0):
        parser.error(f"argument --threshold: must be > 0, got {args.threshold}")
    if not 1 <= args.jobs <= 64:
        parser.error(f"argument --jobs: must be in 1..64, got {args.jobs}")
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
    # progress on the terminal only (stderr): what a pipe or a test reads of stdout is the table and the paths
    terminal = Progress(console=Console(stderr=True), transient=True, disable=not sys.stderr.isatty())
    with figure_map(args.jobs if args.scaling else 1) as mapped, terminal as progress:
        try:
            reading = progress.add_task("metrics", total=len(runs))
            analysis = analyze(runs, args.threshold, args.reuse, args.partial, out, lambda: progress.advance(reading))
        except NamedRunError as failed:
            return failed.code
        if args.scaling and analysis.rows:
            report_dir = out or Path(args.runs[0]) / "analysis"
            try:
                report = write_scaling_report(analysis.rows, analysis.directories, report_dir, mapped, progress)
            except OSError as error:
                print(
                    f"analyze.py: error: cannot write the report in {report_dir} ({error.strerror or error}); give --out DIR",
                    file=sys.stderr,
                )
                return REFUSED
    if analysis.rows:
        console.print(metrics_table(analysis.rows))
    if args.scaling and analysis.rows:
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
