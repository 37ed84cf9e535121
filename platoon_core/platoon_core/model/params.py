"""Platoon parameters: broadcasting, validation and the paper's assumptions."""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from platoon_core.common.errors import ParameterError
from platoon_core.common.yamltext import read_mapping

FloatArray = npt.NDArray[np.floating[Any]]

#: Per-vehicle parameters and their meaning, for messages and ``--help``.
PER_VEHICLE = {
    "r": "velocity coupling r_i [N s/m], > 0",
    "a": "position coupling a_i [N/m], > 0",
    "m": "mass m_i [kg], > 0",
    "spacing": "desired spacing to the predecessor delta_ref_i [m], finite",
}
SCALARS = {"N": "number of vehicles, integer >= 1", "hp": "velocity asymmetry h_p, finite", "hd": "position asymmetry h_Delta, finite"}


#: Largest string the parameters describe (the theory's sparse sigma_min goes this far; runs stop far sooner).
MAX_VEHICLES = 10_000_000


class TheoryWarning(UserWarning):
    """The parameters are valid but outside the assumptions of the paper's theorems."""


def _as_vector(name: str, value: float | Sequence[float] | FloatArray, n: int) -> FloatArray:
    """Broadcast a scalar or check a list of length ``n``."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ParameterError(name, f"must be a number or a list of {n} numbers, got {value!r}") from error
    if array.ndim == 0:
        array = np.full(n, float(array))
    elif array.ndim != 1 or array.size != n:
        raise ParameterError(name, f"must be a scalar or a list of N = {n} values, got {array.size} values")
    return array.copy()


@dataclass(frozen=True)
class PlatoonParams:
    """Parameters of a string of N vehicles behind a virtual leader.

    Index 0 of every array is vehicle 1 (the first real vehicle). ``spacing[i]``
    is the desired distance between vehicle i+1 and its predecessor.
    """

    N: int
    hp: float = 0.0
    hd: float = 0.0
    r: FloatArray = field(default_factory=lambda: np.ones(1))
    a: FloatArray = field(default_factory=lambda: np.ones(1))
    m: FloatArray = field(default_factory=lambda: np.ones(1))
    spacing: FloatArray = field(default_factory=lambda: np.zeros(1))

    @classmethod
    def create(
        cls,
        N: int,
        hp: float = 0.0,
        hd: float = 0.0,
        r: float | Sequence[float] | FloatArray = 1.0,
        a: float | Sequence[float] | FloatArray = 1.0,
        m: float | Sequence[float] | FloatArray = 1.0,
        spacing: float | Sequence[float] | FloatArray = 0.0,
        warn: bool = True,
    ) -> PlatoonParams:
        """Validate and broadcast; raise :class:`ParameterError` on bad input."""
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or not 1 <= N <= MAX_VEHICLES:
            raise ParameterError("N", f"must be an integer in 1..{MAX_VEHICLES}, got {N!r}")
        N = int(N)
        values: dict[str, float] = {}
        for name, value in (("hp", hp), ("hd", hd)):
            try:
                number = float(value)
            except (TypeError, ValueError) as error:
                raise ParameterError(name, f"must be a finite number, got {value!r}") from error
            if not math.isfinite(number):
                raise ParameterError(name, f"must be a finite number, got {value!r}")
            values[name] = number
        arrays = {name: _as_vector(name, value, N) for name, value in (("r", r), ("a", a), ("m", m), ("spacing", spacing))}
        for name in ("r", "a", "m"):
            bad = np.flatnonzero(~(np.isfinite(arrays[name]) & (arrays[name] > 0)))
            if bad.size:
                value = float(arrays[name][bad[0]])
                raise ParameterError(name, f"must be finite and > 0 for every vehicle; vehicle {bad[0] + 1} has {value}")
        bad = np.flatnonzero(~np.isfinite(arrays["spacing"]))
        if bad.size:
            raise ParameterError("spacing", f"must be finite; vehicle {bad[0] + 1} has {float(arrays['spacing'][bad[0]])}")
        params = cls(N=N, hp=values["hp"], hd=values["hd"], **arrays)
        if warn:
            for message in params.assumption_violations():
                warnings.warn(message, TheoryWarning, stacklevel=2)
        return params

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], **overrides: Any) -> PlatoonParams:
        """Build from a mapping such as a parsed YAML file; unknown keys are errors."""
        allowed = {"N", "hp", "hd", *PER_VEHICLE}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise ParameterError(unknown[0], f"unknown parameter; allowed keys are {', '.join(sorted(allowed))}")
        merged = {**data, **{k: v for k, v in overrides.items() if v is not None}}
        if "N" not in merged:
            raise ParameterError("N", "is required")
        return cls.create(**merged)

    @classmethod
    def from_yaml(cls, path: str | Path, **overrides: Any) -> PlatoonParams:
        """Read a YAML file of parameters (keys N, hp, hd, r, a, m, spacing)."""
        return cls.from_file_data(path, read_params_file(path), **overrides)

    @classmethod
    def from_file_data(cls, path: str | Path, data: Mapping[str, Any], **overrides: Any) -> PlatoonParams:
        """The parameters of a params file's mapping (:func:`read_params_file`); a bad one is named with the file, a
        flag's value with the flag."""
        given = {k for k, v in overrides.items() if v is not None}
        try:
            return cls.from_mapping(data, **overrides)
        except ParameterError as error:
            if error.name in given:
                raise  # a flag's value: the flag is named
            raise ParameterError("params", f"{path}: {error}") from error

    def assumption_violations(self) -> list[str]:
        """Where the parameters leave the paper's stable theory (not errors)."""
        problems = []
        if self.hp > 0 and np.any(np.diff(self.r) > 0):
            i = int(np.flatnonzero(np.diff(self.r) > 0)[0]) + 1
            problems.append(f"r: the SPAV/APAV results assume r_i >= r_(i+1), but r_{i} = {self.r[i - 1]} < r_{i + 1} = {self.r[i]}")
        if self.hp >= 1:
            problems.append(f"hp = {self.hp} >= 1 is outside the paper's assumption hd <= hp < 1")
        if self.hd >= 1:
            problems.append(f"hd = {self.hd} >= 1 is outside the stable theory (region D)")
        elif self.hd > self.hp:
            problems.append(f"hd = {self.hd} > hp = {self.hp}: the string may be unstable beyond a critical length (region E)")
        if self.hp < 0 or self.hd < 0:
            problems.append("negative asymmetries are not covered by the paper")
        return problems

    def follower(self, name: str) -> FloatArray:
        """``r_{i+1}`` (or ``a_{i+1}``, ...) for each vehicle, 0 for the last one."""
        return np.append(getattr(self, name)[1:], 0.0)

    def initial_positions(self, leader_position: float = 0.0) -> FloatArray:
        """Positions at equilibrium behind a leader at ``leader_position`` (Delta = 0)."""
        return leader_position - np.cumsum(self.spacing)


def read_params_file(path: str | Path) -> dict[str, Any]:
    """The mapping a ``--params`` YAML file holds (its errors name --params and the file)."""
    return read_mapping(path, "params", "parameter names to values")
