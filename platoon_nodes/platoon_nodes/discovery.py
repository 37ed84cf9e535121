"""How the processes of one run find each other: the ROS environment's discovery, or a discovery server of the run.

``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (the launcher's default) reaches about 32 participants on one host:
rmw_fastrtps gives it a UDPv4 transport whose ``maxInitialPeersRange`` is 32, and two participants in port slots
32 and above never announce to each other (of 40 processes, 8 saw only 33; RELIABILITY.md). Beyond that
the launcher runs Fast DDS's own discovery server (the wheel's ``fast-discovery-server``, which
``fastdds discovery`` starts) on 127.0.0.1 for the run, and every process of the run is its client.
A client learns only the endpoints it matches, so a node that watches another's endpoint subscribes to it
(see ``vehicle.main``). To inspect such a run, a tool must be a super client of the same server (the launcher
prints the variables).
"""

from __future__ import annotations

import enum
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path

from platoon_core.common.errors import ParameterError
from platoon_nodes.environment import discovery_range

#: Participants a LOCALHOST discovery reaches (measured: 32), with margin for the supervisor.
LOCALHOST_PARTICIPANTS = 31
#: Discovery server executables of the ros_fastdds wheel; ``fastdds discovery`` runs them with the server command.
SERVER_EXECUTABLE = "fast-discovery-server"
SERVER_COMMAND = "42"
#: The participant lease over the server [s]: the packaged 6 s, with 100 processes starting on 2 cores, ran out
#: for live participants, which the server then dropped (no run of 100 started); with Fast DDS's default, 20 s,
#: they all started. A killed vehicle is then found by the liveness timeout rather than by its lease.
SERVER_LEASE = 30
#: How long a supervisor waits for its vehicles' first states by default [s], and over a server per vehicle
#: process if that is longer: 100 processes took 55–125 s to their first step here (BENCHMARKS.md).
STARTUP_TIMEOUT = 120.0
SERVER_STARTUP_PER_PROCESS = 5.0
#: How long the server may take to say it runs [s].
SERVER_START_TIMEOUT = 20.0


class Discovery(enum.StrEnum):
    AUTO = "auto"
    ROS = "ros"
    SERVER = "server"


HELP = (
    "how the run's processes find each other: 'ros' as the environment says (ROS_AUTOMATIC_DISCOVERY_RANGE, "
    "default LOCALHOST, reaches about 30 processes; or ROS_DISCOVERY_SERVER), 'server' a Fast DDS discovery "
    f"server on 127.0.0.1 for this run, 'auto' (default) the server beyond {LOCALHOST_PARTICIPANTS - 1} processes on LOCALHOST"
)


def localhost_only(env: Mapping[str, str]) -> bool:
    """The environment's discovery is LOCALHOST's (rcl's reading: unset or empty is LOCALHOST), with its reach of about 32 participants."""
    return discovery_range(env) == "LOCALHOST" and not env.get("ROS_DISCOVERY_SERVER")


def choose(requested: Discovery, processes: int, env: Mapping[str, str], whole_run: bool) -> Discovery:
    """The discovery a run of ``processes`` vehicle processes (and a supervisor) uses; ParameterError if none works.

    ``whole_run``: this launcher starts every process of the run (no ``--vehicles``, a supervisor), so a server
    on 127.0.0.1 reaches them all.
    """
    beyond_localhost = localhost_only(env) and processes + 1 > LOCALHOST_PARTICIPANTS
    if requested == Discovery.SERVER and not whole_run:
        raise ParameterError(
            "discovery",
            "'server' serves one launcher's processes on one host; for several hosts run `fastdds discovery` on one "
            "and set ROS_DISCOVERY_SERVER on all",
        )
    if requested == Discovery.AUTO:
        requested = Discovery.SERVER if beyond_localhost and whole_run else Discovery.ROS
    if requested == Discovery.ROS and beyond_localhost:
        raise ParameterError(
            "processes",
            f"LOCALHOST discovery reaches about 32 processes; use at most {LOCALHOST_PARTICIPANTS - 1}, or --discovery server on one host",
        )
    return requested


def startup_timeout(found_by: Discovery, processes: int) -> float:
    """The default ``--startup-timeout`` of a layout."""
    per_process = SERVER_STARTUP_PER_PROCESS if found_by == Discovery.SERVER else 0.0
    return max(STARTUP_TIMEOUT, per_process * processes)


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port nobody on ``host`` listens on now (the kernel's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((host, 0))
        return int(probe.getsockname()[1])


class DiscoveryServer:
    """A Fast DDS discovery server on 127.0.0.1 for one run; the launcher ends its ``process`` by PID after the nodes."""

    host = "127.0.0.1"

    def __init__(self, preexec_fn: Callable[[], None] | None = None) -> None:
        self.port = free_udp_port(self.host)
        self.preexec_fn = preexec_fn
        self.process: subprocess.Popen[str] | None = None
        self.output: list[str] = []

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    def client_environment(self, env: Mapping[str, str]) -> dict[str, str]:
        """``env`` for a process of the run: a client of this server only.

        UDPv4 only: at 100 processes the shared-memory transport's port locks stall discovery.
        The SUBNET range keeps rmw_fastrtps from replacing the client's transports with LOCALHOST's.
        """
        return {
            **env,
            "ROS_DISCOVERY_SERVER": self.address,
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
            "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
        }

    def inspect_hint(self) -> str:
        """How a ros2cli-like tool sees this run's graph."""
        return f"ROS_DISCOVERY_SERVER={self.address} ROS_SUPER_CLIENT=TRUE"

    def start(self, env: Mapping[str, str], profiles: Path | None = None) -> None:
        """Start the server and wait until it listens; RuntimeError with its output if it does not.

        ``profiles``: a Fast DDS XML file whose default participant profile the server takes (``-x``; its
        address and port stay these). The server reads no FASTDDS_DEFAULT_PROFILES_FILE of its own: without one
        its sockets keep the system's default receive buffer (208 KiB here), the one place of a 100-process
        run that overflowed (``ss -uam``: every drop at the server).
        """
        executable = Path(sys.prefix) / "bin" / SERVER_EXECUTABLE
        xml = ["-x", str(profiles)] if profiles is not None else []
        self.process = subprocess.Popen(
            [str(executable), SERVER_COMMAND, "-l", self.host, "-p", str(self.port), *xml],
            env=dict(env),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
            preexec_fn=self.preexec_fn,
        )
        started = threading.Event()
        threading.Thread(target=self._follow, args=(started,), daemon=True).start()
        deadline = time.monotonic() + SERVER_START_TIMEOUT
        while not started.wait(0.05):
            if self.process.poll() is not None or time.monotonic() > deadline:
                self.process.kill()
                self.process.wait()
                said = "".join(self.output).strip() or "nothing"
                raise RuntimeError(f"the discovery server ({executable} on {self.address}) did not start; it said: {said}")

    def _follow(self, started: threading.Event) -> None:
        assert self.process is not None and self.process.stdout is not None
        for line in self.process.stdout:
            self.output.append(line)
            if "Server started" in line:
                started.set()
