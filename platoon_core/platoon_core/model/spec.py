"""The written form of a scenario: ``kind:key=value,...`` (or ``bag:RUN_DIR``), parsed and printed canonically."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Self

from platoon_core.common.errors import ParameterError

#: ``bag:RUN_DIR``: the leader motion or the disturbances recorded in an earlier run.
BAG = "bag"

#: The largest magnitude of a scenario option: far beyond any physical speed, force or time, yet small enough that
#: no profile overflows over the longest run (constant:speed=1.6e308 gives an infinite position after one second).
OPTION_LIMIT = 1e12


@dataclass(frozen=True)
class Spec:
    """A parsed scenario: its kind and its options (all floats), or the recorded run it comes from."""

    kind: str
    options: dict[str, float] = field(default_factory=dict)
    source: str = ""  # kind "bag": the recorded run the inputs come from

    def __str__(self) -> str:
        if self.kind == BAG:
            return f"{BAG}:{self.source}"
        if not self.options:
            return self.kind
        return f"{self.kind}:" + ",".join(f"{k}={number(v)}" for k, v in self.options.items())


def number(value: float) -> str:
    """A value as a scenario prints it: an integer without a decimal point."""
    return str(int(value)) if float(value).is_integer() and abs(value) < 1e15 else repr(float(value))


def parse_spec(argument: str, text: str, kinds: Mapping[str, Mapping[str, float]], what: str = "scenario") -> Spec:
    """Parse ``kind:key=value,...`` against the allowed kinds and their defaults; ``bag:RUN_DIR`` too where ``what``
    is a scenario (a law or a vehicle model is never recorded input)."""
    kind, _, rest = text.strip().partition(":")
    if kind == BAG and what == "scenario":
        if not rest:
            raise ParameterError(argument, "bag: give the recorded run's directory, as bag:RUN_DIR")
        return Spec(BAG, {}, str(Path(rest).expanduser().resolve()))
    if kind not in kinds:
        raise ParameterError(argument, f"unknown {what} {kind!r}; choose one of {', '.join(kinds)}")
    options = dict(kinds[kind])
    for item in filter(None, (part.strip() for part in rest.split(","))):
        key, sep, value = item.partition("=")
        if not sep or key not in options:
            allowed = ", ".join(options) or "none"
            raise ParameterError(argument, f"{kind}: unknown option {item!r}; options are {allowed}")
        try:
            parsed = float(value)
        except ValueError as error:
            raise ParameterError(argument, f"{kind}: option {key} must be a number, got {value!r}") from error
        if not math.isfinite(parsed):
            raise ParameterError(argument, f"{kind}: option {key} must be finite, got {value!r}")
        if abs(parsed) > OPTION_LIMIT:
            raise ParameterError(argument, f"{kind}: option {key} must be at most {OPTION_LIMIT:g} in magnitude, got {value!r}")
        options[key] = parsed
    return Spec(kind, options)


class Written:
    """A kind whose options are its dataclass fields, written ``kind:key=value,...``: leaders, laws, vehicle models.

    A field named after a Python keyword (``lambda_``) is written without its underscore (``lambda``).
    """

    kind: ClassVar[str]

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """The kind's options and their defaults, in the order the canonical spelling lists them."""
        return {_written(f.name): f.default for f in dataclasses.fields(cls)}  # type: ignore[arg-type]

    @classmethod
    def from_spec(cls, spec: Spec) -> Self:
        names = {_written(f.name): f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        return cls(**{names[name]: value for name, value in spec.options.items()})

    @property
    def spec(self) -> Spec:
        """What a run records (``str(spec)``), and parses back to an equal object."""
        return Spec(self.kind, {_written(f.name): getattr(self, f.name) for f in dataclasses.fields(self)})  # type: ignore[arg-type]


def _written(field_name: str) -> str:
    return field_name.removesuffix("_")
