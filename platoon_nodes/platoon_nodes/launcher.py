"""The processes of one run on this host: started in order, watched to the end, and ended by PID whatever
happens; then how the run ended, its bag salvaged if the supervisor died, and its summary."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any, NamedTuple, cast

from platoon_core.bag import foxglove_layout
from platoon_core.common.children import die_with_parent
from platoon_core.common.run_rules import Status
from platoon_core.graph.authentication import KEY_FILE_VARIABLE, RunKey
from platoon_core.run.config import RunConfig
from platoon_nodes import discovery, middleware
from platoon_nodes.discovery import Discovery, DiscoveryServer
from platoon_nodes.environment import FULL_NODES
from platoon_nodes.forked import ForkedProcess
from platoon_nodes.outcome import bag_status, run_outcome, salvage_bag
from platoon_nodes.plan import launch_plan, params_yaml, realtime_priority, run_parameters


class Layout(NamedTuple):
    """Where a run's vehicles go: the indices this launcher starts, over how many processes, found how."""

    indices: list[int]
    processes: int
    discovery: Discovery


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


class ServerStartError(RuntimeError):
    """The discovery server did not start: the run ends before its supervisor starts."""


def run_key_file(given: str | None, workdir: Path) -> Path:
    """The run key's file: ``--run-key``'s, or a new key's in the run's private working directory (removed after)."""
    if given is not None:
        return Path(given).resolve()
    path = workdir / "run.key"
    RunKey.generate().write(path)
    return path


class RunProcesses:
    """The processes of one run on this host, and what a signal does to them.

    The vehicle processes start first: they may be forked, and a fork must come before this process starts a
    thread; then the discovery server where there is one, then the supervisor, whose progress lines are
    followed. A signal is passed on to the supervisor, which ends the run and closes the bag; :meth:`stop` ends
    whatever is left, the nodes before the discovery server (a node still running would lose its discovery).
    """

    def __init__(self, args: argparse.Namespace, config: RunConfig, layout: Layout, ros_env: dict[str, str], bag: Path, workdir: Path):
        self.args, self.layout, self.workdir = args, layout, workdir
        lease = (discovery.SERVER_LEASE, workdir / "fastdds_profiles.xml") if layout.discovery == Discovery.SERVER else None
        env = middleware.environment(ros_env, lease)
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        env["PYTHONUNBUFFERED"] = "1"
        if args.full_nodes:
            env[FULL_NODES] = "1"
        env[KEY_FILE_VARIABLE] = str(run_key_file(args.run_key, workdir))
        params_file = workdir / "params.yaml"
        params_file.write_text(params_yaml(run_parameters(args, config, bag.resolve())))
        self.ros_args = ["--ros-args", "--params-file", str(params_file)]
        self.plan = launch_plan(args.namespace, layout.indices, layout.processes, not args.no_supervisor, realtime_priority(args, config))
        self.server = DiscoveryServer(preexec_fn=die_with_parent) if layout.discovery == Discovery.SERVER else None
        self.env = self.server.client_environment(env) if self.server is not None else env
        self.children: list[subprocess.Popen[str] | ForkedProcess] = []
        self.supervisor: subprocess.Popen[str] | None = None
        self.reader: threading.Thread | None = None
        self.progress = Progress(args.quiet)
        self.interrupted: list[int] = []

    def on_signal(self, number: int, _frame: object) -> None:
        self.interrupted.append(number)
        if self.supervisor is not None and self.supervisor.poll() is None:
            self.supervisor.send_signal(signal.SIGTERM)

    def start(self) -> None:
        """Every process of the plan, unless a signal comes first (a ServerStartError if the discovery server fails)."""
        supervisor_arguments = self.plan.pop(0)[1] if not self.args.no_supervisor else []
        for executable, arguments in self.plan:
            if self.interrupted:
                return
            self.children.append(start_node(executable, [*arguments, *self.ros_args], self.env, fork=self.server is not None))
        if self.server is not None and not self.interrupted:
            self.start_server()
        if not self.args.no_supervisor and not self.interrupted:
            self.supervisor = subprocess.Popen(
                [sys.executable, "-m", "platoon_nodes.supervisor", *supervisor_arguments, *self.ros_args],
                env=self.env,
                stdout=subprocess.PIPE,
                text=True,
                start_new_session=True,
                preexec_fn=die_with_parent,
            )
            self.reader = threading.Thread(target=self.progress.follow, args=(self.supervisor.stdout,), daemon=True)
            self.reader.start()
        if self.interrupted and self.supervisor is not None:
            self.supervisor.send_signal(signal.SIGTERM)  # the signal came while it was being started: on_signal missed it

    def start_server(self) -> None:
        assert self.server is not None
        try:
            # the run's participant settings (socket buffers, lease), unless the user has Fast DDS profiles of their own
            users = middleware.PROFILES_VARIABLE in os.environ
            profiles = None if users else middleware.for_server(Path(self.env[middleware.PROFILES_VARIABLE]), self.workdir / "server.xml")
            self.server.start(os.environ, profiles)
        except RuntimeError as error:
            raise ServerStartError(str(error)) from error
        if not self.args.quiet:
            hint = f"{self.server.inspect_hint()} scripts/topic.py list"
            print(f"discovery: a Fast DDS discovery server at {self.server.address} (to inspect: {hint})", file=sys.stderr)

    def wait(self) -> int:
        """The supervisor's exit code; without one here, the vehicles' (or 130 on a signal)."""
        if self.supervisor is not None:
            code = self.supervisor.wait()
            if self.reader is not None:
                self.reader.join(timeout=5)
            return code
        while self.children and not self.interrupted and all(c.poll() is None for c in self.children):
            time.sleep(0.2)
        return 130 if self.interrupted or not self.children else max((c.returncode or 0) for c in self.children)

    def stop(self) -> None:
        stop_processes([*([self.supervisor] if self.supervisor is not None else []), *self.children])
        if self.server is not None and self.server.process is not None:
            stop_processes([self.server.process])


def run_platoon(
    args: argparse.Namespace, config: RunConfig, layout: Layout, ros_env: dict[str, str], bag: Path, launched: float | None
) -> int:
    """Start the run's processes, wait for its end, salvage its bag if the supervisor died; the exit code."""
    if args.foxglove and not args.quiet:
        layout_file = bag / foxglove_layout.FILE_NAME
        print(f"foxglove: open ws://127.0.0.1:{args.foxglove} in Foxglove (layout: {layout_file})", file=sys.stderr)
    started = time.monotonic() if launched is None else launched
    with tempfile.TemporaryDirectory(prefix="platoon-") as workdir:
        run = RunProcesses(args, config, layout, ros_env, bag, Path(workdir))
        signal.signal(signal.SIGINT, run.on_signal)
        signal.signal(signal.SIGTERM, run.on_signal)
        failure: str | None = None
        try:
            run.start()
            code = run.wait()
        except ServerStartError as error:
            failure, code = str(error), Status.ERROR.exit_code
        finally:
            run.stop()
    if failure is not None:
        print(f"spawn_platoon.py: error: {failure}", file=sys.stderr)
        return code
    if run.supervisor is None:
        if run.interrupted and not args.no_supervisor:
            print("run: interrupted: stopped before the supervisor started; nothing was recorded")
        return code  # vehicles only (the supervisor runs elsewhere), or stopped before the supervisor started
    return report(bag, code, run.progress.final or {}, bool(run.interrupted), started, time.monotonic() - started)


def report(bag: Path, code: int, final: dict[str, Any], interrupted: bool, started: float, wall: float) -> int:
    """How the run ended (the bag salvaged if the supervisor died first), its summary; the exit code."""
    if final.get("status") == Status.REFUSED:
        print(f"spawn_platoon.py: error: {final.get('message')}", file=sys.stderr)
        return Status.REFUSED.exit_code
    code, lost = run_outcome(code, bag_status(bag), interrupted)
    if lost:
        final = salvage_bag(bag, code, interrupted)
        code = Status(final["status"]).exit_code
    print(f"run: {final.get('status', 'failed')}: {final.get('message', 'the supervisor ended without a report')}")
    from platoon_nodes.summary import print_summary  # only now: its analysis imports (scipy) would delay the start

    print_summary(bag, wall)
    if "first_step_monotonic" in final:
        print(f"start-up:     {final['first_step_monotonic'] - started:.1f} s to the first step")
        print(f"running:      {final['running_steps_per_s']:.0f} steps/s after the first step")
    return code
