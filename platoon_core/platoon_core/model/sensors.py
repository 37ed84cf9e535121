"""Sensor noise as a plug-in: what a vehicle's radar measures of the vehicles next to it, seeded, the same in both
engines (``--sensor-noise gauss:position=,speed=``).

A vehicle senses the position and speed of its predecessor and its follower (:func:`platoon_core.model.laws.sees`);
with noise, each measurement is the true value plus a zero-mean Gaussian error of the model's standard deviation,
drawn afresh at every step and independently for every reader and every vehicle it senses. What comes over the link
is exact (the link may lose it: :mod:`platoon_core.model.links`). The errors of vehicle i's radar on vehicle j at
step k are a function of (seed, i, j, k) alone: each pair draws two standard normals a step, in order, from its own
PCG64 stream, so a vehicle node and the reference engine add the same errors.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from platoon_core.common.errors import ParameterError
from platoon_core.model.spec import Written, parse_written

#: A run's sensors when nothing is said: exact.
EXACT = "none"

#: Steps a noise pattern draws at once.
BLOCK = 1024

#: Where the radars' streams differ from the links' (:mod:`platoon_core.model.links`) for the same seed and pair.
_STREAM = 1


@dataclass(frozen=True, kw_only=True)
class SensorModel(Written):
    """How a radar errs; options as fields (standard deviations)."""

    kind: ClassVar[str]
    position: float = 0.0  # [m]
    speed: float = 0.0  # [m/s]

    @property
    def exact(self) -> bool:
        return self.position == 0.0 and self.speed == 0.0


@dataclass(frozen=True, kw_only=True)
class Exact(SensorModel):
    """``none``: a radar measures what is."""

    kind = EXACT


@dataclass(frozen=True, kw_only=True)
class Gaussian(SensorModel):
    """``gauss:position=,speed=``: zero-mean Gaussian errors of these standard deviations [m, m/s] on the position
    and the speed it senses (so on the gap and the relative speed)."""

    kind = "gauss"
    position: float = 0.1
    speed: float = 0.05

    def __post_init__(self) -> None:
        for name in ("position", "speed"):
            if not getattr(self, name) >= 0:
                raise ParameterError("sensor_noise", f"gauss: {name} is a standard deviation, >= 0; got {getattr(self, name)}")


#: Every sensor model, by its kind.
SENSOR_MODELS: dict[str, type[SensorModel]] = {model.kind: model for model in (Exact, Gaussian)}


def parse_sensor_noise(text: str) -> SensorModel:
    """Check a ``--sensor-noise`` value such as ``gauss:position=0.1,speed=0.05`` (a ParameterError names the flag)."""
    return parse_written("sensor_noise", text or EXACT, SENSOR_MODELS, what="sensor model")


class NoisePattern:
    """The errors of vehicle ``reader``'s radar on vehicle ``sensed``, step by step, asked for in increasing order."""

    def __init__(self, model: SensorModel, seed: int, reader: int, sensed: int) -> None:
        self.scale = np.array([model.position, model.speed])
        self.generator = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(_STREAM, reader, sensed))))
        self.block: list[list[float]] = []
        self.first = 0  # the step the block starts with

    def errors(self, step: int) -> list[float]:
        """The [position, speed] errors of ``step`` [m, m/s]; steps between those asked for are skipped."""
        while step - self.first >= len(self.block):
            self.first += len(self.block)
            self.block = (self.scale * self.generator.standard_normal((BLOCK, 2))).tolist()
        return self.block[step - self.first]
