"""Leader and disturbance scenarios, shared by the reference simulator and the supervisor node.

A scenario is written like ``step:speed=1,time=0`` (kind, colon, comma-separated
key=value options); :func:`parse_leader` and :func:`parse_disturbance` check it
and fill in defaults, and the canonical spelling is what runs record.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from platoon_core.params import FloatArray, ParameterError, PlatoonParams


@dataclass(frozen=True)
class Spec:
    """A parsed scenario: its kind and its options (all floats)."""

    kind: str
    options: dict[str, float] = field(default_factory=dict)
    source: str = ""  # kind "bag": the recorded run the inputs come from

    def __str__(self) -> str:
        if self.kind == BAG:
            return f"{BAG}:{self.source}"
        if not self.options:
            return self.kind
        return f"{self.kind}:" + ",".join(f"{k}={_number(v)}" for k, v in self.options.items())


def _number(value: float) -> str:
    return str(int(value)) if float(value).is_integer() and abs(value) < 1e15 else repr(float(value))


#: ``bag:RUN_DIR``: the leader motion or the disturbances recorded in an earlier run.
BAG = "bag"


@dataclass(frozen=True)
class RecordedInputs:
    """What a recorded run's platoon was driven by, step by step."""

    dt: float
    num_steps: int
    N: int
    leader: FloatArray  # (K + 1, 3): x0, v0, a0 at each step
    forces: FloatArray  # (K, N): the disturbance each vehicle applied over [t_k, t_k+1)
    #: The speed the platoon started with, in equilibrium: the vehicles' step-0 speed. It is not the leader's
    #: step-0 speed when the leader's speed steps at t = 0 (the recorded step 0 is already after the step).
    initial_velocity: float


@functools.lru_cache(maxsize=8)
def recorded_inputs(source: str) -> RecordedInputs:
    """Read (once) the leader states and applied disturbances of a recorded run."""
    # here: at the top this would be the cycle scenarios -> bagread -> run -> scenarios (a bag's config holds
    # scenarios); breaking it needs a bag reader that stops at config fields (issue #12)
    from platoon_core.bagread import read_run

    run = read_run(source)
    states = run.states
    leader = np.stack((states["position"][0], states["velocity"][0], states["acceleration"][0]), axis=1)
    forces = states["disturbance"][1:, 1:].T
    complete = int(np.flatnonzero(np.isfinite(leader).all(axis=1)).size) - 1
    steps = min(complete, int(np.isfinite(forces).all(axis=1).sum()))
    initial = float(states["velocity"][1, 0])
    if not math.isfinite(initial):  # vehicle 1's step 0 was not recorded: the leader's is the best guess left
        initial = float(leader[0, 1])
    return RecordedInputs(run.config.dt, steps, run.config.params.N, leader[: steps + 1], forces[:steps], initial)


#: The largest magnitude of a scenario option: far beyond any physical speed, force or time, yet small enough that
#: no profile overflows over the longest run (make fuzz, session 8: constant:speed=1.6e308 gave an infinite
#: position after one second).
OPTION_LIMIT = 1e12


def parse_spec(argument: str, text: str, kinds: Mapping[str, Mapping[str, float]]) -> Spec:
    """Parse ``kind:key=value,...`` (or ``bag:RUN_DIR``) against the allowed kinds and their defaults."""
    kind, _, rest = text.strip().partition(":")
    if kind == BAG:
        if not rest:
            raise ParameterError(argument, "bag: give the recorded run's directory, as bag:RUN_DIR")
        return Spec(BAG, {}, str(Path(rest).expanduser().resolve()))
    if kind not in kinds:
        raise ParameterError(argument, f"unknown scenario {kind!r}; choose one of {', '.join(kinds)}")
    options = dict(kinds[kind])
    for item in filter(None, (part.strip() for part in rest.split(","))):
        key, sep, value = item.partition("=")
        if not sep or key not in options:
            allowed = ", ".join(options) or "none"
            raise ParameterError(argument, f"{kind}: unknown option {item!r}; options are {allowed}")
        try:
            number = float(value)
        except ValueError as error:
            raise ParameterError(argument, f"{kind}: option {key} must be a number, got {value!r}") from error
        if not math.isfinite(number):
            raise ParameterError(argument, f"{kind}: option {key} must be finite, got {value!r}")
        if abs(number) > OPTION_LIMIT:
            raise ParameterError(argument, f"{kind}: option {key} must be at most {OPTION_LIMIT:g} in magnitude, got {value!r}")
        options[key] = number
    return Spec(kind, options)


# ----------------------------------------------------------------------------- leader


LEADER_KINDS: dict[str, dict[str, float]] = {
    "constant": {"speed": 1.0},
    "step": {"speed": 1.0, "initial": 0.0, "time": 0.0},
    "ramp": {"accel": 0.5, "initial": 0.0, "start": 0.0, "end": 10.0},
    "sine": {"speed": 1.0, "amplitude": 0.5, "frequency": 0.05},
    "brake": {"speed": 1.0, "decel": 1.0, "time": 5.0},
}


@dataclass(frozen=True)
class LeaderProfile:
    """Motion of the virtual leader: position, velocity and acceleration at time t."""

    spec: Spec

    def state(self, t: float) -> tuple[float, float, float]:
        """(x0, v0, a0) at time t >= 0; at a speed step, t = time is already after it."""
        o = self.spec.options
        kind = self.spec.kind
        if kind == BAG:
            return self._recorded(t)
        if kind == "constant":
            return o["speed"] * t, o["speed"], 0.0
        if kind == "step":
            if t < o["time"]:
                return o["initial"] * t, o["initial"], 0.0
            return o["initial"] * o["time"] + o["speed"] * (t - o["time"]), o["speed"], 0.0
        if kind == "ramp":
            start, end, accel, v_init = o["start"], o["end"], o["accel"], o["initial"]
            tc = min(max(t, start), end)
            position = v_init * t + 0.5 * accel * (tc - start) ** 2 + accel * (end - start) * max(t - end, 0.0)
            accelerating = start <= t < end
            return position, v_init + accel * (tc - start), accel if accelerating else 0.0
        if kind == "sine":
            w = 2.0 * math.pi * o["frequency"]
            if w == 0.0:
                return o["speed"] * t, o["speed"], 0.0
            position = o["speed"] * t + o["amplitude"] * (1.0 - math.cos(w * t)) / w
            return position, o["speed"] + o["amplitude"] * math.sin(w * t), o["amplitude"] * w * math.cos(w * t)
        # brake: constant speed, then constant deceleration to standstill.
        speed, decel, t_brake = o["speed"], o["decel"], o["time"]
        if t < t_brake:
            return speed * t, speed, 0.0
        stop = speed / decel if decel > 0 else math.inf
        tau = min(t - t_brake, stop)
        moving = t - t_brake < stop
        return speed * t_brake + speed * tau - 0.5 * decel * tau**2, speed - decel * tau, -decel if moving else 0.0

    def _recorded(self, t: float) -> tuple[float, float, float]:
        """The recorded leader: exact at the steps, and held acceleration between them."""
        inputs = recorded_inputs(self.spec.source)
        k = min(int(math.floor(t / inputs.dt + 1e-9)), inputs.num_steps)
        x, v, a = (float(value) for value in inputs.leader[k])
        tau = max(t - k * inputs.dt, 0.0)
        if tau < 1e-12 * max(inputs.dt, 1.0):
            return x, v, a
        return x + v * tau + 0.5 * a * tau * tau, v + a * tau, a

    def initial_velocity(self) -> float:
        """Speed the platoon is in equilibrium with before t = 0 (the step's 'before')."""
        if self.spec.kind == BAG:
            return recorded_inputs(self.spec.source).initial_velocity
        if self.spec.kind in ("step", "ramp"):
            return self.spec.options["initial"]
        return self.spec.options["speed"]


def parse_leader(text: str) -> LeaderProfile:
    """Check a ``--leader`` value such as ``step:speed=1``."""
    spec = parse_spec("leader", text, LEADER_KINDS)
    o = spec.options
    if spec.kind == "ramp" and o["end"] < o["start"]:
        raise ParameterError("leader", f"ramp: end ({o['end']}) must be >= start ({o['start']})")
    if spec.kind == "brake" and o["decel"] <= 0:
        raise ParameterError("leader", f"brake: decel must be > 0, got {o['decel']}")
    if spec.kind == "sine" and o["frequency"] < 0:
        raise ParameterError("leader", f"sine: frequency must be >= 0, got {o['frequency']}")
    return LeaderProfile(spec)


# ------------------------------------------------------------------------ disturbance

DISTURBANCE_KINDS: dict[str, dict[str, float]] = {
    "none": {},
    "pulse": {"vehicle": 1.0, "force": 1.0, "start": 0.0, "width": 1.0},
    "impulse": {"vehicle": 1.0, "impulse": 1.0, "time": 0.0},
    "step": {"vehicle": 1.0, "force": 1.0, "start": 0.0},
    "sine": {"vehicle": 0.0, "amplitude": 1.0, "frequency": 0.1},
    "noise": {"vehicle": 0.0, "norm": 1.0},
    "worst": {"tf": 200.0},
    "gramian-worst": {"tf": 0.0},
}

#: Memory the gramian worst case may take for its lifted map (2N x N per step of its horizon) [bytes].
GRAMIAN_MEMORY = 8 * 2**30

#: State a disturbance may depend on: the vehicles' velocity errors v_i - v0 at step k.
StateFn = Callable[[], FloatArray]


@dataclass
class DisturbanceProfile:
    """Disturbance forces d_k (N values) for each control step k.

    ``state_dependent`` profiles (the paper's worst case) need the platoon's
    state at step k, so a supervisor cannot publish them ahead of the vehicles.
    """

    spec: Spec
    params: PlatoonParams
    dt: float
    num_steps: int
    seed: int = 0
    _table: FloatArray | None = None

    def __post_init__(self) -> None:
        o, N = self.spec.options, self.params.N
        if "vehicle" in o and not (o["vehicle"].is_integer() and 0 <= o["vehicle"] <= N):
            zero = " or 0 for all" if self.spec.kind in ("sine", "noise") else ""
            raise ParameterError(
                "disturbance", f"{self.spec.kind}: vehicle must be an integer in 1..{N}{zero}, got {_number(o['vehicle'])}"
            )
        if self.spec.kind in ("pulse", "impulse", "step") and o["vehicle"] == 0:
            raise ParameterError("disturbance", f"{self.spec.kind}: vehicle must be in 1..{N}")
        if self.spec.kind == "pulse" and o["width"] <= 0:
            raise ParameterError("disturbance", f"pulse: width must be > 0, got {o['width']}")
        if self.spec.kind == "worst" and o["tf"] <= 0:
            raise ParameterError("disturbance", f"worst: tf must be > 0, got {o['tf']}")
        if self.spec.kind == "gramian-worst":
            steps = max(1, round((o["tf"] if o["tf"] > 0 else self.num_steps * self.dt) / self.dt))
            if not (o["tf"] >= 0 and 2 * steps * 2 * N * N * 8 <= GRAMIAN_MEMORY):  # its lifted map, before it is made
                raise ParameterError("disturbance", f"gramian-worst: tf = {o['tf']} s needs its lifted map over {steps} steps; too large")
        if self.spec.kind == "noise":
            rng = np.random.default_rng(self.seed)
            table = np.zeros((self.num_steps, N))
            columns = slice(None) if o["vehicle"] == 0 else int(o["vehicle"]) - 1
            table[:, columns] = rng.standard_normal(table[:, columns].shape)
            energy = float(np.sum(table**2) * self.dt)
            self._table = table * (o["norm"] / math.sqrt(energy)) if energy > 0 else table
        if self.spec.kind == "gramian-worst":
            # here: scipy's linear algebra costs every vehicle process 0.31 s to import, and only this kind needs it
            from platoon_core.theory import sampled_worst_case

            tf = o["tf"] if o["tf"] > 0 else self.num_steps * self.dt
            steps = max(1, int(round(tf / self.dt)))
            try:
                worst = sampled_worst_case(self.params, self.dt, steps)
            except (OverflowError, np.linalg.LinAlgError) as error:
                raise ParameterError(
                    "disturbance", f"gramian-worst: no worst case for these gains and dt = {self.dt} s ({error})"
                ) from error
            assert worst.signal is not None
            if not np.isfinite(worst.signal).all():
                raise ParameterError("disturbance", f"gramian-worst: the worst case over tf = {tf} s is not finite for these gains and dt")
            self._table = worst.signal

    @property
    def state_dependent(self) -> bool:
        return self.spec.kind == "worst"

    def forces(self, step: int, velocity_error: StateFn | None = None) -> FloatArray:
        """d at step k (held over [t_k, t_k+1)); ``velocity_error`` is needed for 'worst'."""
        o, N, dt = self.spec.options, self.params.N, self.dt
        t = step * dt
        d = np.zeros(N)
        kind = self.spec.kind
        if kind == "pulse":
            if o["start"] <= t + 1e-12 and t + 1e-12 < o["start"] + o["width"]:
                d[int(o["vehicle"]) - 1] = o["force"]
        elif kind == "impulse":
            if step == int(round(o["time"] / dt)):
                d[int(o["vehicle"]) - 1] = o["impulse"] / dt
        elif kind == "step":
            if t + 1e-12 >= o["start"]:
                d[int(o["vehicle"]) - 1] = o["force"]
        elif kind == "sine":
            value = o["amplitude"] * math.sin(2.0 * math.pi * o["frequency"] * t)
            if o["vehicle"] == 0:
                d[:] = value
            else:
                d[int(o["vehicle"]) - 1] = value
        elif kind == BAG:
            forces = recorded_inputs(self.spec.source).forces
            if step < len(forces):
                d = forces[step].copy()
        elif kind in ("noise", "gramian-worst"):
            assert self._table is not None
            if step < len(self._table):
                d = self._table[step].copy()
        elif kind == "worst":
            if t + 1e-12 < o["tf"]:
                if velocity_error is None:
                    raise ValueError("the 'worst' disturbance needs the platoon's state")
                momentum = self.params.m * velocity_error()
                norm = float(np.linalg.norm(momentum))
                direction = momentum / norm if norm > 0 else np.full(N, 1.0 / math.sqrt(N))
                d = direction / math.sqrt(o["tf"])
        return d


def parse_disturbance(text: str, params: PlatoonParams, dt: float, num_steps: int, seed: int = 0) -> DisturbanceProfile:
    """Check a ``--disturbance`` value such as ``pulse:vehicle=3,force=1``."""
    return DisturbanceProfile(parse_spec("disturbance", text, DISTURBANCE_KINDS), params, dt, num_steps, seed)


def check_recorded(argument: str, source: str, dt: float, num_steps: int, N: int | None = None) -> None:
    """Fail fast if a recorded run cannot drive this one (other dt, fewer steps, other N)."""
    from platoon_core.bagread import BagError  # here: see recorded_inputs

    try:
        inputs = recorded_inputs(source)
    except BagError as error:
        raise ParameterError(argument, f"bag: {error}") from error
    if abs(inputs.dt - dt) > 1e-12:
        raise ParameterError(argument, f"bag: the recorded run has dt = {inputs.dt:g} s; run with --dt {inputs.dt:g}")
    if num_steps > inputs.num_steps:
        raise ParameterError(
            argument, f"bag: the recorded run has {inputs.num_steps} steps; --duration is at most {inputs.num_steps * dt:g} s"
        )
    if N is not None and N != inputs.N:
        raise ParameterError(argument, f"bag: the recorded run has N = {inputs.N}; its disturbances need --N {inputs.N}")
