"""spawn_platoon: the command line of a run on the network: its flags checked, then its processes started
(:mod:`.launcher`) or its parameters written for a ROS 2 install (``--write-params``)."""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from collections.abc import Mapping
from pathlib import Path

from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.common import run_rules
from platoon_core.common.errors import ParameterError
from platoon_core.common.paths import check_output_file, claim_run_directory, release_run_directory
from platoon_core.common.run_rules import Mode
from platoon_core.graph import contract as graph_contract
from platoon_core.graph.authentication import KEY_FILE_VARIABLE, RunKeyError, new_key_command, read_key
from platoon_core.graph.streams import DEFAULT_WINDOW
from platoon_core.run.config import RunConfig
from platoon_nodes import discovery, environment, foxglove_bridge, topics
from platoon_nodes.discovery import Discovery
from platoon_nodes.launcher import Layout, run_platoon
from platoon_nodes.plan import params_yaml, run_parameters
from platoon_nodes.process import DEFAULT_THREAD_PRIORITY, check_thread_priority, parse_indices

NAMESPACE = re.compile(r"(/[A-Za-z][A-Za-z0-9_]*)+")

#: What ``spawn_platoon.py --help`` says it does.
DESCRIPTION = (
    "Start a distributed platoon: the supervisor and N vehicle nodes over K processes. It records the run as a bag "
    "in --out/--name, shows progress, prints a summary and exits with the run's status; Ctrl-C stops every process "
    "it started and keeps the bag."
)

#: Vehicle nodes one launcher starts: each costs ~0.3 s to create and ~2 MiB; 1000 already take minutes to start.
MAX_NETWORK_VEHICLES = 1000


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="spawn_platoon.py", description=DESCRIPTION)
    add_run_arguments(parser)
    layout = parser.add_argument_group("processes")
    layout.add_argument("--processes", type=int, default=None, help="processes the vehicles are spread over (1..N; default min(N, 2))")
    layout.add_argument("--vehicles", default=None, metavar="A-B", help="start only these vehicles (for several hosts)")
    layout.add_argument("--no-supervisor", action="store_true", help="start no supervisor (another host runs it)")
    layout.add_argument("--discovery", type=Discovery, choices=list(Discovery), default=Discovery.AUTO, help=discovery.HELP)
    layout.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: the environment's, else 0)")
    layout.add_argument(
        "--window", type=int, default=DEFAULT_WINDOW, help=f"lockstep flow-control window in steps (default {DEFAULT_WINDOW})"
    )
    layout.add_argument("--delay-ms", type=float, default=0.0, help="realtime: per-link delay [ms]")
    layout.add_argument("--loss", type=float, default=0.0, help="realtime: per-link loss probability [0, 1)")
    layout.add_argument(
        "--thread-priority",
        type=int,
        default=DEFAULT_THREAD_PRIORITY,
        metavar="PRIORITY",
        help="realtime: SCHED_FIFO priority 1..99 of each vehicle process's control loop, where the system permits it; "
        f"0 keeps the default scheduler (default {DEFAULT_THREAD_PRIORITY})",
    )
    layout.add_argument("--namespace", default=topics.DEFAULT_NAMESPACE, help="namespace of every platoon topic (default /platoon)")
    layout.add_argument("--run-id", default=None, help="run ID shared by every host of one platoon (default: a random one)")
    layout.add_argument(
        "--run-key",
        metavar="FILE",
        default=None,
        help="the run's secret key (64 hex digits in a file of mode 0600) shared by every host of one platoon; every "
        "message is tagged with it and refused without its tag (default: a key drawn for this run; required with "
        "--vehicles or --no-supervisor)",
    )
    foxglove_bridge.add_argument(layout, "the run")
    layout.add_argument(
        "--liveness-timeout",
        type=float,
        default=10.0,
        metavar="SECONDS",
        help="a vehicle without a step for this long is lost (default 10)",
    )
    layout.add_argument(
        "--startup-timeout",
        type=float,
        default=None,
        metavar="SECONDS",
        help="how long the supervisor waits for every vehicle's first state, and then for discovery to match its own "
        "endpoints (another host still starting; default "
        f"{discovery.STARTUP_TIMEOUT:.0f}, over a discovery server {discovery.SERVER_STARTUP_PER_PROCESS:.0f} per process if longer)",
    )
    layout.add_argument(
        "--full-nodes",
        action="store_true",
        help="nodes with rosout and parameter services (for ros2 param, rqt_console; slower discovery)",
    )
    layout.add_argument("--quiet", action="store_true", help="no progress display")
    layout.add_argument(
        "--write-params",
        metavar="FILE",
        default=None,
        help="write every node's parameters for this run to FILE and exit (for ros2 launch / ros2 run on a ROS 2 install)",
    )
    return parser


def run_config(args: argparse.Namespace) -> RunConfig:
    """The run the flags describe, with the fields only the launcher has flags for (the link, the run ID)."""
    config = config_from_args(args, window=args.window, delay_ms=args.delay_ms, loss=args.loss, run_id=args.run_id)
    if config.roster is not None and config.mode == Mode.REALTIME:
        raise ParameterError("manoeuvre", "a platoon changes at a step boundary: --mode lockstep (the default) runs manoeuvres")
    return config


def check_layout(args: argparse.Namespace, N: int) -> Layout:
    if N > MAX_NETWORK_VEHICLES:
        raise ParameterError("N", f"the distributed platoon starts at most {MAX_NETWORK_VEHICLES} vehicle nodes; simulate.py runs larger N")
    indices = parse_indices(args.vehicles) if args.vehicles else list(range(1, N + 1))
    if indices[-1] > N:
        raise ParameterError("vehicles", f"must lie in 1..{N} (the run's vehicles, those that enter too), got {args.vehicles}")
    processes = args.processes if args.processes is not None else min(len(indices), 2)
    if not 1 <= processes <= len(indices):
        raise ParameterError("processes", f"must be in 1..{len(indices)} (the vehicles started), got {processes}")
    whole_run = not args.no_supervisor and args.vehicles is None
    found_by = discovery.choose(args.discovery, processes, os.environ, whole_run)
    check_thread_priority(args.thread_priority)
    if args.domain_id is not None:
        run_rules.domain_id(args.domain_id)
    if args.startup_timeout is None:  # the default depends on the layout: filled in here, for every later use of args
        args.startup_timeout = discovery.startup_timeout(found_by, processes)
    for name in ("liveness_timeout", "startup_timeout"):
        if not (math.isfinite(value := getattr(args, name)) and value > 0):
            raise ParameterError(name.replace("_", "-"), f"must be > 0 s, got {value}")
    if (problem := foxglove_bridge.check_port(args.foxglove)) is not None:
        raise ParameterError("foxglove", problem)
    if not NAMESPACE.fullmatch(args.namespace):
        raise ParameterError("namespace", f"must be an absolute ROS namespace such as /platoon, got {args.namespace!r}")
    graph_contract.check_namespace_length(args.namespace, N, services=args.full_nodes)
    check_run_key(args)
    return Layout(indices, processes, found_by)


def check_run_key(args: argparse.Namespace) -> None:
    """``--run-key`` a usable key file, and given wherever another host runs part of the run."""
    if args.run_key is None:
        if args.vehicles is not None or args.no_supervisor:
            command = new_key_command("run.key")
            raise ParameterError(
                "run-key",
                f"is needed with --vehicles or --no-supervisor: every host of one run shares its key (`{command}`, copied to each)",
            )
        return
    try:
        read_key(args.run_key)
    except RunKeyError as error:
        raise ParameterError("run-key", str(error)) from None


def with_domain(environ: Mapping[str, str], domain_id: int | None) -> dict[str, str]:
    """The environment of the run's processes: ``environ``, with ``--domain-id`` (checked) for its ROS_DOMAIN_ID if given."""
    return {**environ, "ROS_DOMAIN_ID": str(domain_id)} if domain_id is not None else dict(environ)


PARAMS_HEADER = """\
# Parameters of every node of one platoon run, written by `spawn_platoon.py {flags}`.
# On a ROS 2 install (platoon_msgs and platoon_nodes built in a colcon workspace):
#   ros2 launch platoon_nodes platoon.launch.py params_file:={file}
# or, node by node (several vehicles share a process; any split of 1..{N} works), every node given the run's
# key file (mode 0600; `{key_command}`):
#   export {key_variable}=$PWD/run.key
#   ros2 run platoon_nodes supervisor --ros-args --params-file {file}
#   ros2 run platoon_nodes vehicle --indices 1-{N} --ros-args --params-file {file}
# The bag goes to the supervisor's `bag` parameter, relative to where the supervisor starts.
"""


def write_params(parser: argparse.ArgumentParser, args: argparse.Namespace, config: RunConfig, bag: Path) -> int:
    """``--write-params FILE``: the run's params file, and nothing started."""
    try:
        target = check_output_file("write-params", args.write_params)
    except ParameterError as error:
        parser.error(f"argument --{error.name}: {error.reason}")
    flags = " ".join(sys.argv[1:]) if sys.argv[1:] else "..."
    key = {"key_command": new_key_command("run.key"), "key_variable": KEY_FILE_VARIABLE}
    header = PARAMS_HEADER.format(flags=flags, file=target.name, N=config.vehicles, **key)
    try:
        target.write_text(header + params_yaml(run_parameters(args, config, bag)))
    except OSError as error:
        parser.error(f"argument --write-params: cannot write {target}: {error.strerror}")
    if not args.quiet:
        print(f"wrote the parameters of run {config.run_id} ({config.vehicles} vehicles) to {target}")
    return 0


def main(argv: list[str] | None = None, launched: float | None = None) -> int:
    """Run a platoon; ``launched`` is when the calling script started (time.monotonic), for the start-up time."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = run_config(args)
        layout = check_layout(args, config.vehicles)  # every vehicle node of the run, those that enter too
    except ParameterError as error:
        parser.error(environment.describe(error) if error.name in environment.VARIABLES else f"argument --{error.name}: {error.reason}")
    bag = Path(args.out) / config.name
    if args.write_params is not None:
        return write_params(parser, args, config, bag)
    try:
        ros_env = environment.ros_environment(with_domain(os.environ, args.domain_id))
    except ParameterError as error:
        parser.error(environment.describe(error))
    if not args.no_supervisor:
        try:
            claim_run_directory(args.out, config.name)
        except ParameterError as error:
            parser.error(f"argument --{error.name}: {error.reason}")

    try:
        return run_platoon(args, config, layout, ros_env, bag, launched)
    finally:  # after the run and its salvage: a sweep sharing --out must not remove a bag still being rewritten
        if not args.no_supervisor:
            release_run_directory(bag)
