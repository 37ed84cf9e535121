"""The written form of a scenario: ``kind:key=value,...`` (or ``bag:RUN_DIR``), parsed and printed canonically."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from platoon_core.params import ParameterError

#: ``bag:RUN_DIR``: the leader motion or the disturbances recorded in an earlier run.
BAG = "bag"

#: The largest magnitude of a scenario option: far beyond any physical speed, force or time, yet small enough that
#: no profile overflows over the longest run (make fuzz, session 8: constant:speed=1.6e308 gave an infinite
#: position after one second).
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
            parsed = float(value)
        except ValueError as error:
            raise ParameterError(argument, f"{kind}: option {key} must be a number, got {value!r}") from error
        if not math.isfinite(parsed):
            raise ParameterError(argument, f"{kind}: option {key} must be finite, got {value!r}")
        if abs(parsed) > OPTION_LIMIT:
            raise ParameterError(argument, f"{kind}: option {key} must be at most {OPTION_LIMIT:g} in magnitude, got {value!r}")
        options[key] = parsed
    return Spec(kind, options)
