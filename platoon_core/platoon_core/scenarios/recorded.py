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

from platoon_core import run_rules
from platoon_core.bagfile import BagContents, BagError, bag_file, config_fields, read_metadata, read_states
from platoon_core.params import FloatArray, ParameterError, PlatoonParams
from platoon_core.scenarios.disturbances import Tabulated
from platoon_core.scenarios.leaders import LeaderProfile
from platoon_core.scenarios.spec import BAG, Spec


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


def _run_fields(fields: dict[str, Any]) -> tuple[int, int, float, str]:
    """N, K, dt and run ID of a recorded config, checked as a run's are (memory included)."""
    N = run_rules.run_vehicles(fields["num_vehicles"])
    steps = run_rules.integer("num_steps", fields["num_steps"], 1, run_rules.MAX_STEPS)
    run_rules.memory(N, steps)
    return N, steps, run_rules.dt(fields["dt"]), str(fields["run_id"])


@functools.lru_cache(maxsize=8)
def recorded_inputs(source: str) -> RecordedInputs:
    """Read (once) the leader states and applied disturbances of a recorded run; BagError if it is not one."""
    path = Path(source)
    read_metadata(path)
    try:
        N, K, dt, run_id = _run_fields(config_fields(path, BagContents(bag_file(path))))
    except ParameterError as error:
        raise BagError(f"{path}: its config describes no valid run ({error})") from error
    states = read_states(path, N, K, run_id).states
    leader = np.stack((states["position"][0], states["velocity"][0], states["acceleration"][0]), axis=1)
    forces = states["disturbance"][1:, 1:].T
    complete = int(np.flatnonzero(np.isfinite(leader).all(axis=1)).size) - 1
    steps = min(complete, int(np.isfinite(forces).all(axis=1).sum()))
    initial = float(states["velocity"][1, 0])
    if not math.isfinite(initial):  # vehicle 1's step 0 was not recorded: the leader's is the best guess left
        initial = float(leader[0, 1])
    return RecordedInputs(dt, steps, N, leader[: steps + 1], forces[:steps], initial)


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
        k = min(int(math.floor(t / inputs.dt + 1e-9)), inputs.num_steps)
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
    """Fail fast if a recorded run cannot drive this one (other dt, fewer steps, other N)."""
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
