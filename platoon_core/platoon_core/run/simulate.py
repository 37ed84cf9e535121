"""Centralized reference simulators.

``sampled``: every vehicle holds its control force (and its disturbance) over
one period dt and integrates its double integrator exactly - the computation a
distributed lockstep run performs, in the same order, so the two agree to
round-off. ``continuous``: the continuous-time closed loop of the paper,
integrated by DOP853 at rtol = atol = 1e-10 (disturbances, which scenarios
define per step, are held over each output period).
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from typing import NamedTuple, Protocol

import numpy as np

from platoon_core.model.control import control_forces, spacing_errors
from platoon_core.model.dynamics import DoubleIntegrator, Dynamics, VehicleStates
from platoon_core.model.fallback import Fallback
from platoon_core.model.laws import Bidirectional, Heard, Law, StringState
from platoon_core.model.links import LinkPlan, StringLink
from platoon_core.model.manoeuvres import Roster
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.sensors import SensorModel
from platoon_core.model.topologies import Topology
from platoon_core.model.trajectory import Trajectory
from platoon_core.scenarios import DisturbanceProfile, LeaderProfile, StateFn

CONTINUOUS_TOLERANCE = 1e-10


class Model(enum.StrEnum):
    """Which platoon a reference run computes: the sampled-data loop the nodes run, or the paper's continuous one."""

    SAMPLED = "sampled"  # each force (and disturbance) held over dt, as a vehicle node applies it
    CONTINUOUS = "continuous"


#: |state| beyond which a run counts as diverged (unstable settings).
DIVERGENCE_LIMIT = 1e12


def initial_state(params: PlatoonParams, leader: LeaderProfile, law: Law | None = None) -> tuple[FloatArray, FloatArray]:
    """The law's equilibrium behind the leader: every vehicle at the leader's initial speed, at the law's gaps for it
    (the paper's law: Delta = 0)."""
    x0, speed = leader.state(0.0)[0], leader.initial_velocity()
    return x0 - np.cumsum((law or Bidirectional()).gaps(params, speed)), np.full(params.N, speed)


def first_collision(leader_position: float, position: FloatArray) -> int:
    """The first vehicle (1..N) whose gap to the one ahead, x_i-1 - x_i (the leader's position for vehicle 1), is at
    or below 0 at a step; 0 if none is. The supervisor judges a step by this same function."""
    gaps = np.concatenate(([leader_position], position[:-1])) - position
    reached = np.flatnonzero(~(gaps > 0))
    return int(reached[0]) + 1 if reached.size else 0


class Forces(Protocol):
    """What the sampled engine asks of a disturbance: d at step k (a profile, or one stage's part of it)."""

    def forces(self, step: int, velocity_error: StateFn | None = None) -> FloatArray: ...


class Start(NamedTuple):
    """Where a run picks up: at step ``step``, in ``state``, each vehicle having published ``force`` with it, its
    law's controller state ``controller_state`` (a law with one)."""

    step: int
    state: VehicleStates
    force: FloatArray
    controller_state: FloatArray | None = None
    link: StringLink | None = None  # the links it goes on over (a stage of a run whose platoon changes)


def simulate_sampled(
    params: PlatoonParams,
    leader: LeaderProfile,
    disturbance: Forces,
    dt: float,
    num_steps: int,
    on_step: Callable[[int, FloatArray, FloatArray], None] | None = None,
    record: bool = True,
    interrupt: Callable[[], None] | None = None,
    law: Law | None = None,
    dynamics: Dynamics | None = None,
    topology: Topology | None = None,
    delay_steps: int = 0,
    stop_on_collision: bool = False,
    links: LinkPlan | None = None,
    seed: int = 0,
    fallback: Fallback | None = None,
    sensor_noise: SensorModel | None = None,
    start: Start | None = None,
) -> Trajectory:
    """Sampled-data run of ``num_steps`` periods; ``record=False`` keeps only the last state.

    ``interrupt`` is called before every step; what it raises ends the run (a sweep asked to stop). ``law``,
    ``dynamics`` and ``topology``: the plug-ins the run uses, by default the paper's law on the paper's double
    integrator over the law's default topology. ``delay_steps`` K: what the laws receive over the link at step k
    is the string's state at step max(k - K, 0), as a vehicle node keeps it (:mod:`platoon_core.model.laws.base`);
    ``links`` loses samples on them, seeded by ``seed`` (:mod:`platoon_core.model.links`); a vehicle whose oldest
    sample is too old then drives by ``fallback`` (:mod:`platoon_core.model.fallback`); ``sensor_noise`` is how each
    radar errs on what it senses (:mod:`platoon_core.model.sensors`).
    ``stop_on_collision``: the run ends at the first step at which a vehicle's gap to the one ahead is at or below 0
    (:func:`first_collision`, as the supervisor judges it). ``start``: the run goes on from there (its steps
    numbered on, the leader's and the disturbances' too), not from the law's equilibrium at step 0.
    """
    N = params.N
    law = law or Bidirectional()
    dynamics = dynamics or DoubleIntegrator()
    topology = topology or law.default_topology()
    control = law.string_form(params, topology, dt, None if start is None else start.controller_state)
    first = 0 if start is None else start.step
    if start is None:
        state = dynamics.at_rest(*initial_state(params, leader, law))
    else:
        state = start.state
    position, velocity = state.position, state.velocity
    lagged = "acceleration" in dynamics.states  # its acceleration is a state: recorded as such
    rows = num_steps + 1 if record else 1
    out_x = np.empty((rows, N))
    out_v = np.empty((rows, N))
    out_f = np.empty((max(rows - 1, 0), N))
    out_d = np.empty((max(rows - 1, 0), N))
    out_e = np.empty((max(rows - 1, 0), N))
    out_a = np.zeros((rows, N)) if lagged else None
    leader_states = np.array([leader.state(k * dt) for k in range(first, first + num_steps + 1)])
    diverged: tuple[int, int] | None = None
    collided: tuple[int, int] | None = None
    if record:
        out_x[0], out_v[0] = position, velocity
        if out_a is not None:
            out_a[0] = state.acceleration
    executed = num_steps
    force: FloatArray = np.zeros(N) if start is None else start.force  # what each published with its state
    link = (
        start.link
        if start is not None and start.link is not None
        else StringLink(links or LinkPlan(), seed, topology.table(N), delay_steps, sensor_noise)
    )
    out_age = np.zeros((max(rows - 1, 0), N))
    out_fallen = np.zeros((max(rows - 1, 0), N), dtype=bool)
    fallback_control = None if fallback is None else fallback.law.string_form(params, fallback.topology, dt)
    fallback_slots = None if fallback is None else (np.arange(N)[:, None], fallback.string_slots(topology, N))
    limit = 0 if fallback is None else fallback.limit(dt)
    fresh, fallen = np.zeros(N, dtype=np.int64), np.zeros(N, dtype=bool)  # perfect links; no fallback
    for k in range(num_steps):
        if interrupt is not None:
            interrupt()
        x0, v0, a0 = leader_states[k]
        now = link.hear(StringState((x0, v0, a0), *state, force))
        force, spacing_error = control(now)
        ages = link.ages() if link.active else fresh
        if fallback_control is not None and fallback_slots is not None:
            fallen = ages > limit
            # what it senses of the vehicles its fallback reads, from what it hears
            heard = None if now.heard is None else Heard(*(values[fallback_slots] for values in now.heard))
            fallback_force, fallback_error = fallback_control(now._replace(heard=heard))
            force, spacing_error = np.where(fallen, fallback_force, force), np.where(fallen, fallback_error, spacing_error)
        force = dynamics.clip(params, force)  # the actuators' limits, where the model has them
        d = disturbance.forces(first + k, lambda: state.velocity - v0)  # noqa: B023 - called right here
        state = dynamics.step(params, state, force + d, dt)
        position, velocity = state.position, state.velocity
        if record:
            out_x[k + 1], out_v[k + 1] = position, velocity
            out_f[k], out_d[k], out_e[k] = force, d, spacing_error
            out_age[k], out_fallen[k] = ages * dt, fallen
            if out_a is not None:
                out_a[k + 1] = state.acceleration
        if on_step is not None:
            on_step(first + k + 1, position, velocity)
        bad = np.flatnonzero(~(np.abs(position - leader_states[k + 1, 0]) < DIVERGENCE_LIMIT))
        if bad.size:
            diverged = (first + k + 1, int(bad[0]) + 1)
            executed = k + 1
            break
        if stop_on_collision and (vehicle := first_collision(float(leader_states[k + 1, 0]), position)):
            collided = (first + k + 1, vehicle)
            executed = k + 1
            break
    if not record:
        out_x[0], out_v[0] = position, velocity
        if out_a is not None:
            out_a[0] = state.acceleration
        times, leader_rows = np.array([(first + executed) * dt]), leader_states[executed : executed + 1]
        return Trajectory(
            params,
            dt,
            times,
            leader_rows,
            out_x,
            out_v,
            out_f,
            out_d,
            out_e,
            diverged,
            out_a,
            collided,
            controller_state=law.controller_state_of(control),
        )
    end = executed + 1
    return Trajectory(
        params,
        dt,
        np.arange(first, first + end) * dt,
        leader_states[:end],
        out_x[:end],
        out_v[:end],
        out_f[: end - 1],
        out_d[: end - 1],
        out_e[: end - 1],
        diverged,
        None if out_a is None else out_a[:end],
        collided,
        out_age[: end - 1] if link.active else None,
        out_fallen[: end - 1] if fallback_control is not None else None,
        controller_state=law.controller_state_of(control),
    )


class _StageForces:
    """One stage's part of a run's disturbances: those of its vehicles among 1..N, none on a vehicle that entered. Only
    disturbances that read no state: a run whose platoon changes refuses the others (``check_manoeuvrable``)."""

    def __init__(self, disturbance: Forces, order: tuple[int, ...], num_vehicles: int, size: int) -> None:
        self.disturbance, self.num_vehicles, self.size = disturbance, num_vehicles, size
        self.picked = np.asarray(order) - 1

    def forces(self, step: int, velocity_error: StateFn | None = None) -> FloatArray:
        d = np.zeros(self.size)
        d[: self.num_vehicles] = self.disturbance.forces(step)
        return d[self.picked]


def simulate_roster(
    params: PlatoonParams,
    leader: LeaderProfile,
    disturbance: Forces,
    dt: float,
    roster: Roster,
    law: Law | None = None,
    dynamics: Dynamics | None = None,
    topology: Topology | None = None,
    stop_on_collision: bool = False,
    interrupt: Callable[[], None] | None = None,
    links: LinkPlan | None = None,
    seed: int = 0,
    fallback: Fallback | None = None,
    sensor_noise: SensorModel | None = None,
    delay_steps: int = 0,
) -> Trajectory:
    """A sampled-data run whose platoon changes (:mod:`platoon_core.model.manoeuvres`): each stage's platoon
    is a string run by :func:`simulate_sampled` from the state the stage before left, so a stage is bit for bit
    the run of that string from that state. The trajectory has a column for every vehicle of the roster, NaN
    where a vehicle is not in the platoon. Over a change, the links between the same two vehicles keep what they
    held (:meth:`StringLink.carry`)."""
    law = law or Bidirectional()
    dynamics = dynamics or DoubleIntegrator()
    topology = topology or law.default_topology()
    size, num_steps, N = roster.size, roster.stages[-1].end, params.N
    everyone = roster.params(params)
    start = dynamics.at_rest(*initial_state(params, leader, law))
    x, v, a = (np.full(size, np.nan) for _ in range(3))
    x[:N], v[:N], a[:N] = start.position, start.velocity, start.acceleration
    published, controller_state = np.zeros(size), np.zeros(size)  # what each published last; its law's controller state
    lagged = "acceleration" in dynamics.states
    rows = [np.full((num_steps + 1, size), np.nan) for _ in ("x", "v", "a")]
    inputs = [np.full((num_steps, size), np.nan) for _ in ("force", "disturbance", "spacing_error", "link_age")]
    fallen = np.zeros((num_steps, size), dtype=bool)
    link: StringLink | None = None
    leader_rows, last, diverged, collided = np.empty((num_steps + 1, 3)), 0, None, None
    for stage in roster.stages:
        if stage.entry is not None:  # beside the vehicle it is modelled on, at its speed
            entering, beside = stage.entry.vehicle - 1, stage.entry.beside - 1
            x[entering], v[entering], a[entering] = x[beside] + stage.entry.offset, v[beside], a[beside]
            # it publishes the force of the vehicle beside it, and its controller picks up what that force commands
            published[entering] = published[beside]
            controller_state[entering] = law.entering_controller_state(float(published[beside]), float(everyone.m[beside]))
        at = np.asarray(stage.order) - 1
        table = topology.table(len(stage.order))
        stage_link = StringLink(links or LinkPlan(), seed, table, delay_steps, sensor_noise, stage.order, stage.first)
        if link is not None:
            stage_link.carry(link)
        link = stage_link
        part = simulate_sampled(
            roster.stage_params(params, stage),
            leader,
            _StageForces(disturbance, stage.order, N, size),
            dt,
            stage.end - stage.first,
            interrupt=interrupt,
            law=law,
            dynamics=roster.stage_dynamics(dynamics, stage),
            topology=topology,
            stop_on_collision=stop_on_collision,
            fallback=fallback,
            delay_steps=delay_steps,
            start=Start(stage.first, VehicleStates(x[at], v[at], a[at]), published[at], controller_state[at], link),
        )
        done = part.num_steps
        span = slice(stage.first, stage.first + done + 1)
        leader_rows[span] = part.leader
        rows[0][span, at], rows[1][span, at] = part.position, part.velocity
        if part.acceleration is not None:
            rows[2][span, at] = part.acceleration
        for out, values in zip(inputs, (part.force, part.disturbance, part.spacing_error, part.link_age), strict=True):
            if values is not None:
                out[stage.first : stage.first + done, at] = values
        if part.fallback is not None:
            fallen[stage.first : stage.first + done, at] = part.fallback
        x[at], v[at] = part.position[-1], part.velocity[-1]
        if part.controller_state is not None:
            controller_state[at] = part.controller_state
        if done:  # the state a stage ends in: its model's acceleration, or the last step's (u + d) / m
            a[at] = part.acceleration[-1] if part.acceleration is not None else (part.force[-1] + part.disturbance[-1]) / part.params.m
            published[at] = part.force[-1]
        last = stage.first + done
        diverged = None if part.diverged_at is None else (part.diverged_at[0], stage.order[part.diverged_at[1] - 1])
        collided = None if part.collided_at is None else (part.collided_at[0], stage.order[part.collided_at[1] - 1])
        if diverged or collided:
            break
    end = last + 1
    return Trajectory(
        everyone,
        dt,
        np.arange(end) * dt,
        leader_rows[:end],
        rows[0][:end],
        rows[1][:end],
        inputs[0][:last],
        inputs[1][:last],
        inputs[2][:last],
        diverged,
        rows[2][:end] if lagged else None,
        collided,
        inputs[3][:last] if link is not None and link.active else None,
        fallen[:last] if fallback is not None else None,
        roster=roster,
        controller_state=None if part.controller_state is None else controller_state,  # a law's, the same every stage
    )


def simulate_continuous(
    params: PlatoonParams,
    leader: LeaderProfile,
    disturbance: DisturbanceProfile,
    dt: float,
    num_steps: int,
    interrupt: Callable[[], None] | None = None,
) -> Trajectory:
    """Continuous-time run sampled every dt (DOP853, rtol = atol = 1e-10); ``interrupt`` as for :func:`simulate_sampled`,
    called at every evaluation of the model."""
    N = params.N
    position, velocity = initial_state(params, leader)
    time = np.arange(num_steps + 1) * dt

    def forces_at(t: float, x: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        x0, v0, _ = leader.state(t)
        force, spacing_error = control_forces(params, x0, v0, x, v)
        step = min(int(np.floor(t / dt + 1e-9)), num_steps - 1)
        d = disturbance.forces(step, lambda: v - v0)
        return force, d, spacing_error

    def rhs(t: float, y: FloatArray) -> FloatArray:
        if interrupt is not None:
            interrupt()
        x, v = y[:N], y[N:]
        force, d, _ = forces_at(t, x, v)
        return np.concatenate((v, (force + d) / params.m))

    from scipy.integrate import solve_ivp  # here, not at the top: it costs every node process ~0.5 s to import

    solution = solve_ivp(
        rhs,
        (0.0, time[-1]),
        np.concatenate((position, velocity)),
        method="DOP853",
        t_eval=time,
        rtol=CONTINUOUS_TOLERANCE,
        atol=CONTINUOUS_TOLERANCE,
    )
    if not solution.success:
        raise RuntimeError(f"continuous integration failed: {solution.message}")
    x, v = solution.y[:N].T, solution.y[N:].T
    leader_states = np.array([leader.state(t) for t in time])
    pairs = [forces_at(t, xi, vi) for t, xi, vi in zip(time[:-1], x[:-1], v[:-1])]
    force = np.array([p[0] for p in pairs]).reshape(num_steps, N)
    dist = np.array([p[1] for p in pairs]).reshape(num_steps, N)
    errors = np.array([spacing_errors(params, ls[0], xi) for ls, xi in zip(leader_states[:-1], x[:-1])]).reshape(num_steps, N)
    return Trajectory(params, dt, time, leader_states, x, v, force, dist, errors)
