#!/usr/bin/env python3
"""Run a grid of platoon runs (resumable), then analyse how they scale with N.

    python scripts/sweep.py --out runs/sweep --N 5,10,20,40 --hp 0,0.5 --hd 0,0.2 --leader step
    python scripts/sweep.py --preset paper                  the paper's Section "Examples and simulations"

--engine reference runs the centralized simulator in this process; --engine ros
runs spawn_platoon.py for each point. A run whose bag says it completed (or
diverged) is skipped on the next call; a partial one is removed and run again.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import re
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _venv import ensure_venv

ensure_venv()

import yaml  # noqa: E402
from rich.progress import track  # noqa: E402

from platoon_core.bag import load_yaml  # noqa: E402
from platoon_core.bagread import BagError, read_config  # noqa: E402
from platoon_core.params import ParameterError  # noqa: E402
from platoon_core.paths import check_output_directory  # noqa: E402
from platoon_core.record import reference_run  # noqa: E402
from platoon_core.run import RunConfig, add_run_arguments, config_from_args  # noqa: E402

SCRIPTS = Path(__file__).resolve().parent
DONE = ("completed", "diverged")
T = TypeVar("T")


@dataclass(frozen=True)
class Point:
    """One run of the grid: its name and the spawn_platoon.py / simulate.py flags."""

    name: str
    flags: tuple[str, ...]


def grid(Ns: list[int], hps: list[float], hds: list[float], leaders: list[str], disturbances: list[str], common: list[str]) -> list[Point]:
    """Every combination; a point's name is readable, and unique to its full set of flags (a digest of them)."""
    points = []
    for N, hp, hd, leader, disturbance in itertools.product(Ns, hps, hds, leaders, disturbances):
        label = re.sub(r"[^A-Za-z0-9.]+", "-", f"{leader}_{disturbance}").strip("-")[:80]
        flags = ("--N", str(N), "--hp", repr(hp), "--hd", repr(hd), "--leader", leader, "--disturbance", disturbance, *common)
        digest = hashlib.sha256("\0".join(flags).encode()).hexdigest()[:10]
        points.append(Point(f"N{N:04d}_hp{hp:.15g}_hd{hd:.15g}_{label}_{digest}", flags))
    return points


#: The paper's set-ups (r = a = m = 1, zero spacing and initial states): SPSV, SPAV (hp = 0.5), APAV (hp = 0.5, hd = 0.2).
PAPER_CONFIGS = ((0.0, 0.0), (0.5, 0.0), (0.5, 0.2))


def paper_points(engine: str) -> list[Point]:
    """Leader step (N up to 150) and the momentum-parallel worst-case input (T_f in {200, 1000, 10000}, N up to 200)."""
    points: list[Point] = []
    step_Ns = [10, 20, 40, 80, 150] if engine == "reference" else [5, 10, 20]
    duration = "1500" if engine == "reference" else "400"
    for hp, hd in PAPER_CONFIGS:
        points += grid(step_Ns, [hp], [hd], ["step:speed=1"], ["none"], ["--dt", "0.1", "--duration", duration])
    worst_Ns = [25, 50, 100, 200] if engine == "reference" else [5, 10, 20]
    for tf in (200, 1000, 10000) if engine == "reference" else (200,):
        for hp in (0.0, 0.5):
            common = ["--leader", "constant:speed=0", "--dt", "0.25", "--duration", str(1.2 * tf)]
            points += grid(worst_Ns, [hp], [0.0], ["constant:speed=0"], [f"worst:tf={tf}"], common[2:])
    return points


def status_of(directory: Path) -> str | None:
    try:
        info = load_yaml((directory / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return str(info["custom_data"]["status"])
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return None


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


def run_point(point: Point, out: Path, engine: str, processes: int | None) -> str:
    directory = out / point.name
    requested = point_config(point, out)
    if status_of(directory) in DONE:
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
        reference_run(requested, directory)
    else:
        layout = ["--processes", str(processes)] if processes else []
        result = subprocess.run(
            [sys.executable, str(SCRIPTS / "spawn_platoon.py"), *flags, *layout, "--quiet"], capture_output=True, text=True
        )
        if result.returncode not in (0, 3):
            raise RuntimeError(f"{point.name}: spawn_platoon.py exited {result.returncode}: {result.stdout}{result.stderr}")
    return status_of(directory) or "unknown"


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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sweep.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--preset", choices=("paper",), default=None, help="a predefined grid (the paper's simulations)")
    parser.add_argument("--engine", choices=("reference", "ros"), default="reference")
    parser.add_argument("--N", type=numbers(int), default=[5, 10, 20, 40])
    parser.add_argument("--hp", type=numbers(float), default=[0.0, 0.5])
    parser.add_argument("--hd", type=numbers(float), default=[0.0])
    parser.add_argument("--leader", action="append", default=None, help="leader profile (repeat for several)")
    parser.add_argument("--disturbance", action="append", default=None, help="disturbance profile (repeat for several)")
    parser.add_argument("--dt", type=float, default=0.05)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--processes", type=int, default=None, help="--engine ros: vehicle processes per run")
    parser.add_argument("--out", default=None, help="directory of the runs (default runs/sweep, or runs/paper-<engine>)")
    parser.add_argument("--no-analysis", action="store_true", help="only run the grid")
    args = parser.parse_args(argv)
    if args.preset:
        points = paper_points(args.engine)
        out = Path(args.out or f"runs/paper-{args.engine}")
    else:
        common = ["--dt", str(args.dt), "--duration", str(args.duration)]
        points = grid(args.N, args.hp, args.hd, args.leader or ["step:speed=1"], args.disturbance or ["none"], common)
        out = Path(args.out or "runs/sweep")
    # check every point before running any: a typo must not surface an hour in
    check = argparse.ArgumentParser(prog="sweep.py")
    add_run_arguments(check)
    for point in points:
        try:
            config = config_from_args(check.parse_args(list(point.flags)))
        except ParameterError as error:
            parser.error(f"argument --{error.name}: {error}")
        if args.engine == "ros" and args.processes is not None and not 1 <= args.processes <= config.params.N:
            parser.error(f"argument --processes: must be in 1..N for every run of the grid, and one has N = {config.params.N}")
    try:
        check_output_directory("out", out)
    except ParameterError as error:
        parser.error(f"argument --out: {error}")
    outcomes: dict[str, int] = {}
    for point in track(points, description=f"sweep ({args.engine})"):
        outcome = run_point(point, out, args.engine, args.processes)
        outcomes[outcome] = outcomes.get(outcome, 0) + 1
    print(f"sweep: {len(points)} runs in {out}: " + ", ".join(f"{v} {k}" for k, v in sorted(outcomes.items())))
    if args.no_analysis:
        return 0
    analysis = out / "analysis"
    runs = [str(out / p.name) for p in points]
    result = subprocess.run([sys.executable, str(SCRIPTS / "analyze.py"), *runs, "--scaling", "--reuse", "--out", str(analysis)])
    if result.returncode == 0 and args.preset:
        # the paper's N_stab map (theory only), next to the report
        theory = [sys.executable, str(SCRIPTS / "theory.py"), "stability-map", "--n-max", "12", "--grid", "41"]
        result = subprocess.run([*theory, "--png", str(analysis / "n_stab.png")], stdout=subprocess.DEVNULL)
    return result.returncode


if __name__ == "__main__":
    sys.exit(main())
