"""The supervisor's recorder: the run's bag, and its live Foxglove view when one is open."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from platoon_core.bag.foxglove_layout import write_layout
from platoon_core.bag.writer import BagWriter
from platoon_core.graph.cdr import encode_rejected
from platoon_core.graph.contract import Topic, rejected_topic
from platoon_nodes.foxglove_bridge import FoxgloveBridge

#: The most messages the quarantine keeps with their bytes; past it, a flood is only counted (the disk is the run's).
MAX_QUARANTINED = 100_000


class Recorder:
    """Every topic the run has, advertised at once; every message written to the bag and forwarded to the view.

    What the supervisor refuses goes to the bag's quarantine topic instead (:meth:`quarantine`), so that the
    run's own topics hold only the run for every tool that reads the bag, and the evidence stays.
    """

    def __init__(
        self,
        directory: str | Path,
        custom: Mapping[str, str],
        topics: list[Topic],
        layout: tuple[int, str],
        foxglove_port: int,
        sim_time: bool,
    ) -> None:
        """A bag of ``topics`` in ``directory`` (the quarantine's among them); ``layout`` is the (N, namespace) the
        Foxglove layout file shows."""
        self.bag = BagWriter(directory)
        self.bag.custom.update(custom)
        for topic in topics:
            self.bag.add_topic(topic.name, topic.msgtype, topic.qos, topic.publishers)
        self.quarantine_topic = rejected_topic(layout[1])
        self.quarantined = 0  # refused messages, kept or not
        write_layout(self.bag.directory, *layout)
        # in lockstep the live view runs on the simulation clock, as the bag does
        served = [(topic.name, topic.msgtype) for topic in topics]
        self.bridge = FoxgloveBridge(foxglove_port, served, sim_time=sim_time) if foxglove_port else None

    def write(self, topic: str, stamp_ns: int, data: bytes) -> str | None:
        """Record ``data`` logged at ``stamp_ns``; what went wrong if the disk refused it."""
        try:
            self.bag.write(topic, stamp_ns, data)
        except OSError as error:
            return f"the recorder cannot write {self.bag.directory}: {error.strerror}"
        if self.bridge is not None:
            self.bridge.forward(topic, stamp_ns, data)
        return None

    def quarantine(self, topic: str, stamp_ns: int, data: bytes, reason: str) -> str | None:
        """Keep a message refused on ``topic``, and why, in the quarantine; what went wrong if the disk refused it."""
        self.quarantined += 1
        if self.quarantined > MAX_QUARANTINED:
            return None
        try:
            self.bag.write(self.quarantine_topic, stamp_ns, encode_rejected(stamp_ns, topic, reason, data))
        except OSError as error:
            return f"the recorder cannot write {self.bag.directory}: {error.strerror}"
        return None

    @property
    def closed(self) -> bool:
        return self.bag.closed

    def close(self, status: str, details: dict[str, Any]) -> None:
        """Finish the bag with how the run ended, and close the view."""
        self.bag.close(status, details)
        if self.bridge is not None:
            self.bridge.close()
