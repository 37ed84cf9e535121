"""Writing a reference trajectory as the same bag a distributed run records."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from platoon_core.bag.foxglove_layout import write_layout
from platoon_core.bag.writer import BagWriter, typestore
from platoon_core.common.run_rules import Status, collision_message
from platoon_core.graph.authentication import NO_TAG
from platoon_core.graph.cdr import CLOCK_DTYPE, FRAME_ID, disturbance_dtype, empty, encode_poses, set_stamp, vehicle_state_dtype
from platoon_core.graph.contract import (
    CLOCK_TOPIC,
    CONFIG_TYPE,
    DEFAULT_NAMESPACE,
    bag_topics,
    config_topic,
    disturbance_topic,
    poses_topic,
    state_topic,
)
from platoon_core.graph.streams import pose_steps
from platoon_core.model.manoeuvres import Roster
from platoon_core.model.trajectory import Trajectory
from platoon_core.run.config import RunConfig, segment_array
from platoon_core.run.simulate import Model, simulate_continuous, simulate_roster, simulate_sampled


def serialize_config(config: RunConfig, stamp_ns: int, started_ns: int) -> bytes:
    """The run's PlatoonConfig, stamped ``stamp_ns`` on the run's clock, started at ``started_ns`` (wall clock)."""
    store = typestore()
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Config = store.types[CONFIG_TYPE]
    fields = config.to_message_fields()
    for key in ("r", "a", "m", "spacing"):
        fields[key] = np.asarray(fields[key], dtype=np.float64)
    header = Header(stamp=Time(*divmod(stamp_ns, 1_000_000_000)), frame_id=FRAME_ID)
    started = Time(*divmod(started_ns, 1_000_000_000))
    tag = np.frombuffer(NO_TAG, dtype=np.uint8)  # a reference run's config never crosses a network: no key
    return bytes(store.serialize_cdr(Config(header=header, started=started, **fields, tag=tag), CONFIG_TYPE))


def rows(records: np.ndarray) -> np.ndarray:
    """Contiguous fixed-size messages as rows of bytes, as BagWriter.write_rows takes them (none is zero rows)."""
    # the row length is the record's size, not inferred: numpy cannot infer it for zero records
    return np.ascontiguousarray(records).view(np.uint8).reshape(len(records), records.dtype.itemsize)


def write_trajectory_bag(
    config: RunConfig, trajectory: Trajectory, directory: str | Path, interrupt: Callable[[], None] | None = None
) -> BagWriter:
    """Record ``trajectory`` with the topics, types, QoS, layout and clock of a lockstep run.

    Every message is logged at the time it stands for on the simulation clock, as the network's recorder logs
    them: the config at 0, the states and /clock of step k at k * dt, a disturbance segment at its first step,
    the poses at POSES_RATE_HZ of simulated time. ``interrupt`` is called before every chunk of states; what it
    raises, or a KeyboardInterrupt, leaves a finished bag whose status is interrupted (any other error: error).
    """
    bag = BagWriter(directory)
    stopped = [False]

    def checked() -> None:
        if interrupt is not None:
            stopped[0] = True
            interrupt()
            stopped[0] = False

    try:
        _write_trajectory(bag, config, trajectory, checked)
    except BaseException as error:  # a failed or interrupted write still leaves a finished bag that says so
        status = Status.INTERRUPTED if stopped[0] or isinstance(error, KeyboardInterrupt) else Status.ERROR
        with contextlib.suppress(Exception):  # a bag that cannot be finished (its disk failed): the first error is the one to see
            bag.close(status, {"message": f"writing the reference run failed: {type(error).__name__}: {error}", "engine": "reference"})
        raise
    return bag


def _entered(states: np.ndarray, roster: Roster, K: int) -> None:
    """The first state of each vehicle that entered, as its node publishes it: the acceleration and force of the
    vehicle it entered beside (what its followers' laws read), no disturbance, no spacing error, a fresh link."""
    for stage in roster.stages:
        if stage.entry is None or stage.first > K:
            continue
        k, vehicle, beside = stage.first, stage.entry.vehicle, stage.entry.beside
        for name in ("acceleration", "control_force"):
            states[name][k, vehicle] = states[name][k, beside]
        for name in ("disturbance", "spacing_error", "link_age", "law_in_use"):
            states[name][k, vehicle] = 0


def _write_trajectory(bag: BagWriter, config: RunConfig, trajectory: Trajectory, interrupt: Callable[[], None]) -> None:
    N, K = config.vehicles, trajectory.num_steps
    bag.custom.update(
        {"run_id": config.run_id, "mode": "reference", "num_vehicles": str(config.params.N), "num_steps": str(config.num_steps)}
    )
    write_layout(bag.directory, N, DEFAULT_NAMESPACE)
    for topic in bag_topics(config.contract, DEFAULT_NAMESPACE):  # /diagnostics and the quarantine too, though empty
        bag.add_topic(*topic)
    times = np.round(trajectory.time * 1e9).astype(np.int64)
    bag.write(config_topic(DEFAULT_NAMESPACE), 0, serialize_config(config, 0, time.time_ns()))

    states = empty(vehicle_state_dtype(len(config.run_id.encode())), (K + 1) * (N + 1), config.run_id).reshape(K + 1, N + 1)
    states["index"] = np.arange(N + 1)[None, :]
    states["step"] = np.arange(K + 1)[:, None]
    set_stamp(states, np.broadcast_to(times[:, None], (K + 1, N + 1)))
    states["position"][:, 0], states["velocity"][:, 0], states["acceleration"][:, 0] = trajectory.leader.T
    states["position"][:, 1:] = trajectory.position
    states["velocity"][:, 1:] = trajectory.velocity
    states["control_force"][1:, 1:] = trajectory.force
    states["disturbance"][1:, 1:] = trajectory.disturbance
    if trajectory.acceleration is not None:  # a state of the vehicle model (an actuator lag)
        states["acceleration"][:, 1:] = trajectory.acceleration
    else:  # the double integrator's over [t_k, t_k+1), recorded with step k + 1 as the nodes publish it
        states["acceleration"][1:, 1:] = (trajectory.force + trajectory.disturbance) / trajectory.params.m
    states["spacing_error"][1:, 1:] = trajectory.spacing_error
    if trajectory.link_age is not None:
        states["link_age"][1:, 1:] = trajectory.link_age
    if trajectory.fallback is not None:
        states["law_in_use"][1:, 1:] = trajectory.fallback
    if config.roster is not None:
        _entered(states, config.roster, K)
    clock = empty(CLOCK_DTYPE, K + 1, "")
    set_stamp(clock, times)
    pose_at = pose_steps(config.dt, 0, K)
    poses = encode_poses(times[pose_at], states["position"][pose_at])
    state_topics = [state_topic(i, DEFAULT_NAMESPACE) for i in range(N + 1)]
    state_channels = np.array([bag.channel(topic) for topic in state_topics])
    clock_channel, poses_channel = bag.channel(CLOCK_TOPIC), bag.channel(poses_topic(DEFAULT_NAMESPACE))
    disturbance_channels = np.array([bag.channel(disturbance_topic(i, DEFAULT_NAMESPACE)) for i in range(1, N + 1)])

    # a vehicle's states from the step it enters to the step it leaves; what it feels outside the platoon is none
    recorded = None if config.roster is None else np.hstack((np.ones((K + 1, 1), dtype=bool), config.roster.recorded()[: K + 1]))
    disturbances = trajectory.disturbance if config.roster is None else np.nan_to_num(trajectory.disturbance)
    blocks = dict(config.disturbance_blocks())
    starts = sorted(blocks)  # walked once, a chunk's blocks at a time (a scan of every block per chunk is O(K²))
    next_block = 0
    dist_dtype = disturbance_dtype(len(config.run_id.encode()))
    steps_at_once = max(1, 2048 // (N + 1))  # about a chunk of states a time: the file stays in step order
    for k0 in range(0, K + 1, steps_at_once):
        interrupt()
        k1 = min(K + 1, k0 + steps_at_once)
        first = next_block
        while next_block < len(starts) and starts[next_block] < min(k1, K):
            next_block += 1
        for k in starts[first:next_block]:
            segments = segment_array(disturbances[k : blocks[k]], k)
            records = empty(dist_dtype, len(segments), config.run_id)
            for field in ("index", "step", "last_step", "force"):
                records[field] = segments[field]
            set_stamp(records, times[records["step"]])
            bag.write_rows(disturbance_channels[records["index"] - 1], times[records["step"]], rows(records))
        steps = k1 - k0
        bag.write_rows(np.full(steps, clock_channel), times[k0:k1], rows(clock[k0:k1]))
        channels, stamps, chunk = np.tile(state_channels, steps), np.repeat(times[k0:k1], N + 1), states[k0:k1].ravel()
        if recorded is not None:
            kept = recorded[k0:k1].ravel()
            channels, stamps, chunk = channels[kept], stamps[kept], chunk[kept]
        bag.write_rows(channels, stamps, rows(chunk))
        posed = (pose_at >= k0) & (pose_at < k1)
        bag.write_rows(np.full(int(posed.sum()), poses_channel), times[pose_at[posed]], rows(poses[posed]))


def sampled_run(config: RunConfig, interrupt: Callable[[], None] | None = None) -> Trajectory:
    """The sampled-data run ``config`` describes, every plug-in and the link's delay as recorded."""
    c = config
    if c.roster is not None:
        stop = c.on_collision == "stop"
        return simulate_roster(
            c.params,
            c.leader,
            c.disturbance,
            c.dt,
            c.roster,
            c.law,
            c.dynamics,
            c.topology,
            stop,
            interrupt,
            c.links,
            c.seed,
            c.fallback,
            c.sensor_noise,
            c.delay_steps,
        )
    return simulate_sampled(
        c.params,
        c.leader,
        c.disturbance,
        c.dt,
        c.num_steps,
        interrupt=interrupt,
        law=c.law,
        dynamics=c.dynamics,
        topology=c.topology,
        delay_steps=c.delay_steps,
        stop_on_collision=c.on_collision == "stop",
        links=c.links,
        seed=c.seed,
        fallback=c.fallback,
        sensor_noise=c.sensor_noise,
    )


def reference_run(
    config: RunConfig, directory: str | Path, integrator: Model = Model.SAMPLED, interrupt: Callable[[], None] | None = None
) -> tuple[Trajectory, BagWriter, str, str]:
    """Simulate a run centrally and record it as the platoon would: (trajectory, bag, status, message).

    ``interrupt`` is called as the simulation goes (:func:`platoon_core.run.simulate.simulate_sampled`) and as its bag
    is written (:func:`write_trajectory_bag`): what it raises stops the run, before its bag or with it finished.
    """
    if integrator == Model.SAMPLED:
        trajectory = sampled_run(config, interrupt=interrupt)
    elif (refused := config.continuous_refusal()) is not None:
        raise ValueError(refused)
    else:
        trajectory = simulate_continuous(config.params, config.leader, config.disturbance, config.dt, config.num_steps, interrupt=interrupt)
    bag = write_trajectory_bag(config, trajectory, directory, interrupt)
    if trajectory.diverged_at:
        status, message = Status.DIVERGED, f"diverged at step {trajectory.diverged_at[0]}, vehicle {trajectory.diverged_at[1]}"
    elif trajectory.collided_at:
        step, vehicle = trajectory.collided_at
        ahead = None if config.roster is None else config.roster.ahead_of(vehicle, step)
        status, message = Status.COLLIDED, collision_message(step, vehicle, config.dt, ahead)
    else:
        status, message = Status.COMPLETED, "reference run completed"
    bag.close(status, {"message": message, "integrator": str(integrator), "engine": "reference"})
    return trajectory, bag, status, message
