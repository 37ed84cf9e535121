"""The written form of a scenario: ``kind:key=value,...`` (or ``bag:RUN_DIR``), parsed and printed canonically.

An option a kind takes per vehicle may also be a list, one value a vehicle from the front: ``lag:tau=[0.4,0.5,0.6]``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Self, TypeVar

from platoon_core.common.errors import ParameterError

#: ``bag:RUN_DIR``: the leader motion or the disturbances recorded in an earlier run.
BAG = "bag"

#: The largest magnitude of a scenario option: far beyond any physical speed, force or time, yet small enough that
#: no profile overflows over the longest run (constant:speed=1.6e308 gives an infinite position after one second).
OPTION_LIMIT = 1e12


@dataclass(frozen=True)
class Spec:
    """A parsed scenario: its kind and its options (floats, or tuples of them per vehicle), or the recorded run it
    comes from."""

    kind: str
    options: dict[str, Any] = field(default_factory=dict)
    source: str = ""  # kind "bag": the recorded run the inputs come from

    def __str__(self) -> str:
        if self.kind == BAG:
            return f"{BAG}:{self.source}"
        if not self.options:
            return self.kind
        return f"{self.kind}:" + ",".join(f"{k}={written_value(v)}" for k, v in self.options.items())


def number(value: float) -> str:
    """A value as a scenario prints it: an integer without a decimal point."""
    return str(int(value)) if float(value).is_integer() and abs(value) < 1e15 else repr(float(value))


def written_value(value: float | tuple[float, ...]) -> str:
    """An option's value as a spec prints it: a number, or a per-vehicle list in brackets."""
    return f"[{','.join(map(number, value))}]" if isinstance(value, tuple) else number(value)


def split_items(argument: str, rest: str) -> list[str]:
    """The ``key=value`` items of a spec: split at the commas outside brackets."""
    items, depth, start = [], 0, 0
    for at, char in enumerate(rest):
        depth += (char == "[") - (char == "]")
        if depth < 0 or depth > 1:
            raise ParameterError(argument, f"unbalanced brackets in {rest!r}")
        if char == "," and depth == 0:
            items.append(rest[start:at])
            start = at + 1
    if depth:
        raise ParameterError(argument, f"unbalanced brackets in {rest!r}")
    return [item.strip() for item in [*items, rest[start:]] if item.strip()]


def parse_spec(
    argument: str,
    text: str,
    kinds: Mapping[str, Mapping[str, float]],
    what: str = "scenario",
    lists: Mapping[str, frozenset[str]] | None = None,
) -> Spec:
    """Parse ``kind:key=value,...`` against the allowed kinds and their defaults; ``bag:RUN_DIR`` too where ``what``
    is a scenario (a law or a vehicle model is never recorded input). ``lists``: per kind, the options that may be
    a per-vehicle list ``[v1,v2,...]``."""
    kind, _, rest = text.strip().partition(":")
    if kind == BAG and what == "scenario":
        if not rest:
            raise ParameterError(argument, "bag: give the recorded run's directory, as bag:RUN_DIR")
        return Spec(BAG, {}, str(Path(rest).expanduser().resolve()))
    if kind not in kinds:
        raise ParameterError(argument, f"unknown {what} {kind!r}; choose one of {', '.join(kinds)}")
    options: dict[str, Any] = dict(kinds[kind])
    per_vehicle = (lists or {}).get(kind, frozenset())
    for item in split_items(argument, rest):
        key, sep, value = (part.strip() for part in item.partition("="))
        if not sep or key not in options:
            allowed = ", ".join(options) or "none"
            raise ParameterError(argument, f"{kind}: unknown option {item!r}; options are {allowed}")
        if value.startswith("["):
            if key not in per_vehicle:
                raise ParameterError(argument, f"{kind}: option {key} takes one number, not a list ({value})")
            values = [part.strip() for part in value.removeprefix("[").removesuffix("]").split(",")]
            if not value.endswith("]") or not all(values):
                raise ParameterError(argument, f"{kind}: option {key} must be a list of numbers such as [0.4,0.5], got {value!r}")
            options[key] = tuple(_number(argument, kind, key, part) for part in values)
            continue
        options[key] = _number(argument, kind, key, value)
    return Spec(kind, options)


def _number(argument: str, kind: str, key: str, value: str) -> float:
    """One option value, checked: finite and within :data:`OPTION_LIMIT`."""
    try:
        parsed = float(value)
    except ValueError as error:
        raise ParameterError(argument, f"{kind}: option {key} must be a number, got {value!r}") from error
    if not math.isfinite(parsed):
        raise ParameterError(argument, f"{kind}: option {key} must be finite, got {value!r}")
    if abs(parsed) > OPTION_LIMIT:
        raise ParameterError(argument, f"{kind}: option {key} must be at most {OPTION_LIMIT:g} in magnitude, got {value!r}")
    return parsed


class Written:
    """A kind whose options are its dataclass fields, written ``kind:key=value,...``: leaders, laws, vehicle models.

    A field named after a Python keyword (``lambda_``) is written without its underscore (``lambda``), and one in
    :attr:`spelled` as it says (``ahead_of`` as ``ahead-of``).
    """

    kind: ClassVar[str]
    #: The options that may be a per-vehicle list (their field holds a float or a tuple of N).
    per_vehicle: ClassVar[frozenset[str]] = frozenset()
    #: Fields whose written name is not the field's own: field name -> written name.
    spelled: ClassVar[Mapping[str, str]] = {}

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """The kind's options and their defaults, in the order the canonical spelling lists them."""
        return {cls._written(f.name): f.default for f in dataclasses.fields(cls)}  # type: ignore[arg-type]

    @classmethod
    def from_spec(cls, spec: Spec) -> Self:
        names = {cls._written(f.name): f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        return cls(**{names[name]: value for name, value in spec.options.items()})

    @property
    def spec(self) -> Spec:
        """What a run records (``str(spec)``), and parses back to an equal object."""
        return Spec(self.kind, {self._written(f.name): getattr(self, f.name) for f in dataclasses.fields(self)})  # type: ignore[arg-type]

    @classmethod
    def _written(cls, field_name: str) -> str:
        return cls.spelled.get(field_name, field_name.removesuffix("_"))


W = TypeVar("W", bound=Written)


def parse_written(argument: str, text: str, registry: Mapping[str, type[W]], what: str) -> W:
    """Check a flag's ``kind:key=value,...`` against a registry of kinds (laws, vehicle models, topologies) and build
    the kind's object; a :class:`ParameterError` names ``argument``."""
    kinds = {kind: cls.defaults() for kind, cls in registry.items()}
    spec = parse_spec(argument, text, kinds, what=what, lists={kind: cls.per_vehicle for kind, cls in registry.items()})
    return registry[spec.kind].from_spec(spec)
