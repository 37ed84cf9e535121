#!/usr/bin/env python3
"""The Python work per message on the lockstep path, without DDS: what the nodes add to the middleware's cost.

* vehicle: one vehicle's VehicleStepper fed the states of the vehicles it reads (the paper's law: its predecessor
  and its follower) and a disturbance segment every 64 steps, per vehicle-step: the states decoded and checked,
  the law, one state encoded;
* supervisor: InputScheduler.receive and accept and the bag's write, per state received (the leader's state,
  /clock and the poses it lets out are encoded too, and counted in);
* floor: what bench/bare_rclpy.py does per vehicle-step in Python (two states decoded, one encoded), with the
  same codec.

    .venv/bin/python bench/hot_path.py [--steps 20000] [--law L --dynamics D --topology T --delay-steps K]

prints one JSON line of microseconds: {"vehicle_us": ..., "supervisor_us": ..., "floor_us": ...}.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from platoon_core.bag.writer import BagWriter
from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.graph.authentication import RunKey
from platoon_core.graph.cdr import DisturbanceCodec, StateCodec
from platoon_core.graph.contract import run_topics, state_topic
from platoon_core.graph.streams import StreamContract
from platoon_core.protocol.input_scheduler import InputScheduler
from platoon_core.protocol.vehicle_stepper import VehicleSettings, VehicleStepper, vehicle_parameters
from platoon_core.run.config import RunConfig

#: The vehicle whose path is timed: one with a follower, as all but the last.
INDEX = 2


#: The run key every message is tagged with, as on the graph.
KEY = RunKey.generate()


def config(N: int, steps: int, model: list[str]) -> RunConfig:
    """The run timed: ``model`` the flags of its law, vehicle model, topology and link delay."""
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    return config_from_args(parser.parse_args(["--N", str(N), "--hp", "0.5", "--duration", str(steps * 0.05), *model]))


def neighbour_states(c: RunConfig, index: int) -> list[bytes]:
    """Vehicle ``index``'s states of every step, on the platoon's formation moving at 1 m/s."""
    codec, (positions, _) = StateCodec(c.run_id, KEY), c.initial_state()
    start = 0.0 if index == 0 else float(positions[index - 1])
    return [codec.encode(round(k * c.dt * 1e9), index, k, (start + k * c.dt, 1.0, 0.0, 0.0, 0.0, 0.0)) for k in range(c.num_steps + 1)]


def vehicle_us(c: RunConfig) -> float:
    """Microseconds of one vehicle-step of VehicleStepper."""
    settings = VehicleSettings.from_parameters(INDEX, vehicle_parameters(c)[INDEX - 1])
    stepper = VehicleStepper(settings, KEY, reject=lambda why: sys.exit(f"hot_path: the stepper rejected {why}"))
    codec, K = DisturbanceCodec(c.run_id, KEY), c.num_steps
    segments = {first: codec.encode(0, INDEX, first, min(first + 63, K - 1), 0.0) for first in range(0, K, 64)}
    # as the vehicle node feeds its subscriptions, in the topology's order (the paper's: 1, then 3)
    inputs = [(feed, neighbour_states(c, j)) for feed, j in zip(stepper.feeds, settings.neighbours, strict=True)]
    stepper.start()
    published = 0
    start = time.perf_counter()
    for k in range(K):
        if k in segments:
            stepper.on_disturbance(segments[k])
        for feed, states in inputs:
            published += len(feed(states[k]))
    elapsed = time.perf_counter() - start
    assert published == K and stepper.finished, "every step computed"
    return elapsed / K * 1e6


def supervisor_us(c: RunConfig) -> float:
    """Microseconds per state received of InputScheduler and the bag, the inputs it sends encoded and recorded."""
    N, K = c.params.N, c.num_steps
    states = [neighbour_states(c, i) for i in range(1, N + 1)]
    topics = [state_topic(i) for i in range(1, N + 1)]
    scheduler = InputScheduler(c, KEY)
    with tempfile.TemporaryDirectory() as out:
        bag = BagWriter(Path(out) / "hot_path")
        for topic in run_topics(StreamContract(N, c.window)):
            bag.add_topic(topic.name, topic.msgtype, topic.qos)
        count, start = 0, time.perf_counter()
        scheduler.start()  # sends nothing yet: no vehicle has reported
        for k in range(K + 1):
            for i in range(N):
                receipt = scheduler.receive(i + 1, states[i][k])
                assert receipt.stamp_ns is not None, "every state is in sequence"
                bag.write(topics[i], receipt.stamp_ns, states[i][k])
                for _, _, stamp_ns, data in scheduler.accept(receipt):
                    bag.write(topics[0], stamp_ns, data)  # as the supervisor records what it sends (the topic does not matter here)
                    count += 1
        elapsed = time.perf_counter() - start
        bag.close("completed", {})
    assert scheduler.completed and count > K, "every step completed, the leader sent"
    return elapsed / ((K + 1) * N) * 1e6


def floor_us(c: RunConfig) -> float:
    """Microseconds of the bare pattern's Python work per vehicle-step: two states decoded, one encoded."""
    codec, K = StateCodec(c.run_id), c.num_steps
    predecessor, follower = neighbour_states(c, INDEX - 1), neighbour_states(c, INDEX + 1)
    start = time.perf_counter()
    for k in range(K):
        codec.decode(predecessor[k])
        codec.decode(follower[k])
        codec.encode(0, INDEX, k + 1, (float(k), 0.0, 0.0, 0.0, 0.0, 0.0))
    return (time.perf_counter() - start) / K * 1e6


#: The run's flags a vehicle's step depends on, passed through as spawn_platoon.py takes them.
MODEL_FLAGS = ("--law", "--dynamics", "--topology", "--delay-steps", "--link", "--sensor-noise", "--fallback")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--N", type=int, default=10, help="vehicles the supervisor's path is timed with")
    for flag in MODEL_FLAGS:
        parser.add_argument(flag, default=None, help="the vehicle's (as spawn_platoon.py takes it)")
    args = parser.parse_args()
    flags = MODEL_FLAGS
    chosen = {flag: getattr(args, flag.removeprefix("--").replace("-", "_")) for flag in flags}
    model = [item for flag, value in chosen.items() if value for item in (flag, value)]
    c = config(args.N, args.steps, model)
    timed = {"vehicle_us": vehicle_us(c), "supervisor_us": supervisor_us(config(args.N, args.steps // 4, model)), "floor_us": floor_us(c)}
    print(json.dumps(timed))
    return 0


if __name__ == "__main__":
    sys.exit(main())
