"""A whole lockstep run of the protocol in one Python process: the core's state machines, queues for DDS.

Each (writer, reader) pair is a FIFO queue, as a reliable DDS topic is; which queue delivers next is a seeded
random choice, so that one run is one of the interleavings the network may produce. The queues also measure
the history each topic needs: the most samples a writer had published that its reader had not taken.
"""

from __future__ import annotations

import argparse
import functools
import random
from collections import defaultdict, deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.graph.authentication import RunKey
from platoon_core.graph.cdr import StateCodec
from platoon_core.protocol.input_scheduler import Channel, InputScheduler, Send
from platoon_core.protocol.vehicle_stepper import VehicleSettings, VehicleStepper, vehicle_parameters
from platoon_core.run.config import RunConfig

#: A reader: the recorder, (0, "state"); vehicle i reading vehicle j's state, (i, j); or its disturbance, (i, "disturbance").
Reader = tuple[int, int | str]


def config_of(*flags: str, **extra: object) -> RunConfig:
    """The run that ``spawn_platoon.py FLAGS`` would start."""
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    return config_from_args(parser.parse_args(list(flags)), **extra)


@dataclass
class ProtocolPlatoon:
    """The supervisor's scheduler and every vehicle's stepper, wired as the graph wires their nodes."""

    config: RunConfig
    seed: int = 0
    #: readers served only when no other reader has anything waiting: the slowest a reader can be
    starved: frozenset[Reader] = frozenset()
    rejections: list[str] = field(default_factory=list)
    #: (writer topic, reader) -> the samples the writer published that the reader has not taken yet
    queues: dict[tuple[str, Reader], deque[bytes]] = field(default_factory=lambda: defaultdict(deque))
    #: the most samples ever waiting in one queue, by kind of topic ("state" or "disturbance")
    most_waiting: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    sent: list[Send] = field(default_factory=list)  # what the scheduler sent, in order
    key: RunKey = field(default_factory=RunKey.generate)  # the run's key, which every node holds

    def __post_init__(self) -> None:
        self.random = random.Random(self.seed)
        self.scheduler = InputScheduler(self.config, self.key, wall_ns=lambda: 0)
        self.vehicles = [
            VehicleStepper(VehicleSettings.from_parameters(i, p), self.key, self.rejections.append)
            for i, p in enumerate(vehicle_parameters(self.config), start=1)
        ]
        N, K = self.config.vehicles, self.config.num_steps  # every vehicle of the run, those that enter too
        self.codec = StateCodec(self.config.run_id)
        # whom each state goes to, as the topology wires the vehicles' subscriptions (the leader's is index 0)
        self.readers: list[list[Reader]] = [[(0, "state")] if j else [] for j in range(N + 1)]
        for vehicle in self.vehicles:
            for neighbour in vehicle.neighbours:
                self.readers[neighbour].append((vehicle.settings.index, neighbour))
        self.recorded = np.full((K + 1, N + 1, 2), np.nan)  # what the recorder took: (step, vehicle) -> x, v

    # ------------------------------------------------------------------ the graph

    def _write(self, topic: str, readers: list[Reader], data: bytes) -> None:
        for reader in readers:
            if reader[0] and (vehicle := self.vehicles[reader[0] - 1]).leaves and vehicle.finished:
                continue  # a vehicle that has left the platoon reads nothing more: its node goes
            queue = self.queues[topic, reader]
            queue.append(data)
            kind = "disturbance" if topic.startswith("d") else "state"
            self.most_waiting[kind] = max(self.most_waiting[kind], len(queue))

    def publish_state(self, index: int, data: bytes) -> None:
        """Vehicle ``index``'s state goes to the recorder and to the vehicles that read it."""
        readers = self.readers[index]
        assert len(readers) == 1 + self.vehicles[index - 1].settings.readers, "as many readers as the vehicle node waits for"
        self._write(f"s{index}", readers, data)

    def send(self, messages: list[Send]) -> None:
        """The scheduler's messages: the leader's state to the vehicles that read it, each disturbance to its vehicle."""
        self.sent += messages
        for message in messages:
            if message.channel is Channel.LEADER:
                step = self.codec.decode(message.data)[1]
                assert step <= self.scheduler.complete + self.config.window, "the leader leads the slowest vehicle by at most window"
                if self.config.roster is None:
                    assert len(self.readers[0]) == self.config.topology.readers(self.config.params.N)[0], "the supervisor waits for as many"
                self._write("s0", self.readers[0], message.data)
            elif message.channel is Channel.DISTURBANCE:
                self._write(f"d{message.vehicle}", [(message.vehicle, "disturbance")], message.data)

    def _deliver(self, topic: str, reader: Reader, data: bytes) -> None:
        index, role = reader
        if index == 0:
            receipt = self.scheduler.receive(int(topic[1:]), data)
            if receipt.rejection is not None:
                self.rejections.append(receipt.rejection)
                return
            assert receipt.state is not None
            _, step, position, velocity = receipt.state
            self.recorded[step, receipt.vehicle] = position, velocity
            self.send(self.scheduler.accept(receipt))
            return
        vehicle = self.vehicles[index - 1]
        feed: Callable[[bytes], list[tuple[int, bytes]]] = vehicle.on_disturbance
        if role != "disturbance":
            feed = functools.partial(vehicle.on_neighbour, vehicle.neighbours.index(int(role)))
        for _, state in feed(data):
            self.publish_state(index, state)

    # ------------------------------------------------------------------ the run

    def run(self, max_deliveries: int = 10_000_000) -> None:
        """Start every vehicle (in a random order), then deliver until nothing is left to deliver."""
        for vehicle in self.random.sample(self.vehicles, len(self.vehicles)):
            for _, state in vehicle.start():
                self.publish_state(vehicle.settings.index, state)
        for _ in range(max_deliveries):
            if self.scheduler.all_reported_start and not self.scheduler.inputs_started:
                self.send(self.scheduler.start())
            waiting = [key for key, queue in self.queues.items() if queue]
            if not waiting:
                return
            waiting = [key for key in waiting if key[1] not in self.starved] or waiting
            topic, reader = self.random.choice(waiting)
            self._deliver(topic, reader, self.queues[topic, reader].popleft())
        raise AssertionError(f"still delivering after {max_deliveries} messages")

    def states(self) -> tuple[np.ndarray, np.ndarray]:
        """The followers' positions and velocities the recorder took, (K + 1, N) each (NaN where a vehicle is not in
        the platoon)."""
        return self.recorded[:, 1:, 0], self.recorded[:, 1:, 1]
