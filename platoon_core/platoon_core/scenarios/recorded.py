"""``bag:RUN_DIR``: a leader or disturbances replayed from a recorded run, read through the bag file layer.

The source is read once, on first use (a bag that records a ``bag:`` run names its source and can be read
without it); :func:`check_recorded` reads it up front, so that a run refuses a source that cannot drive it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Self

import numpy as np

from platoon_core.common import run_rules
from platoon_core.common.errors import ParameterError
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.spec import BAG, Spec
from platoon_core.scenarios.disturbances import Tabulated
from platoon_core.scenarios.leaders import LeaderProfile


@dataclass(frozen=True)
class RecordedInputs:
    """What a recorded run's platoon was driven by, step by step, up to the first step the recording lacks.

    A replay needs every step of the prefix it runs over, so each input is cut at its first missing state,
    never at a count of the states present (a hole would otherwise be replayed as a NaN).
    """

    dt: float
    N: int
    recorded_steps: int  # K of the recorded run
    leader: FloatArray  # (L + 1, 3): x0, v0, a0 at each step 0..L the recording has whole
    forces: FloatArray  # (F, N): the disturbance each vehicle applied over [t_k, t_k+1), k < F
    #: The speed the platoon started with, in equilibrium: the vehicles' step-0 speed. It is not the leader's
    #: step-0 speed when the leader's speed steps at t = 0 (the recorded step 0 is already after the step).
    #: NaN if vehicle 1's step 0 was not recorded.
    initial_velocity: float
    #: The first state (vehicle, step) each input lacks within the recorded run, None if it has them all.
    leader_gap: tuple[int, int] | None
    forces_gap: tuple[int, int] | None

    @property
    def leader_steps(self) -> int:
        """The last step of the leader's whole prefix (-1: not even step 0)."""
        return len(self.leader) - 1

    @property
    def force_steps(self) -> int:
        """How many steps the disturbances cover, from step 0 on."""
        return len(self.forces)


def _whole_prefix(rows: FloatArray) -> int:
    """How many leading rows are finite throughout."""
    missing = np.flatnonzero(~np.isfinite(rows).all(axis=1))
    return int(missing[0]) if missing.size else len(rows)


def _run_fields(fields: dict[str, Any]) -> tuple[int, int, float, str]:
    """N, K, dt and run ID of a recorded config, checked as a run's are (memory included)."""
    N = run_rules.run_vehicles(fields["num_vehicles"])
    steps = run_rules.integer("num_steps", fields["num_steps"], 1, run_rules.MAX_STEPS)
    run_rules.memory(N, steps)
    return N, steps, run_rules.dt(fields["dt"]), str(fields["run_id"])


@functools.lru_cache(maxsize=8)
def recorded_inputs(source: str) -> RecordedInputs:
    """Read (once) the leader states and applied disturbances of a recorded run; BagError if it is not one."""
    # here: the bag layer (rosbags, mcap) costs every node process 0.07 s to import, and only a "bag:" input reads it
    from platoon_core.bag.file import BagContents, BagError, bag_file, config_fields, read_metadata, read_states

    path = Path(source)
    read_metadata(path)
    try:
        N, K, dt, run_id = _run_fields(config_fields(path, BagContents(bag_file(path))))
    except ParameterError as error:
        raise BagError(f"{path}: its config describes no valid run ({error})") from error
    states = read_states(path, N, K, run_id).states
    leader = np.stack((states["position"][0], states["velocity"][0], states["acceleration"][0]), axis=1)
    # the disturbance vehicle i recorded at step k + 1 is the one it applied over [t_k, t_k+1)
    forces = states["disturbance"][1:, 1:].T
    led, forced = _whole_prefix(leader), _whole_prefix(forces)
    initial = float(states["velocity"][1, 0])  # the speed the platoon starts with
    gaps = [(0, led)] if led <= K else []
    if not math.isfinite(initial):
        gaps.append((1, 0))
    leader_gap = min(gaps, key=lambda gap: gap[::-1], default=None)
    forces_gap = None
    if forced < K:
        forces_gap = (int(np.flatnonzero(~np.isfinite(forces[forced]))[0]) + 1, forced + 1)
    return RecordedInputs(dt, N, K, leader[:led], forces[:forced], initial, leader_gap, forces_gap)


@dataclass(frozen=True)
class RecordedLeader(LeaderProfile):
    """The recorded leader: exact at the steps, and held acceleration between them."""

    kind = BAG
    source: str = ""

    @classmethod
    def from_spec(cls, spec: Spec) -> Self:
        return cls(spec.source)

    @property
    def spec(self) -> Spec:
        return Spec(BAG, {}, self.source)

    def state(self, t: float) -> tuple[float, float, float]:
        inputs = recorded_inputs(self.source)
        k = min(int(math.floor(t / inputs.dt + 1e-9)), inputs.leader_steps)
        x, v, a = (float(value) for value in inputs.leader[k])
        tau = max(t - k * inputs.dt, 0.0)
        if tau < 1e-12 * max(inputs.dt, 1.0):
            return x, v, a
        return x + v * tau + 0.5 * a * tau * tau, v + a * tau, a

    def initial_velocity(self) -> float:
        return recorded_inputs(self.source).initial_velocity


@dataclass(frozen=True, kw_only=True)
class RecordedDisturbance(Tabulated):
    """The forces each vehicle of the recorded run applied, step by step."""

    kind: ClassVar[str] = BAG
    source: str = ""

    @classmethod
    def from_spec(cls, spec: Spec, params: PlatoonParams, dt: float, num_steps: int, seed: int = 0) -> Self:
        return cls(params=params, dt=dt, num_steps=num_steps, seed=seed, source=spec.source)

    @property
    def spec(self) -> Spec:
        return Spec(BAG, {}, self.source)

    def build_table(self) -> FloatArray:
        return recorded_inputs(self.source).forces


def check_recorded(argument: str, source: str, dt: float, num_steps: int, N: int | None = None) -> None:
    """Fail fast if a recorded run cannot drive this one: another dt, another N, or a step of the prefix this
    run needs not recorded. The leader (``N`` None) needs its steps 0..K and vehicle 1's step 0 (the initial
    speed); the disturbances (``N`` given) need every vehicle's steps 1..K."""
    from platoon_core.bag.file import BagError  # here: see recorded_inputs

    try:
        inputs = recorded_inputs(source)
    except BagError as error:
        raise ParameterError(argument, f"bag: {error}") from error
    if abs(inputs.dt - dt) > 1e-12:
        raise ParameterError(argument, f"bag: the recorded run has dt = {inputs.dt:g} s; run with --dt {inputs.dt:g}")
    if N is not None and N != inputs.N:
        raise ParameterError(argument, f"bag: the recorded run has N = {inputs.N}; its disturbances need --N {inputs.N}")
    if N is None:  # the leader: its states at steps 0..K, and the platoon's initial speed
        gap, whole = inputs.leader_gap, inputs.leader_steps if math.isfinite(inputs.initial_velocity) else -1
    else:  # the disturbances: every vehicle's states at steps 1..K
        gap, whole = inputs.forces_gap, inputs.force_steps
    if num_steps <= whole:
        return
    if gap is not None:  # within the recorded run, and so before this run's end
        vehicle, step = gap
        who = "the leader (vehicle 0)" if vehicle == 0 else f"vehicle {vehicle}"
        limit = f"--duration is at most {whole * dt:g} s" if whole > 0 else "it cannot drive a run"
        raise ParameterError(argument, f"bag: step {step} of {who} is missing from the recorded run, the first this run needs; {limit}")
    raise ParameterError(
        argument, f"bag: the recorded run has {inputs.recorded_steps} steps; --duration is at most {inputs.recorded_steps * dt:g} s"
    )
