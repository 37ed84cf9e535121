#!/usr/bin/env python3
"""Run a grid of platoon runs (resumable, in parallel), then analyse how they scale with N.

    python scripts/sweep.py --out runs/sweep --N 5,10,20,40 --hp 0,0.5 --hd 0,0.2 --leader step
    python scripts/sweep.py --preset paper                  the paper's Section "Examples and simulations"
    python scripts/sweep.py --preset paper --scheduler tcp://HOST:8786    on a Dask cluster

--engine reference runs the centralized simulator; --engine ros runs spawn_platoon.py for each point, each on a
ROS_DOMAIN_ID of its own. --jobs points run at once (default: the number of cores); with --scheduler they are
submitted to a Dask distributed scheduler instead, whose workers write to the same --out (a shared filesystem).
A run whose bag says it completed (or diverged) with the requested configuration is skipped on the next call; a
partial one is removed and run again.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import math
import multiprocessing
import os
import sys
import uuid
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _venv import ensure_venv, exit_with

ensure_venv()

from rich.console import Console  # noqa: E402
from rich.progress import Progress  # noqa: E402

from platoon_core.bag.file import BagError  # noqa: E402
from platoon_core.cli.run_flags import add_run_arguments, config_from_args  # noqa: E402
from platoon_core.common.children import forked_pool  # noqa: E402
from platoon_core.common.errors import ParameterError  # noqa: E402
from platoon_core.common.paths import check_output_directory  # noqa: E402
from platoon_core.common.run_rules import Status  # noqa: E402
from platoon_core.model.dynamics import parse_dynamics  # noqa: E402
from platoon_core.model.laws import parse_law  # noqa: E402
from platoon_core.model.manoeuvres import parse_manoeuvre  # noqa: E402
from platoon_core.model.topologies import parse_topology  # noqa: E402
from platoon_core.model.trajectory import Trajectory  # noqa: E402
from platoon_core.run.bagread import read_run  # noqa: E402
from platoon_core.run.simulate import Model  # noqa: E402
from platoon_core.study import paper, paper_report  # noqa: E402
from platoon_core.study.analysis import DEFAULT_THRESHOLD  # noqa: E402
from platoon_core.study.paper import configuration_of  # noqa: E402
from platoon_core.study.runs import (  # noqa: E402
    REFUSED,
    Analysis,
    NamedRunError,
    analyze,
    metrics_table,
    run_directories,
    scaling_report,
)
from platoon_core.study.sweeps import (  # noqa: E402
    DONE,
    STOP_GRACE,
    STOP_POLL,
    Point,
    StopCheck,
    SweepStoppedError,
    grid,
    one_machine,
    paper_points,
    point_cost,
    run_point_on_a_free_domain,
    sigint_blocked,
    status_of,
    stop_on_signals,
    stopping,
    worker_started,
)

SCRIPTS = Path(__file__).resolve().parent
ROOT = SCRIPTS.parent
T = TypeVar("T")


#: A map (the builtin one, or a pool's): what draws figures and the paper study's exact computations.
Mapper = Callable[..., Iterator[Any]]


class Pool(NamedTuple):
    """What a pool gives the sweep: submit(function, *args) (None: run here, one after another), the StopCheck its
    points take, stop(): end what still runs in it, quickly, leaving each partial point marked for redo, and a map
    that draws the report's figures (a pool's, or the builtin one)."""

    submit: Callable[..., Any] | None
    check: StopCheck
    stop: Callable[[], None]
    mapped: Mapper = map
    cluster: bool = False  # a Dask cluster's futures, not concurrent.futures'


@contextmanager
def worker_processes(jobs: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``jobs`` worker processes that stop with the sweep (:func:`worker_started`): what leaves the block by
    an exception (a Ctrl-C) ends them first. Forked before the block begins (:func:`forked_pool`), while this process
    has one thread: the progress bar's comes later."""
    with sigint_blocked():
        pool = forked_pool(jobs, worker_started)
    with pool:
        try:
            yield pool
        except BaseException:
            stop_workers(pool)
            raise


def stop_workers(pool: ProcessPoolExecutor) -> None:
    """End a pool's work now: no task starts, each running point stops at its next step (SIGTERM, see
    :func:`worker_started`), and a worker that is still busy after STOP_GRACE is killed."""
    pool.shutdown(wait=False, cancel_futures=True)
    workers = multiprocessing.active_children()
    for worker in workers:
        worker.terminate()
    for worker in workers:
        worker.join(STOP_GRACE)
        if worker.is_alive():
            worker.kill()


def submit_to(pool: ProcessPoolExecutor) -> Callable[..., Any]:
    """``pool.submit``, SIGINT blocked meanwhile: a worker spawned by it must not die of a Ctrl-C as it imports."""

    def submit(function: Callable[..., Any], *args: Any) -> Any:
        with sigint_blocked():
            return pool.submit(function, *args)

    return submit


def map_on(pool: ProcessPoolExecutor) -> Callable[..., Iterator[Any]]:
    """``pool.map`` one item a task, its tasks submitted as :func:`submit_to` submits them."""

    def mapped(function: Callable[..., Any], *iterables: Any) -> Iterator[Any]:
        with sigint_blocked():
            return pool.map(function, *iterables, chunksize=1)

    return mapped


@contextmanager
def local_pool(engine: str, jobs: int) -> Iterator[Pool]:
    """A local pool: here (--jobs 1), processes (reference runs: CPU-bound Python) or threads (ROS runs: each waits
    for a launcher, a process of its own)."""
    if jobs == 1:
        yield Pool(None, StopCheck(), lambda: None)
    elif engine == "reference":
        with worker_processes(jobs) as processes:
            yield Pool(submit_to(processes), StopCheck(), functools.partial(stop_workers, processes), map_on(processes))
    else:
        threads = ThreadPoolExecutor(jobs)

        def stop_threads() -> None:  # each thread sees the sweep stopping within STOP_POLL and ends its launcher
            threads.shutdown(wait=True, cancel_futures=True)

        with worker_processes(jobs) as figures, threads:  # the runs wait for launchers; the figures need the cores
            yield Pool(threads.submit, StopCheck(), stop_threads, map_on(figures))


@contextmanager
def dask_pool(address: str, timeout: float) -> Iterator[Pool]:
    """submit() of a Dask distributed client (connected within ``timeout`` seconds); its points stop when the sweep
    sets its event on the scheduler."""
    from distributed import Client, Event  # here: only --scheduler needs Dask (0.53 s to import)
    from distributed import wait as dask_wait

    try:
        client = Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError, ValueError) as error:
        raise ParameterError("scheduler", f"no Dask scheduler answers at {address!r} ({type(error).__name__}: {error})") from error
    with client:
        sweep = uuid.uuid4().hex[:12]  # names on the scheduler of this sweep only: others may share the cluster
        stopping = Event(f"platoon-sweep-stop-{sweep}", client=client)
        futures: list[Any] = []

        def submit(function: Callable[..., str], *args: Any) -> Any:
            futures.append(client.submit(function, *args, pure=False, key=f"platoon-{sweep}-{args[0].name}"))
            return futures[-1]

        def stop() -> None:
            stopping.set()  # points still to start end at once, the running ones at their next check
            with contextlib.suppress(TimeoutError):
                dask_wait(futures, timeout=STOP_GRACE + 2 * STOP_POLL)
            client.cancel(futures)

        def mapped(function: Callable[..., Any], items: Iterable[Any]) -> Iterator[Any]:
            """map on the cluster: the report's figures drawn by its workers, from the bags they wrote."""
            work = list(items)
            keys = [f"platoon-{sweep}-{function.__name__}-{index}" for index in range(len(work))]
            return iter(client.gather(client.map(function, work, key=keys, pure=False)))

        yield Pool(submit, StopCheck(stopping.name), stop, mapped, cluster=True)


def run_grid(
    points: list[Point], out: Path, engine: str, processes: int | None, pool: Pool, progress: Progress, where: str
) -> dict[str, int]:
    """Run every point on ``pool`` (``where`` says how many at a time, or on which cluster), with progress over the
    whole grid; outcome counts.

    A KeyboardInterrupt (SIGINT or SIGTERM, see :func:`platoon_core.study.sweeps.stop_on_signals`) stops the sweep: points
    not started stay so, running ones end as interrupted runs, and it comes out once nothing of the sweep runs any more.
    """
    outcomes: dict[str, int] = {}
    task = progress.add_task(f"sweep ({engine}, {where})", total=len(points))
    # the longest first (N x steps): the last point to start is a short one, so the cores finish together
    ordered = sorted(points, key=lambda point: point_cost(point, out), reverse=True)

    def done(point: Point, result: Callable[[], str]) -> None:
        try:
            outcome = result()
        except SweepStoppedError:
            outcome = "interrupted"
        except Exception as error:  # one failed point is reported; the grid goes on
            outcome = "failed"
            progress.console.print(f"sweep.py: {point.name} failed: {error}", style="red")
        outcomes[outcome] = outcomes.get(outcome, 0) + 1
        progress.advance(task)

    try:
        if pool.submit is None:  # --jobs 1: here, one after another; a stop ends the point running, then the grid
            for point in ordered:
                done(point, functools.partial(run_point_on_a_free_domain, point, out, engine, processes, pool.check))
                if stopping():
                    raise KeyboardInterrupt
            return outcomes
        futures = {pool.submit(run_point_on_a_free_domain, point, out, engine, processes, pool.check): point for point in ordered}
        for future in completed(futures, pool.cluster):
            done(futures[future], future.result)
    except KeyboardInterrupt:
        progress.console.print("sweep.py: stopping: the points running end as interrupted runs")
        pool.stop()
        raise
    return outcomes


def completed(futures: dict[Any, Point], on_dask: bool) -> Iterator[Any]:
    """The futures as they complete: concurrent.futures' or Dask's."""
    if on_dask:
        from distributed import as_completed as dask_completed  # only with --scheduler (see dask_pool)

        yield from dask_completed(list(futures))
    else:
        yield from as_completed(futures)


def numbers(kind: Callable[[str], T]) -> Callable[[str], list[T]]:
    """argparse type: a comma list of numbers."""

    def parse(text: str) -> list[T]:
        try:
            values = [kind(x) for x in text.split(",") if x.strip()]
        except ValueError as error:
            raise argparse.ArgumentTypeError(f"a comma list of numbers, got {text!r}") from error
        if not values:
            raise argparse.ArgumentTypeError("an empty list")
        return values

    return parse


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"an integer >= 1, got {text!r}") from error
    if value < 1:
        raise argparse.ArgumentTypeError(f"an integer >= 1, got {value}")
    return value


def positive_seconds(text: str) -> float:
    """A duration in seconds > 0, for argparse."""
    try:
        value = float(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"a number of seconds > 0, got {text!r}") from error
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"a number of seconds > 0, got {text!r}")
    return value


def main(argv: list[str] | None = None) -> int:
    with stop_on_signals():  # SIGTERM as Ctrl-C: the grid stops, and so does the analysis after it
        return sweep(argv)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sweep.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--preset", choices=("paper",), default=None, help="a predefined grid (the paper's simulations)")
    parser.add_argument("--engine", choices=("reference", "ros"), default="reference")
    parser.add_argument(
        "--integrator",
        choices=tuple(Model),
        default=str(Model.SAMPLED),
        help="--engine reference: the sampled-data platoon or the paper's continuous one",
    )
    parser.add_argument("--N", type=numbers(int), default=[5, 10, 20, 40])
    parser.add_argument("--hp", type=numbers(float), default=[0.0, 0.5])
    parser.add_argument("--hd", type=numbers(float), default=[0.0])
    parser.add_argument("--law", action="append", default=None, help="control law (repeat for several; default bidirectional)")
    parser.add_argument("--dynamics", action="append", default=None, help="vehicle model (repeat for several; default double-integrator)")
    parser.add_argument(
        "--topology", action="append", default=None, help="information topology (repeat for several; default: each law's own)"
    )
    parser.add_argument(
        "--delay-steps", type=numbers(int), default=[0], metavar="K", help="lockstep communication delays [steps] (comma list; default 0)"
    )
    parser.add_argument("--leader", action="append", default=None, help="leader profile (repeat for several)")
    parser.add_argument("--disturbance", action="append", default=None, help="disturbance profile (repeat for several)")
    parser.add_argument(
        "--manoeuvre",
        action="append",
        default=None,
        metavar="SPEC",
        help="a change of the platoon in every run, as simulate.py takes it (repeatable; --engine reference)",
    )
    parser.add_argument("--dt", type=float, default=0.05)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--processes", type=int, default=None, help="--engine ros: vehicle processes per run")
    parser.add_argument("--out", default=None, help="directory of the runs (default runs/sweep, or runs/paper-<engine>)")
    parser.add_argument("--jobs", type=positive_int, default=os.cpu_count() or 1, help="points run at once (default: the number of cores)")
    parser.add_argument("--scheduler", default=None, help="address of a Dask distributed scheduler (tcp://HOST:PORT) to run the points on")
    parser.add_argument(
        "--scheduler-timeout",
        type=positive_seconds,
        default=20.0,
        metavar="SECONDS",
        help="--scheduler: how long to wait for the scheduler to answer (default 20)",
    )
    parser.add_argument("--no-analysis", action="store_true", help="only run the grid")
    parser.add_argument(
        "--publish", action="store_true", help="--preset paper: copy the report to docs/figures/ and regenerate docs/paper.md's section"
    )
    return parser


def sweep(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.engine == "ros" and args.integrator != Model.SAMPLED:
        parser.error("argument --integrator: the network runs the sampled-data platoon only (--engine reference for the continuous one)")
    if args.publish and not (args.preset and args.engine == "reference"):
        parser.error("argument --publish: only with --preset paper on the reference engine (docs/figures/ is its report)")
    if args.preset:
        points = paper_points(args.engine)
        out = Path(args.out or f"runs/paper-{args.engine}")
    else:
        common = ["--dt", str(args.dt), "--duration", str(args.duration)]
        try:  # canonical spellings: "acc" and "acc:h=1.2,lambda=0.5" are one law, and one run
            common += [flag for text in args.manoeuvre or [] for flag in ("--manoeuvre", str(parse_manoeuvre(text).spec))]
            laws = list(dict.fromkeys(str(parse_law(text).spec) for text in args.law or []))
            models = list(dict.fromkeys(str(parse_dynamics(text).spec) for text in args.dynamics or []))
            topologies = list(dict.fromkeys(str(parse_topology(text).spec) for text in args.topology or []))
        except ParameterError as error:
            parser.error(f"argument --{error.name}: {error.reason}")
        leaders, disturbances = args.leader or ["step:speed=1"], args.disturbance or ["none"]
        axes = (laws, models, topologies, args.delay_steps)
        points = grid(args.N, args.hp, args.hd, leaders, disturbances, common, Model(args.integrator), *axes)
        out = Path(args.out or "runs/sweep")
    if args.engine == "ros":  # what every launcher would refuse, said once (this machine's; a Dask worker checks its own)
        from platoon_nodes import environment  # here: only the network engine reads the ROS environment

        try:
            environment.check_rmw(os.environ)
            environment.ros_environment(one_machine(os.environ))
        except ParameterError as error:
            parser.error(environment.describe(error))
    # check every point before running any: a typo must not surface an hour in
    check = argparse.ArgumentParser(prog="sweep.py")
    add_run_arguments(check)
    for point in points:
        try:
            config = config_from_args(check.parse_args(list(point.flags)))
        except ParameterError as error:
            parser.error(f"argument --{error.name}: {error.reason}")
        if args.integrator == Model.CONTINUOUS and (refused := config.continuous_refusal()):
            parser.error(f"argument --integrator: {refused}")
        if args.engine == "ros" and args.processes is not None and not 1 <= args.processes <= config.params.N:
            parser.error(f"argument --processes: must be in 1..N for every run of the grid, and one has N = {config.params.N}")
    try:
        check_output_directory("out", out)
    except ParameterError as error:
        parser.error(f"argument --out: {error}")
    where = f"on {args.scheduler}" if args.scheduler else f"{args.jobs} at a time"
    try:
        # one pool from the first run to the last figure: its workers are started once, before the progress bar
        pool_context = dask_pool(args.scheduler, args.scheduler_timeout) if args.scheduler else local_pool(args.engine, args.jobs)
        console = Console(width=None if sys.stdout.isatty() else 200)  # a pipe reads whole lines and tables
        with pool_context as pool, Progress(console=console) as progress:
            outcomes = run_grid(points, out.resolve(), args.engine, args.processes, pool, progress, where)
            summary = f"sweep: {len(points)} runs in {out}: " + ", ".join(f"{v} {k}" for k, v in sorted(outcomes.items()))
            progress.console.print(summary, highlight=False, soft_wrap=True)
            if outcomes.get("failed"):
                return 1
            if args.no_analysis:
                return 0
            if args.preset:
                return paper_study(points, out, args.engine, pool.mapped, args.publish, progress)
            return grid_analysis(points, out, pool.mapped, progress)
    except ParameterError as error:
        parser.error(f"argument --{error.name}: {error.reason}")
    except KeyboardInterrupt:
        kept = sum(status_of(out / point.name) in DONE for point in points)
        print(f"sweep: interrupted: {kept} of {len(points)} runs in {out} are whole and kept; the next call runs the others")
        return Status.INTERRUPTED.exit_code


def analysed(points: list[Point], out: Path, metrics_out: Path | None, progress: Progress) -> Analysis | int:
    """Every run's metrics, kept by the process that ran it (the rest computed here), as ``analyze.py RUNS --reuse
    [--out METRICS_OUT]`` gives them; or the exit code of a run that cannot be analysed."""
    try:
        found = run_directories([str(out / p.name) for p in points])
    except BagError as error:
        progress.console.print(f"analyze: error: {error}", style="red")
        return REFUSED
    reading = progress.add_task("metrics", total=len(found))
    try:
        return analyze(found, DEFAULT_THRESHOLD, True, False, metrics_out, lambda: progress.advance(reading))
    except NamedRunError as failed:
        return failed.code


def grid_analysis(points: list[Point], out: Path, mapped: Mapper, progress: Progress) -> int:
    """The runs' metrics and the scaling report in OUT/analysis, its figures drawn by ``mapped``: what ``analyze.py
    RUNS --scaling --reuse --out OUT/analysis`` writes. Its exit code."""
    report_dir = out / "analysis"
    analysis = analysed(points, out, report_dir, progress)
    if isinstance(analysis, int):
        return analysis
    if analysis.rows:
        report = scaling_report(analysis.rows, analysis.directories, report_dir, mapped, progress)
        progress.console.print(metrics_table(analysis.rows))
        progress.console.print(f"report: {report} (and report.html, figures)", highlight=False, soft_wrap=True)
    return analysis.code


def paper_study(points: list[Point], out: Path, engine: str, mapped: Mapper, publish: bool, progress: Progress) -> int:
    """The preset's analysis: every run's metrics (beside its bag), then the paper study (platoon_core.study.paper,
    its exact computations on ``mapped``) and its report."""
    analysis = analysed(points, out, None, progress)
    if isinstance(analysis, int) or analysis.code:
        return analysis if isinstance(analysis, int) else analysis.code
    rows = analysis.rows
    results = paper.study(rows, mapped)
    recorded = {p.name: read_run(out / p.name) for p in points if engine == "ros" or _is_response(p)}
    if engine == "ros":
        results["network"] = paper.network_check([(run.config, run.trajectory()) for run in recorded.values()])
    responses: dict[str, Trajectory] = {}
    for row in sorted(rows, key=lambda r: r["N"]):  # the longest step run of each configuration, last
        name = configuration_of(row)
        if name and row["name"] in recorded and row["scenario"].endswith("/ none"):
            responses[name] = recorded[row["name"]].trajectory()
    report = paper_report.write(results, responses, out / "analysis", mapped)
    progress.console.print(f"report: {report} (and report.html, scaling.json, figures)", highlight=False, soft_wrap=True)
    if publish:
        paper_report.publish(out / "analysis", ROOT / "docs" / "figures", ROOT / "docs" / "paper.md")
        progress.console.print(f"published to {ROOT / 'docs' / 'figures'} and docs/paper.md's section", highlight=False, soft_wrap=True)
    return 0


def _is_response(point: Point) -> bool:
    """A run of the time-response figure (a step of the leader, no disturbance)."""
    return "step:speed=1" in point.flags and "none" in point.flags


if __name__ == "__main__":
    exit_with(main)
