"""Live view: forward the platoon's serialized messages to Foxglove over a local WebSocket (foxglove-sdk).

Messages go out as the CDR bytes the ROS graph carries, with their ros2msg
schemas, so Foxglove decodes them exactly as it decodes the recorded MCAP;
nothing is converted. The server listens on localhost only.
"""

from __future__ import annotations

import argparse
import math
import socket
import time
from collections.abc import Iterable
from typing import Any

from platoon_core.bag.writer import message_definition
from platoon_nodes.topics import CLOCK_TOPIC

DEFAULT_PORT = 8765
#: Wall time between two broadcasts of the simulation time [s]: a lockstep run steps thousands of times a second,
#: and one time message per step filled a slow client's backlog until it dropped the data (the poses) it wanted.
TIME_PERIOD = 0.02


def add_argument(parser: argparse.ArgumentParser | argparse._ArgumentGroup, what: str) -> None:
    """``--foxglove [PORT]``: serve ``what`` live to Foxglove on localhost."""
    parser.add_argument(
        "--foxglove",
        type=int,
        nargs="?",
        const=DEFAULT_PORT,
        default=None,
        metavar="PORT",
        help=f"serve {what} live to Foxglove on localhost (port {DEFAULT_PORT} if not given)",
    )


def check_port(port: int | None) -> str | None:
    """Why ``--foxglove PORT`` is not usable, or None: out of range, or taken on 127.0.0.1.

    The server binds only once the run has started (its channels first); a port another program holds would then
    stop the supervisor or the player, so it is tried here, before anything starts, as the server will bind it.
    """
    if port is None:
        return None
    if not 1024 <= port <= 65535:
        return f"must be a port in 1024..65535, got {port}"
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server's listener does
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as error:
            return f"port {port} on 127.0.0.1 cannot be used ({error.strerror or error}); give another port"
    return None


class FoxgloveBridge:
    """A Foxglove WebSocket server with one channel per forwarded topic, every channel made before it listens.

    A channel made while a client connects was sometimes never advertised to it (foxglove-sdk; under CPU load,
    about one test run in eight waited for ever for /platoon/poses), so the server starts only once every
    channel exists, and a client is sent them all in its first advertisement.

    With ``sim_time``, the server has Foxglove's Time capability and broadcasts
    every /clock message as its time, so a lockstep run plays on its simulation
    clock (Foxglove otherwise uses the wall clock as "now").
    """

    def __init__(self, port: int, topics: Iterable[tuple[str, str]], name: str = "platoon", sim_time: bool = False) -> None:
        """Serve ``topics`` ((name, message type) pairs) on localhost at ``port``."""
        from foxglove.websocket import Capability  # here: only a live view needs the SDK (0.10 s to import)

        import foxglove  # here: as above

        self.sim_time = sim_time
        schemas: dict[str, Any] = {}  # by message type: N vehicles' states share one
        self.channels: dict[str, Any] = {}
        for topic, msgtype in dict(topics).items():
            if msgtype not in schemas:
                definition = message_definition(msgtype)  # the bag's schema text: what Foxglove reads from a bag too
                schemas[msgtype] = foxglove.Schema(name=msgtype, encoding="ros2msg", data=definition.encode())
            self.channels[topic] = foxglove.Channel(topic, schema=schemas[msgtype], message_encoding="cdr")
        capabilities = [Capability.Time] if sim_time else []
        self.server = foxglove.start_server(name=name, host="127.0.0.1", port=port, capabilities=capabilities)
        self._time_sent = -math.inf

    @property
    def port(self) -> int:
        return int(self.server.port)

    def time(self, time_ns: int) -> None:
        """With ``sim_time``: tell the clients the time is ``time_ns`` (at most every TIME_PERIOD s of wall time)."""
        if self.sim_time and (now := time.monotonic()) - self._time_sent >= TIME_PERIOD:
            self.server.broadcast_time(time_ns)
            self._time_sent = now

    def forward(self, topic: str, time_ns: int, data: bytes) -> None:
        if topic == CLOCK_TOPIC:
            self.time(time_ns)
        channel = self.channels.get(topic)
        if channel is not None:
            channel.log(bytes(data), log_time=time_ns)

    def close(self) -> None:
        self.server.stop()
