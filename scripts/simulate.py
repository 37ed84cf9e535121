#!/usr/bin/env python3
"""Centralized reference run, with the flags and the bag output of spawn_platoon.py.

python scripts/simulate.py --N 30 --hp 0.5 [--integrator continuous]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _venv import ensure_venv, exit_with

ensure_venv()

import numpy as np  # noqa: E402

from platoon_core.cli.run_flags import add_run_arguments, config_from_args  # noqa: E402
from platoon_core.common.children import interrupt_at_checks  # noqa: E402
from platoon_core.common.errors import ParameterError  # noqa: E402
from platoon_core.common.paths import claim_run_directory, release_run_directory  # noqa: E402
from platoon_core.common.run_rules import Status  # noqa: E402
from platoon_core.graph.streams import DEFAULT_WINDOW  # noqa: E402
from platoon_core.run.record import reference_run  # noqa: E402
from platoon_core.run.simulate import Model  # noqa: E402
from platoon_core.study.metrics import summary  # noqa: E402


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="simulate.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_run_arguments(parser)
    parser.add_argument(
        "--integrator", default=Model.SAMPLED.value, choices=tuple(Model), help="sampled-data (as the nodes) or continuous-time"
    )
    parser.add_argument("--window", type=int, default=DEFAULT_WINDOW, help="recorded flow-control window (as spawn_platoon.py)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = config_from_args(args, window=args.window)
    except ParameterError as error:
        parser.error(f"argument --{error.name}: {error.reason}")
    if args.integrator == Model.CONTINUOUS and (refused := config.continuous_refusal()):
        parser.error(f"argument --integrator: {refused}")
    try:
        directory = claim_run_directory(args.out, config.name)
    except ParameterError as error:
        parser.error(f"argument --{error.name}: {error.reason}")
    started = time.monotonic()
    try:
        with interrupt_at_checks() as check:  # SIGTERM as Ctrl-C, at the run's next step or chunk: the bag is finished as interrupted
            trajectory, bag, status, message = reference_run(config, directory, Model(args.integrator), interrupt=check)
            check()  # a stop after the last check: the bag is whole, and the tool still ends as stopped
    finally:  # stopped (Ctrl-C) or failed before its bag existed: no empty directory left to refuse the next run's --name
        release_run_directory(directory)
    s = summary(trajectory)
    print(f"run: {status}: {message}")
    print(f"bag: {directory}  ({bag.message_count} messages, {time.monotonic() - started:.1f} s)")
    if config.paper_model and config.roster is None:
        print(
            f"max |Delta| = {s['max_abs_spacing_error']:.4g} m, max |F| = {s['max_abs_control_force']:.4g} N, H_max = {s['h_max']:.4g} J, "
            f"bound = {s['energy_bound']:.4g} ({'held' if s['bound_held'] else 'VIOLATED'}), sigma_min = {s['sigma_min']:.4g}"
        )
    else:  # the paper's energy and bound are about its law on its vehicles
        errors = np.abs(trajectory.spacing_error)
        model = f"law {config.law.spec} over {config.topology.spec} on {config.dynamics.spec}"
        print(f"{model}: max |e| = {np.nanmax(errors):.4g} m, max |u| = {s['max_abs_control_force']:.4g} N")
    return Status(status).exit_code  # as spawn_platoon.py exits: 0, or 3 (diverged), 8 (collided)


if __name__ == "__main__":
    exit_with(main)
