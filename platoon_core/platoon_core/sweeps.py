"""A grid of runs: its points, their names, and running one point (resumably), wherever it runs.

sweep.py is the command line; the points run here, in this process, in a local pool of processes, or on the
workers of a Dask cluster (which import this module, so it must not live in a script).
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import yaml

from platoon_core import paper
from platoon_core.bag import load_yaml
from platoon_core.bagfile import BagError
from platoon_core.bagread import read_config
from platoon_core.claims import CONFIGURATIONS
from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.record import reference_run
from platoon_core.run import RunConfig
from platoon_core.run_rules import Status
from platoon_core.simulate import Model

#: spawn_platoon.py's directory: the same path on every machine of a cluster (one set-up, a shared filesystem).
SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"
DONE = (Status.COMPLETED, Status.DIVERGED)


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
) -> list[Point]:
    """Every combination; a point's name is readable, and unique to its full set of flags and model (a digest of them)."""
    points = []
    for N, hp, hd, leader, disturbance in itertools.product(Ns, hps, hds, leaders, disturbances):
        label = re.sub(r"[^A-Za-z0-9.]+", "-", f"{leader}_{disturbance}").strip("-")[:80]
        flags = ("--N", str(N), "--hp", repr(hp), "--hd", repr(hd), "--leader", leader, "--disturbance", disturbance, *common)
        # the sampled model's names are those of the runs recorded before the continuous one could be asked for
        identity = flags if integrator == Model.SAMPLED else (*flags, str(integrator))
        digest = hashlib.sha256("\0".join(identity).encode()).hexdigest()[:10]
        points.append(Point(f"N{N:04d}_hp{hp:.15g}_hd{hd:.15g}_{label}_{digest}", flags, integrator))
    return points


def paper_points(engine: str) -> list[Point]:
    """The runs of the paper's Section "Examples and simulations" (its leader-step metrics need none: platoon_core.paper).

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


def run_point(point: Point, out: Path, engine: str, processes: int | None = None, domain_id: int | None = None) -> str:
    """Run one point unless its bag is already there (completed or diverged, same configuration); its outcome.

    ``domain_id`` (--engine ros): the ROS_DOMAIN_ID of this run, so that runs in parallel never meet.
    """
    directory = out / point.name
    requested = point_config(point, out)
    # a network run records no integrator: it is the sampled-data platoon
    same_model = (recorded(directory, "integrator") or str(Model.SAMPLED)) == str(point.integrator)
    if status_of(directory) in DONE and same_model:
        try:
            if same_run(read_config(directory), requested):
                return "skipped"
        except BagError:
            pass  # unreadable: run it again
    if directory.exists():
        shutil.rmtree(directory)  # a partial run, or another configuration under this name: run it again
    flags = [*point.flags, "--out", str(out), "--name", point.name]
    if engine == "reference":
        directory.mkdir(parents=True)
        reference_run(requested, directory, point.integrator)
    else:
        layout = ["--processes", str(processes)] if processes else []
        layout += ["--domain-id", str(domain_id)] if domain_id is not None else []
        result = subprocess.run(
            [sys.executable, str(SCRIPTS / "spawn_platoon.py"), *flags, *layout, "--quiet"], capture_output=True, text=True
        )
        if result.returncode not in (0, 3):
            raise RuntimeError(f"{point.name}: spawn_platoon.py exited {result.returncode}: {result.stdout}{result.stderr}")
    return status_of(directory) or "unknown"


class DomainIds(Protocol):
    """A pool of free ROS_DOMAIN_IDs shared by the runs of a sweep (queue.Queue locally, distributed.Queue on Dask)."""

    def get(self) -> int: ...

    def put(self, domain_id: int) -> None: ...


def sweep_domains(count: int) -> list[int]:
    """``count`` domain IDs for runs in parallel, from the environment's ROS_DOMAIN_ID + DOMAIN_OFFSET on.

    Away from the environment's own and its neighbours: the test suite gives each of its runs a domain in 1..100.
    """
    base = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    if count > MAX_DOMAIN_ID:
        raise ValueError(f"at most {MAX_DOMAIN_ID} ROS runs at once (ROS_DOMAIN_ID is 0..{MAX_DOMAIN_ID})")
    return [(base + DOMAIN_OFFSET + n) % (MAX_DOMAIN_ID + 1) for n in range(count)]


DOMAIN_OFFSET = 101


#: The largest ROS_DOMAIN_ID Fast DDS accepts (its port arithmetic: 7400 + 250 * domain < 65536).
MAX_DOMAIN_ID = 232


def run_point_on_a_free_domain(point: Point, out: Path, engine: str, processes: int | None, domains: DomainIds | None) -> str:
    """:func:`run_point` on a domain ID of its own while it runs (ROS runs in parallel must never meet)."""
    if engine != "ros" or domains is None:
        return run_point(point, out, engine, processes)
    domain_id = domains.get()
    try:
        return run_point(point, out, engine, processes, domain_id)
    finally:
        domains.put(domain_id)


def point_cost(point: Point, out: Path) -> int:
    """What a point costs to run, relatively: vehicles times steps (the reference engine's work, and the network's)."""
    config = point_config(point, out)
    return config.params.N * config.num_steps
