"""Information topologies: whose state each vehicle reads, written ``--topology kind[:key=value,...]``.

A topology gives every vehicle i its neighbours, the vehicles whose published states its law reads, in the order
the law reads them (index 0 is the leader, read once even where it is also vehicle 1's predecessor). Everything a
run wires follows from these: the state topics a vehicle subscribes to, how many readers a state topic has (the
recorder and the vehicles that read it), the input a lockstep vehicle waits for, the in-process protocol harness,
and the reference engine's gathers (:meth:`Topology.table`). Each vehicle must reach the leader through the
vehicles it reads (else nothing drives it); the predecessor-type kinds always do.

The stream contract's bounds hold for every topology that does: a vehicle computes step s + 1 from step s of
each vehicle it reads, so along its path of reads it leads the leader by at most N steps, and the leader leads
the slowest vehicle by at most the window (:mod:`platoon_core.graph.streams`).
"""

from __future__ import annotations

import abc
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

import numpy as np
import numpy.typing as npt

from platoon_core.common.errors import ParameterError
from platoon_core.common.yamltext import read_mapping
from platoon_core.model.spec import Spec, Written, parse_written, split_items


class NeighbourTable(NamedTuple):
    """Every vehicle's neighbours as arrays for the reference engine: row i - 1 lists vehicle i's in order.

    ``vehicle`` is padded with 0 (the leader) past a vehicle's last neighbour, where ``present`` is False.
    """

    vehicle: npt.NDArray[np.intp]  # (N, widest), into [leader, vehicle 1, ..., vehicle N]
    present: npt.NDArray[np.bool_]  # (N, widest)


@dataclass(frozen=True, kw_only=True)
class Topology(Written, abc.ABC):
    """Whom each vehicle reads; options as fields, as for laws and vehicle models."""

    kind: ClassVar[str]

    @abc.abstractmethod
    def neighbours(self, index: int, num_vehicles: int) -> tuple[int, ...]:
        """The vehicles vehicle ``index`` (1..N) reads, in the order its law reads them; 0 is the leader."""

    def readers(self, num_vehicles: int) -> list[int]:
        """How many vehicles read each state: entry 0 the leader's, entry i vehicle i's."""
        return list(_reader_counts(self, num_vehicles))

    def table(self, num_vehicles: int) -> NeighbourTable:
        """The neighbours of every vehicle, as arrays."""
        return _table(self, num_vehicles)

    def check(self, num_vehicles: int) -> None:
        """Refuse a topology in which a vehicle does not reach the leader through the vehicles it reads."""
        read_by: list[list[int]] = [[] for _ in range(num_vehicles + 1)]  # j -> the vehicles that read j
        for i in range(1, num_vehicles + 1):
            for j in self.neighbours(i, num_vehicles):
                read_by[j].append(i)
        reached, frontier = {0}, [0]  # a vehicle is reached once one it reads is: a search from the leader
        while frontier:
            found = {i for j in frontier for i in read_by[j]} - reached
            reached |= found
            frontier = list(found)
        if len(reached) <= num_vehicles:
            unreached = min(set(range(1, num_vehicles + 1)) - reached)
            raise ParameterError("topology", f"{self.spec}: vehicle {unreached} reaches the leader through none of those it reads")

    def _refuse(self, message: str) -> None:
        raise ParameterError("topology", f"{self.kind}: {message}")


@functools.cache
def _reader_counts(topology: Topology, num_vehicles: int) -> tuple[int, ...]:
    counts = [0] * (num_vehicles + 1)
    for index in range(1, num_vehicles + 1):
        for neighbour in topology.neighbours(index, num_vehicles):
            counts[neighbour] += 1
    return tuple(counts)


@functools.cache
def _table(topology: Topology, num_vehicles: int) -> NeighbourTable:
    rows = [topology.neighbours(i, num_vehicles) for i in range(1, num_vehicles + 1)]
    widest = max(map(len, rows))
    index = np.zeros((num_vehicles, widest), dtype=np.intp)
    present = np.zeros((num_vehicles, widest), dtype=bool)
    for row, neighbours in enumerate(rows):
        index[row, : len(neighbours)] = neighbours
        present[row, : len(neighbours)] = True
    index.flags.writeable = present.flags.writeable = False  # cached: shared by every caller
    return NeighbourTable(index, present)


@dataclass(frozen=True, kw_only=True)
class PredecessorFollowing(Topology):
    """``pf``: each vehicle reads its predecessor (the leader for vehicle 1)."""

    kind = "pf"

    def neighbours(self, index: int, num_vehicles: int) -> tuple[int, ...]:
        return (index - 1,)


@dataclass(frozen=True, kw_only=True)
class BidirectionalTopology(Topology):
    """``bd``: each vehicle reads its predecessor and its follower (the last vehicle has none)."""

    kind = "bd"

    def neighbours(self, index: int, num_vehicles: int) -> tuple[int, ...]:
        return (index - 1, index + 1) if index < num_vehicles else (index - 1,)


@dataclass(frozen=True, kw_only=True)
class PredecessorLeaderFollowing(Topology):
    """``plf``: each vehicle reads its predecessor and the leader (vehicle 1, whose predecessor the leader is, once)."""

    kind = "plf"

    def neighbours(self, index: int, num_vehicles: int) -> tuple[int, ...]:
        return (0,) if index == 1 else (index - 1, 0)


@dataclass(frozen=True, kw_only=True)
class BidirectionalLeader(Topology):
    """``bdl``: each vehicle reads its predecessor, its follower (but the last) and the leader (once)."""

    kind = "bdl"

    def neighbours(self, index: int, num_vehicles: int) -> tuple[int, ...]:
        around = BidirectionalTopology().neighbours(index, num_vehicles)
        return around if index == 1 else (*around, 0)


@dataclass(frozen=True, kw_only=True)
class TwoPredecessorFollowing(Topology):
    """``tpf``: each vehicle reads its two predecessors (vehicle 1 the leader alone)."""

    kind = "tpf"

    def neighbours(self, index: int, num_vehicles: int) -> tuple[int, ...]:
        return MultiplePredecessorFollowing(r=2).neighbours(index, num_vehicles)


@dataclass(frozen=True, kw_only=True)
class MultiplePredecessorFollowing(Topology):
    """``r-pf:r=R``: each vehicle reads its R nearest predecessors, the nearest first (the leader the furthest)."""

    kind = "r-pf"

    r: float = 2

    def __post_init__(self) -> None:
        if not (self.r >= 1 and float(self.r).is_integer()):
            self._refuse(f"r must be a whole number of predecessors >= 1, got {self.r}")

    def neighbours(self, index: int, num_vehicles: int) -> tuple[int, ...]:
        return tuple(range(index - 1, max(index - 1 - int(self.r), -1), -1))


@dataclass(frozen=True, kw_only=True)
class Graph(Topology):
    """``graph:1=[0],2=[1,0],...``: each vehicle's neighbours listed, as a YAML file gives them (``--topology FILE.yaml``).

    The file maps every vehicle 1..N to the vehicles it reads, in the order its law reads them (0 is the leader)::

        1: [0]
        2: [1, 0]
        3: [2, 1]

    A run records the graph itself, written inline, so that its bag does not depend on the file.
    """

    kind = "graph"

    rows: tuple[tuple[int, ...], ...] = ()  # row i - 1: vehicle i's neighbours

    @property
    def spec(self) -> Spec:
        return Spec(self.kind, {str(i): tuple(map(float, row)) for i, row in enumerate(self.rows, start=1)})

    @classmethod
    def from_mapping(cls, source: str, data: Mapping[Any, Any]) -> Graph:
        """Check a mapping of each vehicle to its neighbours (``source`` names it in errors) and build the graph."""
        if not data:
            raise ParameterError("topology", f"{source}: lists no vehicle; give each vehicle 1..N the vehicles it reads")
        rows: dict[int, tuple[int, ...]] = {}
        for key, value in data.items():
            index = _whole(source, "a vehicle", key)
            if index < 1:
                raise ParameterError("topology", f"{source}: vehicles are numbered from 1 (0 is the leader), got {key!r}")
            values = value if isinstance(value, list | tuple) else [value]
            row = tuple(_whole(source, f"a neighbour of vehicle {index}", item) for item in values)
            if not row:
                raise ParameterError("topology", f"{source}: vehicle {index} reads no vehicle; list at least its predecessor")
            if len(set(row)) < len(row) or index in row:
                raise ParameterError("topology", f"{source}: vehicle {index} must read other vehicles, each once, got {list(row)}")
            rows[index] = row
        if sorted(rows) != list(range(1, len(rows) + 1)):
            raise ParameterError("topology", f"{source}: must list vehicles 1..N with no gap, got {sorted(rows)}")
        return cls(rows=tuple(rows[i] for i in range(1, len(rows) + 1)))

    def neighbours(self, index: int, num_vehicles: int) -> tuple[int, ...]:
        return self.rows[index - 1]

    def check(self, num_vehicles: int) -> None:
        if len(self.rows) != num_vehicles:
            raise ParameterError("topology", f"{self.kind} lists {len(self.rows)} vehicles; the run has N = {num_vehicles}")
        for index, row in enumerate(self.rows, start=1):
            if max(row) > num_vehicles:
                raise ParameterError("topology", f"{self.kind}: vehicle {index} reads vehicle {max(row)}, beyond N = {num_vehicles}")
        super().check(num_vehicles)


def _whole(source: str, what: str, value: Any) -> int:
    """A vehicle index as a file or a spec writes it: a whole number (a YAML int, or a float such as 2.0)."""
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise ParameterError("topology", f"{source}: {what} must be a vehicle index (0 is the leader), got {value!r}")
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not (number.is_integer() and 0 <= number <= MAX_INDEX):
        raise ParameterError("topology", f"{source}: {what} must be a vehicle index in 0..{MAX_INDEX} (0 is the leader), got {value!r}")
    return int(number)


#: The largest vehicle index a graph may name (a run's largest N).
MAX_INDEX = 100_000


#: Every topology, by its kind.
TOPOLOGIES: dict[str, type[Topology]] = {
    t.kind: t
    for t in (
        PredecessorFollowing,
        BidirectionalTopology,
        PredecessorLeaderFollowing,
        BidirectionalLeader,
        TwoPredecessorFollowing,
        MultiplePredecessorFollowing,
        Graph,
    )
}


def parse_topology(text: str) -> Topology:
    """Check a ``--topology`` value such as ``bd``, ``graph:1=[0],2=[1,0]`` or a YAML file of each vehicle's neighbours
    (``*.yaml``, ``*.yml``) and build the topology (a ParameterError names --topology)."""
    stripped = text.strip()
    if stripped.endswith((".yaml", ".yml")):
        return Graph.from_mapping(stripped, read_mapping(Path(stripped).expanduser(), "topology", "each vehicle to the vehicles it reads"))
    kind, _, rest = stripped.partition(":")
    if kind == Graph.kind:
        pairs = [item.partition("=") for item in split_items("topology", rest)]
        if any(not sep for _, sep, _ in pairs):
            raise ParameterError("topology", f"graph: write each vehicle's neighbours as vehicle=[j,k,...], got {rest!r}")
        return Graph.from_mapping("graph", {key.strip(): _listed(value) for key, _, value in pairs})
    return parse_written("topology", text, TOPOLOGIES, what="topology")


def _listed(value: str) -> list[str]:
    """The items of ``[j,k,...]`` (or a single ``j``), unchecked."""
    inner = value.strip()
    if inner.startswith("["):
        if not inner.endswith("]"):
            raise ParameterError("topology", f"graph: a list of neighbours must end with ']', got {value!r}")
        inner = inner[1:-1]
    return [part.strip() for part in inner.split(",") if part.strip()]
