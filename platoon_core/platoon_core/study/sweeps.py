"""A grid of runs: its points, their names, and running one point (resumably), wherever it runs.

sweep.py is the command line; the points run here, in this process, in a local pool of processes, or on the
workers of a Dask cluster (which import this module, so it must not live in a script).
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import itertools
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import yaml

from platoon_core.bag.file import BagError
from platoon_core.bag.writer import load_yaml
from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.common.children import die_with_parent, end_session, stop_signals_to
from platoon_core.common.domains import free_domain
from platoon_core.common.errors import ParameterError
from platoon_core.common.paths import being_written, claim_run_directory, release_run_directory, remove_run_directory
from platoon_core.common.run_rules import Status
from platoon_core.model.dynamics import DEFAULT_DYNAMICS
from platoon_core.model.laws import DEFAULT_LAW
from platoon_core.run.bagread import read_config
from platoon_core.run.config import RunConfig
from platoon_core.run.record import reference_run
from platoon_core.run.simulate import Model
from platoon_core.study import paper
from platoon_core.study.claims import CONFIGURATIONS
from platoon_core.study.runs import keep_metrics

#: spawn_platoon.py's directory: the same path on every machine of a cluster (one set-up, a shared filesystem).
SCRIPTS = Path(__file__).resolve().parents[3] / "scripts"
DONE = (Status.COMPLETED, Status.DIVERGED, Status.COLLIDED)  # a run that ended as its configuration says


@dataclass(frozen=True)
class Point:
    """One run of the grid: its name, the spawn_platoon.py / simulate.py flags, and (reference engine) its model."""

    name: str
    flags: tuple[str, ...]
    integrator: Model = Model.SAMPLED  # the reference engine's model; the network always runs the sampled one


def grid(
    Ns: list[int],
    hps: list[float],
    hds: list[float],
    leaders: list[str],
    disturbances: list[str],
    common: list[str],
    integrator: Model = Model.SAMPLED,
    laws: list[str] | None = None,
    models: list[str] | None = None,
    topologies: list[str] | None = None,
    delays: list[int] | None = None,
) -> list[Point]:
    """Every combination; a point's name is readable, and unique to its full set of flags and model (a digest of them).

    ``laws``, ``models``, ``topologies`` (canonical spellings) and ``delays`` (steps) are axes too; the paper's law
    and vehicle, a law's own topology ("") and no delay add no flag, so that a point of the paper's model keeps the
    name it had before the axes existed, and a resumed sweep finds its runs.
    """
    points = []
    axes = (Ns, hps, hds, laws or [DEFAULT_LAW], models or [DEFAULT_DYNAMICS], topologies or [""], delays or [0], leaders, disturbances)
    for N, hp, hd, law, model, topology, delay, leader, disturbance in itertools.product(*axes):
        chosen = [("--law", law)] * (law != DEFAULT_LAW) + [("--dynamics", model)] * (model != DEFAULT_DYNAMICS)
        chosen += [("--topology", topology)] * bool(topology) + [("--delay-steps", str(delay))] * bool(delay)
        label = re.sub(r"[^A-Za-z0-9.]+", "-", "_".join([*(spec for _, spec in chosen), leader, disturbance])).strip("-")[:80]
        model_flags = tuple(item for pair in chosen for item in pair)
        flags = ("--N", str(N), "--hp", repr(hp), "--hd", repr(hd), *model_flags, "--leader", leader, "--disturbance", disturbance, *common)
        # the sampled model's names are those of the runs recorded before the continuous one could be asked for
        identity = flags if integrator == Model.SAMPLED else (*flags, str(integrator))
        digest = hashlib.sha256("\0".join(identity).encode()).hexdigest()[:10]
        points.append(Point(f"N{N:04d}_hp{hp:.15g}_hd{hd:.15g}_{label}_{digest}", flags, integrator))
    return points


def paper_points(engine: str) -> list[Point]:
    """The runs of the paper's Section "Examples and simulations" (its leader-step metrics need none: platoon_core.study.paper).

    Reference engine, on the paper's continuous-time model: the momentum-parallel worst-case input for every T_f and N
    (and from seeded starts), and the N = 150 step response of each configuration for the time-response figure.
    Network: the sampled-data platoon at small N, each run compared with the sampled reference.
    """
    if engine == "reference":
        points: list[Point] = []
        for run in paper.worst_case_runs():
            hp, hd = CONFIGURATIONS[run.configuration]
            common = ["--dt", f"{run.dt:g}", "--duration", f"{run.duration:g}", "--seed", str(run.seed)]
            points += grid([run.N], [hp], [hd], ["constant:speed=0"], [run.disturbance], common, Model.CONTINUOUS)
        for hp, hd in CONFIGURATIONS.values():
            common = ["--dt", f"{paper.RESPONSE_DT:g}", "--duration", f"{paper.RESPONSE_DURATION:g}"]
            points += grid([paper.RESPONSE_LENGTH], [hp], [hd], ["step:speed=1"], ["none"], common, Model.CONTINUOUS)
        return points
    points = []
    for hp, hd in CONFIGURATIONS.values():
        points += grid(NETWORK_LENGTHS, [hp], [hd], ["step:speed=1"], ["none"], ["--dt", "0.1", "--duration", "400"])
    for hp, hd in list(CONFIGURATIONS.values())[:2]:
        points += grid(NETWORK_LENGTHS, [hp], [hd], ["constant:speed=0"], [paper.worst_spec(200)], ["--dt", "0.25", "--duration", "240"])
    return points


#: The network's part of the preset: lengths a host runs quickly.
NETWORK_LENGTHS = [5, 10, 20]


def recorded(directory: Path, key: str) -> str | None:
    """A value the run wrote into its bag's metadata (custom_data), if the bag is there and has it."""
    try:
        info = load_yaml((directory / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return str(info["custom_data"][key])
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return None


def status_of(directory: Path) -> str | None:
    return recorded(directory, "status")


def point_config(point: Point, out: Path) -> RunConfig:
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    return config_from_args(parser.parse_args([*point.flags, "--out", str(out), "--name", point.name]))


def same_run(recorded: RunConfig, requested: RunConfig) -> bool:
    """Equal in everything that makes a run, not in what names one instance of it (run ID, software version)."""

    def essence(config: RunConfig) -> dict[str, object]:
        fields = config.to_message_fields()
        fields.pop("run_id")
        return fields

    return essence(recorded) == essence(requested)


class SweepStoppedError(Exception):
    """The sweep was asked to stop while this point ran: what it wrote says so (interrupted), and the next call runs it
    again. An Exception, not a KeyboardInterrupt: a Dask worker survives only those."""


#: Set once this process's sweep is stopping (its signal handler, or the sweep's stop event on a Dask cluster).
_stopping = False
#: How often a running point asks whether its sweep is stopping, where it must ask (a Dask scheduler, a launcher) [s].
STOP_POLL = 1.0
_last_poll = [-math.inf]


@dataclass(frozen=True)
class StopCheck:
    """Called as a point runs: raises :class:`SweepStoppedError` once its sweep is stopping.

    Locally the sweep's processes learn it from a signal (:func:`stop_on_signals`, :func:`worker_started`); on a Dask
    cluster from the sweep's ``distributed.Event`` named ``event``, asked at most every STOP_POLL seconds.
    """

    event: str | None = None

    def __call__(self) -> None:
        global _stopping
        if not _stopping and self.event is not None and time.monotonic() - _last_poll[0] >= STOP_POLL:
            from distributed import Event  # only on a Dask worker (see scripts/sweep.py's dask_pool)

            _last_poll[0] = time.monotonic()
            _stopping = Event(self.event).is_set()
        if _stopping:
            raise SweepStoppedError("the sweep is stopping")


def run_point(
    point: Point, out: Path, engine: str, processes: int | None = None, domain_id: int | None = None, stop: StopCheck = StopCheck()
) -> str:
    """Run one point unless its bag is already there (completed or diverged, same configuration); its outcome. Its
    metrics are computed here too, unless they are current (:func:`platoon_core.study.runs.keep_metrics`).

    A run directory that another process writes (this point of another sweep on the same --out) is waited for, then
    judged as any other; only a directory that nothing writes is removed to run again (platoon_core.common.paths).
    ``domain_id`` (--engine ros): the ROS_DOMAIN_ID of this run, so that runs in parallel never meet.
    """
    directory = out / point.name
    requested = point_config(point, out)
    _running[0] += 1
    try:
        while True:
            stop()
            if finished_as_requested(directory, point, requested):
                keep_metrics(directory)  # one run before this analysis existed, or another analysis's threshold
                return "skipped"
            if not remove_run_directory(directory):  # held: another process runs this point now, its outcome decides
                time.sleep(WAIT_POLL)
                continue
            if engine == "reference":
                outcome = run_reference(point, out, requested, stop)
            else:
                outcome = run_network(point, out, processes, domain_id, stop)
            if outcome is not None:
                if outcome != "interrupted":
                    keep_metrics(directory)  # here, where the run ran: only metrics.json goes back to the analysis
                return outcome
            # another process claimed the directory first: judge what it does
    finally:
        _running[0] -= 1
        if _stopping and _pool_worker[0] and not _running[0]:
            # a stop that came while this point ran: idle, the worker would wait on its pool's queue for ever
            os._exit(128 + signal.SIGTERM)


#: How often a point waits for another process that writes its run directory [s].
WAIT_POLL = 0.5
_running = [0]  # points this process is running now
_pool_worker = [False]  # this process is a local pool's worker (worker_started)


def finished_as_requested(directory: Path, point: Point, requested: RunConfig) -> bool:
    """Completed or diverged, with the requested configuration and model, and nothing writing into it any more."""
    # a network run records no integrator: it is the sampled-data platoon
    same_model = (recorded(directory, "integrator") or str(Model.SAMPLED)) == str(point.integrator)
    if status_of(directory) not in DONE or not same_model or being_written(directory):
        return False
    try:
        return same_run(read_config(directory), requested)
    except BagError:
        return False  # unreadable: run it again


def run_reference(point: Point, out: Path, requested: RunConfig, stop: StopCheck) -> str | None:
    """The point on the reference engine, in this process; None if another process claimed its directory first."""
    try:
        directory = claim_run_directory(out, point.name)
    except ParameterError:
        return None
    try:
        reference_run(requested, directory, point.integrator, interrupt=stop)
    finally:
        release_run_directory(directory)  # and removed if the run stopped before its bag
    return status_of(directory) or "unknown"


def run_network(point: Point, out: Path, processes: int | None, domain_id: int | None, stop: StopCheck) -> str | None:
    """The point as a platoon of processes (spawn_platoon.py); None if another process claimed its directory first.

    The launcher runs in a session of its own and dies with this process (PDEATHSIG): a stopping sweep ends it with
    SIGTERM, as a user's Ctrl-C would end it, and it leaves an interrupted bag.
    """
    directory = out / point.name
    flags = [*point.flags, "--out", str(out), "--name", point.name]
    layout = ["--processes", str(processes)] if processes else []
    layout += ["--domain-id", str(domain_id)] if domain_id is not None else []
    command = [sys.executable, str(SCRIPTS / "spawn_platoon.py"), *flags, *layout, "--quiet"]
    with tempfile.TemporaryFile("w+") as output:
        launcher = subprocess.Popen(
            command,
            env=one_machine(os.environ),
            stdout=output,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
            preexec_fn=die_with_parent,
        )
        try:
            while launcher.poll() is None:
                stop()
                with contextlib.suppress(subprocess.TimeoutExpired):
                    launcher.wait(timeout=STOP_POLL)
        except BaseException:  # stopping: the run ends as an interrupted one, its bag finished
            end_process(launcher)
            raise
        output.seek(0)
        text = output.read()
    if launcher.returncode == 2 and "exists already" in text and directory.exists():
        return None
    if launcher.returncode not in {status.exit_code for status in DONE}:
        raise RuntimeError(f"{point.name}: spawn_platoon.py exited {launcher.returncode}: {text}")
    return status_of(directory) or "unknown"


def one_machine(environ: Mapping[str, str]) -> dict[str, str]:
    """The environment of a point's launcher: discovery kept to this machine (LOCALHOST, no static peers, no
    discovery server but the one the launcher starts for a run of many processes).

    A point runs whole on one machine, and the domain it runs on is claimed on that machine only
    (:mod:`platoon_core.common.domains`); a wider discovery would let two machines' points on one domain meet.
    """
    kept = {name: value for name, value in environ.items() if name not in WIDER_DISCOVERY}
    return {**kept, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


#: What would let a point's processes discover beyond its machine.
WIDER_DISCOVERY = ("ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER", "ROS_SUPER_CLIENT")


#: How long a launcher asked to stop may take to finish its bag before it is killed [s].
STOP_GRACE = 20.0


def end_process(process: subprocess.Popen[str]) -> None:
    """SIGTERM to the launcher's session, SIGKILL after STOP_GRACE."""
    end_session(process, STOP_GRACE)


def run_point_on_a_free_domain(point: Point, out: Path, engine: str, processes: int | None, stop: StopCheck = StopCheck()) -> str:
    """:func:`run_point`; a network run on a ROS_DOMAIN_ID of its own while it runs (runs in parallel must never meet)."""
    if engine != "ros":
        return run_point(point, out, engine, processes, stop=stop)
    with free_domain() as domain_id:
        return run_point(point, out, engine, processes, domain_id, stop)


def worker_started() -> None:
    """A pool worker's initializer: the worker stops with its sweep, by the sweep's signal path.

    The sweep (its parent) decides what a Ctrl-C at the terminal means, so the worker ignores SIGINT; SIGTERM (the
    sweep stopping) stops the point it runs at its next step, or ends an idle worker at once; and the worker gets
    SIGTERM when the sweep dies, even by SIGKILL.
    """
    _pool_worker[0] = True
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop_worker)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # blocked while it was spawned (see sigint_blocked)
    die_with_parent()


def _stop_worker(_signum: int, _frame: object) -> None:
    global _stopping
    _stopping = True
    if not _running[0]:
        os._exit(128 + signal.SIGTERM)  # idle: nothing to finish


@contextlib.contextmanager
def sigint_blocked() -> Iterator[None]:
    """SIGINT blocked in this thread: what it spawns meanwhile (a pool's worker) starts with SIGINT blocked.

    A worker that is still importing when the terminal's Ctrl-C reaches its process group would otherwise die
    there with a KeyboardInterrupt traceback, before :func:`worker_started` could ignore it. The sweep itself
    loses nothing: the kernel hands the signal to another of its threads, and Python runs its handler here.
    """
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def stop_on_signals() -> contextlib.AbstractContextManager[None]:
    """In the sweep's own process: SIGINT and SIGTERM alike stop the sweep.

    A point running in this process (``--jobs 1``) stops at its next step or chunk of states (:class:`StopCheck`),
    and the grid after it (:func:`stopping`): a KeyboardInterrupt raised inside the point could land inside a lock
    that its bag's writer thread shares (see :func:`platoon_core.common.children.interrupt_at_checks`). Otherwise
    (waiting on a pool, analysing) the signal raises KeyboardInterrupt at once.
    """

    def stop(_signum: int, _frame: object) -> None:
        global _stopping
        _stopping = True
        if not _running[0]:
            raise KeyboardInterrupt

    return stop_signals_to(stop)


def stopping() -> bool:
    """True once this process's sweep has been asked to stop."""
    return _stopping


def point_cost(point: Point, out: Path) -> int:
    """What a point costs to run, relatively: vehicles times steps (the reference engine's work, and the network's)."""
    config = point_config(point, out)
    return config.params.N * config.num_steps
