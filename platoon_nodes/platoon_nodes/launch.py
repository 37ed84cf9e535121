"""spawn_platoon: start the supervisor and the vehicle processes of one run, and clean up after them."""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any, NamedTuple, cast

import yaml

from platoon_core import foxglove_layout, graph_contract, run_rules
from platoon_core.bag import load_yaml
from platoon_core.bagfile import BagError
from platoon_core.children import die_with_parent
from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.contract import DEFAULT_WINDOW
from platoon_core.params import ParameterError
from platoon_core.paths import check_output_file, claim_run_directory, release_run_directory
from platoon_core.run import RunConfig
from platoon_core.run_rules import RECORDING, Mode, Status
from platoon_core.salvage import salvage
from platoon_core.vehicle_stepper import vehicle_parameters
from platoon_nodes import discovery, environment, foxglove_bridge, middleware, topics
from platoon_nodes.discovery import Discovery, DiscoveryServer
from platoon_nodes.forked import ForkedProcess
from platoon_nodes.lean import FULL_NODES
from platoon_nodes.process import DEFAULT_THREAD_PRIORITY, check_thread_priority, fifo_scheduling_refused, parse_indices

NAMESPACE = re.compile(r"(/[A-Za-z][A-Za-z0-9_]*)+")

#: Vehicle nodes one launcher starts: each costs ~0.3 s to create and ~2 MiB; 1000 already take minutes to start.
MAX_NETWORK_VEHICLES = 1000


class Layout(NamedTuple):
    """Where a run's vehicles go: the indices this launcher starts, over how many processes, found how."""

    indices: list[int]
    processes: int
    discovery: Discovery


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="spawn_platoon.py", description=__doc__)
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
    return config_from_args(args, window=args.window, delay_ms=args.delay_ms, loss=args.loss, run_id=args.run_id)


def check_layout(args: argparse.Namespace, N: int) -> Layout:
    if N > MAX_NETWORK_VEHICLES:
        raise ParameterError("N", f"the distributed platoon starts at most {MAX_NETWORK_VEHICLES} vehicle nodes; simulate.py runs larger N")
    indices = parse_indices(args.vehicles) if args.vehicles else list(range(1, N + 1))
    if indices[-1] > N:
        raise ParameterError("vehicles", f"must lie in 1..N = {N}, got {args.vehicles}")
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
    return Layout(indices, processes, found_by)


def with_domain(environ: Mapping[str, str], domain_id: int | None) -> dict[str, str]:
    """The environment of the run's processes: ``environ``, with ``--domain-id`` (checked) for its ROS_DOMAIN_ID if given."""
    return {**environ, "ROS_DOMAIN_ID": str(domain_id)} if domain_id is not None else dict(environ)


def node_parameters(config: RunConfig, bag: Path, namespace: str) -> dict[str, Any]:
    """The params file: one section per node, keyed by its fully qualified name."""
    fields = config.to_message_fields()
    sections: dict[str, Any] = {
        f"{namespace}/supervisor": {"ros__parameters": {**fields, "num_vehicles": config.params.N, "bag": str(bag)}}
    }
    for index, parameters in enumerate(vehicle_parameters(config), start=1):
        sections[f"{namespace}/vehicle_{index}"] = {"ros__parameters": parameters}
    return sections


def run_parameters(args: argparse.Namespace, config: RunConfig, bag: Path) -> dict[str, Any]:
    """Every node's parameters for a run started with ``args``: the config's, and the supervisor's watch settings."""
    sections = node_parameters(config, bag, args.namespace)
    supervisor = sections[f"{args.namespace}/supervisor"]["ros__parameters"]
    supervisor.update(liveness_timeout=args.liveness_timeout, startup_timeout=args.startup_timeout)
    if args.foxglove:
        supervisor["foxglove_port"] = args.foxglove
    return sections


PARAMS_HEADER = """\
# Parameters of every node of one platoon run, written by `spawn_platoon.py {flags}`.
# On a ROS 2 install (platoon_msgs and platoon_nodes built in a colcon workspace):
#   ros2 launch platoon_nodes platoon.launch.py params_file:={file}
# or, node by node (several vehicles share a process; any split of 1..{N} works):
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
    header = PARAMS_HEADER.format(flags=flags, file=target.name, N=config.params.N)
    try:
        target.write_text(header + params_yaml(run_parameters(args, config, bag)))
    except OSError as error:
        parser.error(f"argument --write-params: cannot write {target}: {error.strerror}")
    if not args.quiet:
        print(f"wrote the parameters of run {config.run_id} ({config.params.N} vehicles) to {target}")
    return 0


class _ParamsDumper(yaml.SafeDumper):
    """Quotes every string: rcl's params parser would read an unquoted ``6953719e167`` (a run ID) as a double."""


def _quoted(dumper: yaml.SafeDumper, value: str) -> yaml.ScalarNode:
    return dumper.represent_scalar("tag:yaml.org,2002:str", value, style='"')


_ParamsDumper.add_representer(str, _quoted)


def params_yaml(sections: dict[str, Any]) -> str:
    """The params file's text, with types that rcl reads back as they were written."""
    return yaml.dump(sections, Dumper=_ParamsDumper, sort_keys=False)


def launch_plan(
    namespace: str, indices: list[int], processes: int, supervisor: bool = True, thread_priority: int = DEFAULT_THREAD_PRIORITY
) -> list[tuple[str, list[str]]]:
    """The processes of a platoon: (executable of platoon_nodes, its arguments before ``--ros-args``).

    One plan for both ways to start a run: this launcher (``python -m platoon_nodes.<executable>``) and, on a
    ROS 2 install, ``launch/platoon.launch.py`` (launch_ros Nodes of the same executables).
    """
    plan = [("supervisor", ["--namespace", namespace])] if supervisor else []
    vehicle = ["--namespace", namespace, "--thread-priority", str(thread_priority)]
    plan += [("vehicle", ["--indices", f"{group[0]}-{group[-1]}", *vehicle]) for group in split(indices, processes)]
    return plan


def realtime_priority(args: argparse.Namespace, config: RunConfig) -> int:
    """The vehicles' SCHED_FIFO priority: the flag's in realtime mode where permitted (else 0, said once), 0 in lockstep."""
    if config.mode != Mode.REALTIME or not args.thread_priority:
        return 0
    refused = fifo_scheduling_refused(args.thread_priority)
    if refused is not None:
        print(f"spawn_platoon.py: warning: {refused}; the vehicles run under the default scheduler", file=sys.stderr)
        return 0
    return int(args.thread_priority)


def split(indices: list[int], parts: int) -> list[list[int]]:
    """Contiguous, nearly equal groups (neighbours share a process where possible)."""
    size, extra = divmod(len(indices), parts)
    groups, start = [], 0
    for part in range(parts):
        end = start + size + (1 if part < extra else 0)
        groups.append(indices[start:end])
        start = end
    return groups


class Progress:
    """Renders the supervisor's JSON progress lines on a terminal."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.final: dict[str, Any] | None = None
        self.tty = sys.stderr.isatty()

    def follow(self, stream: IO[str]) -> None:
        for line in stream:
            try:
                data = json.loads(line)
            except json.JSONDecodeError:
                sys.stderr.write(line)
                continue
            if "status" in data:
                self.final = data
            if not self.quiet:
                text = f"step {data['step']}/{data['num_steps']}  t = {data['sim_time']:.2f} s  {data['steps_per_s']:.0f} steps/s"
                sys.stderr.write(("\r" + text + "   ") if self.tty else text + "\n")
                sys.stderr.flush()
        if self.tty and not self.quiet:
            sys.stderr.write("\n")


def start_node(executable: str, arguments: list[str], env: dict[str, str], fork: bool) -> subprocess.Popen[str] | ForkedProcess:
    """A process running ``executable`` of platoon_nodes: a new interpreter, or forked from this one.

    Forked where it was measured to matter: over a discovery server, 30 vehicle processes reached their first
    step in 5.5 s forked and 19.1 s as new interpreters (each spends ~0.9 s of CPU importing before its node
    exists; BENCHMARKS.md). With LOCALHOST discovery, which bounds that start-up, the two were alike (9.7 and
    9.8 s), and a new interpreter keeps ``ps`` and ``/proc`` showing the node's own command and environment.
    """
    if not fork:
        command = [sys.executable, "-m", f"platoon_nodes.{executable}", *arguments]
        return subprocess.Popen(command, env=env, start_new_session=True, preexec_fn=die_with_parent, text=True)
    # imported here, not at the top: --help and --write-params do not pay for rclpy (0.3 s)
    module = importlib.import_module(f"platoon_nodes.{executable}")
    main = cast(Callable[[list[str]], int], module.main)
    name = " ".join([executable, *arguments[1:2]])  # "vehicle 3-5"
    return ForkedProcess(main, [executable, *arguments], env, die_with_parent, name)


def bag_status(bag: Path) -> str | None:
    try:
        return str(load_yaml((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]["status"])
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return None


def run_outcome(code: int, status: str | None, interrupted: bool) -> tuple[int, bool]:
    """The exit code of a run whose supervisor exited with ``code``, and whether its bag needs salvage.

    A closed bag says how the run ended, even if the supervisor died after
    closing it (its teardown cut short); a bag still recording, or none after a
    Ctrl-C, means the supervisor died first.
    """
    if status in tuple(Status):
        return Status(status).exit_code, False
    if code < 0 or status == RECORDING or (interrupted and status is None):
        return code, True
    return code, False


def salvage_bag(bag: Path, code: int, interrupted: bool) -> dict[str, Any]:
    """The supervisor died without closing the bag: make the bag whole and say so.

    A Ctrl-C that reaches the supervisor while it is still starting (before it
    handles signals) kills it; that run was interrupted, not lost.
    """
    how = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exited with {code} without closing the bag"
    status = Status.INTERRUPTED if interrupted else Status.SUPERVISOR_LOST
    if interrupted:
        message = f"stopped by a signal while the supervisor was starting ({how})"
    else:
        message = f"the supervisor died ({how}); the bag holds everything recorded up to then"
    if not (bag / "metadata.yaml").exists():
        return {"status": status, "message": f"{message}; nothing was recorded yet"}
    try:
        kept = salvage(bag, status, message)
    except (BagError, OSError) as error:
        return {"status": status, "message": f"{message}; the bag could not be salvaged: {error}"}
    return {"status": status, "message": f"{message} ({kept} messages)"}


def stop_processes(processes: Sequence[subprocess.Popen[Any] | ForkedProcess], grace: float = 5.0) -> None:
    """SIGTERM, then SIGKILL what is still there after ``grace`` seconds.

    SIGTERM rather than SIGINT: a node handles both alike once it runs, and a
    child still importing (Ctrl-C right after the start) ends quietly on SIGTERM
    instead of printing a KeyboardInterrupt traceback.
    """
    for proc in processes:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace
    for proc in processes:
        try:
            proc.wait(timeout=max(deadline - time.monotonic(), 0.1))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def main(argv: list[str] | None = None, launched: float | None = None) -> int:
    """Run a platoon; ``launched`` is when the calling script started (time.monotonic), for the start-up time."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = run_config(args)
        layout = check_layout(args, config.params.N)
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


def run_platoon(
    args: argparse.Namespace, config: RunConfig, layout: Layout, ros_env: dict[str, str], bag: Path, launched: float | None
) -> int:
    """Start the run's processes, wait for its end, salvage its bag if the supervisor died; the exit code."""
    indices, processes, found_by = layout
    workdir = tempfile.TemporaryDirectory(prefix="platoon-")
    lease = (discovery.SERVER_LEASE, Path(workdir.name) / "fastdds_profiles.xml") if found_by == Discovery.SERVER else None
    env = middleware.environment(ros_env, lease)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    if args.full_nodes:
        env[FULL_NODES] = "1"
    params_file = Path(workdir.name) / "params.yaml"
    sections = run_parameters(args, config, bag.resolve())
    if args.foxglove:
        if not args.quiet:
            layout_file = bag / foxglove_layout.FILE_NAME
            print(f"foxglove: open ws://127.0.0.1:{args.foxglove} in Foxglove (layout: {layout_file})", file=sys.stderr)
    params_file.write_text(params_yaml(sections))
    ros_args = ["--ros-args", "--params-file", str(params_file)]
    python = sys.executable

    started = time.monotonic() if launched is None else launched
    children: list[subprocess.Popen[str] | ForkedProcess] = []
    supervisor: subprocess.Popen[str] | None = None
    progress = Progress(args.quiet)
    interrupted: list[int] = []

    def on_signal(number: int, _frame: object) -> None:
        interrupted.append(number)
        if supervisor is not None and supervisor.poll() is None:
            supervisor.send_signal(signal.SIGTERM)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    code = 130  # what a Ctrl-C before anything started leaves
    server = DiscoveryServer(preexec_fn=die_with_parent) if found_by == Discovery.SERVER else None
    server_failure: str | None = None
    if server is not None:
        env = server.client_environment(env)
    try:
        plan = launch_plan(args.namespace, indices, processes, not args.no_supervisor, realtime_priority(args, config))
        supervisor_arguments = plan.pop(0)[1] if not args.no_supervisor else []
        # The vehicle processes first: they may be forked, and a fork must come before this process starts a thread.
        for executable, arguments in plan:
            if interrupted:
                break
            children.append(start_node(executable, [*arguments, *ros_args], env, fork=server is not None))
        if server is not None and not interrupted:
            try:
                # the run's participant settings (socket buffers, lease), unless the user has Fast DDS profiles of their own
                users = middleware.PROFILES_VARIABLE in os.environ
                profiles = (
                    None if users else middleware.for_server(Path(env[middleware.PROFILES_VARIABLE]), Path(workdir.name) / "server.xml")
                )
                server.start(os.environ, profiles)
            except RuntimeError as error:
                server_failure = str(error)
                return Status.ERROR.exit_code
            if not args.quiet:
                hint = f"{server.inspect_hint()} scripts/topic.py list"
                print(f"discovery: a Fast DDS discovery server at {server.address} (to inspect: {hint})", file=sys.stderr)
        if not args.no_supervisor and not interrupted:
            supervisor = subprocess.Popen(
                [python, "-m", "platoon_nodes.supervisor", *supervisor_arguments, *ros_args],
                env=env,
                stdout=subprocess.PIPE,
                text=True,
                start_new_session=True,
                preexec_fn=die_with_parent,
            )
            reader = threading.Thread(target=progress.follow, args=(supervisor.stdout,), daemon=True)
            reader.start()
        if interrupted and supervisor is not None:
            supervisor.send_signal(signal.SIGTERM)  # the signal came while it was being started: on_signal missed it
        if supervisor is not None:
            code = supervisor.wait()
            reader.join(timeout=5)
        elif children:
            while not interrupted and all(c.poll() is None for c in children):
                time.sleep(0.2)
            code = 130 if interrupted else max((c.returncode or 0) for c in children)
    finally:
        stop_processes([*([supervisor] if supervisor is not None else []), *children])
        if server is not None and server.process is not None:
            stop_processes([server.process])  # after the nodes: a node still running would lose its discovery and stall
        if server_failure is not None:
            print(f"spawn_platoon.py: error: {server_failure}", file=sys.stderr)
        workdir.cleanup()
    wall = time.monotonic() - started
    if supervisor is None:
        if interrupted and not args.no_supervisor:
            print("run: interrupted: stopped before the supervisor started; nothing was recorded")
        return code  # vehicles only (the supervisor runs elsewhere), or stopped before the supervisor started
    final = progress.final or {}
    if final.get("status") == Status.REFUSED:
        print(f"spawn_platoon.py: error: {final.get('message')}", file=sys.stderr)
        return Status.REFUSED.exit_code
    code, lost = run_outcome(code, bag_status(bag), bool(interrupted))
    if lost:
        final = salvage_bag(bag, code, bool(interrupted))
        code = Status(final["status"]).exit_code
    print(f"run: {final.get('status', 'failed')}: {final.get('message', 'the supervisor ended without a report')}")
    from platoon_nodes.summary import print_summary  # only now: its analysis imports (scipy) would delay the start

    print_summary(bag, wall)
    if "first_step_monotonic" in final:
        print(f"start-up:     {final['first_step_monotonic'] - started:.1f} s to the first step")
        print(f"running:      {final['running_steps_per_s']:.0f} steps/s after the first step")
    return code
