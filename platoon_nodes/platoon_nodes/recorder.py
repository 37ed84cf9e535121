"""The supervisor's recorder: the run's bag, and its live Foxglove view when one is open."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from platoon_core.bag.foxglove_layout import write_layout
from platoon_core.bag.writer import BagWriter
from platoon_core.graph.contract import Topic
from platoon_nodes.foxglove_bridge import FoxgloveBridge


class Recorder:
    """Every topic the run has, advertised at once; every message written to the bag and forwarded to the view."""

    def __init__(
        self,
        directory: str | Path,
        custom: Mapping[str, str],
        topics: list[Topic],
        layout: tuple[int, str],
        foxglove_port: int,
        sim_time: bool,
    ) -> None:
        """A bag of ``topics`` in ``directory``; ``layout`` is the (N, namespace) the Foxglove layout file shows."""
        self.bag = BagWriter(directory)
        self.bag.custom.update(custom)
        for topic in topics:
            self.bag.add_topic(topic.name, topic.msgtype, topic.qos, topic.publishers)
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

    @property
    def closed(self) -> bool:
        return self.bag.closed

    def close(self, status: str, details: dict[str, Any]) -> None:
        """Finish the bag with how the run ended, and close the view."""
        self.bag.close(status, details)
        if self.bridge is not None:
            self.bridge.close()
