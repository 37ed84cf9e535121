"""Information topologies: whom each vehicle reads, and what the run's wiring derives from it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.common.errors import ParameterError
from platoon_core.model.topologies import TOPOLOGIES, BidirectionalTopology, PredecessorFollowing, Topology, parse_topology
from tests.fuzzing import budget


def test_the_registry_holds_the_classic_topologies() -> None:
    assert set(TOPOLOGIES) == {"pf", "bd", "plf", "bdl", "tpf", "r-pf"}
    assert TOPOLOGIES["pf"] is PredecessorFollowing and TOPOLOGIES["bd"] is BidirectionalTopology


@pytest.mark.parametrize(
    ("topology", "neighbours", "readers"),
    [
        (PredecessorFollowing(), [(0,), (1,), (2,), (3,)], [1, 1, 1, 1, 0]),
        (BidirectionalTopology(), [(0, 2), (1, 3), (2, 4), (3,)], [1, 1, 2, 2, 1]),
        (parse_topology("plf"), [(0,), (1, 0), (2, 0), (3, 0)], [4, 1, 1, 1, 0]),
        (parse_topology("bdl"), [(0, 2), (1, 3, 0), (2, 4, 0), (3, 0)], [4, 1, 2, 2, 1]),
        (parse_topology("tpf"), [(0,), (1, 0), (2, 1), (3, 2)], [2, 2, 2, 1, 0]),
        (parse_topology("r-pf:r=3"), [(0,), (1, 0), (2, 1, 0), (3, 2, 1)], [3, 3, 2, 1, 0]),
        (parse_topology("r-pf:r=1"), [(0,), (1,), (2,), (3,)], [1, 1, 1, 1, 0]),
    ],
)
def test_each_vehicle_reads_its_neighbours_and_each_state_has_their_readers(
    topology: Topology, neighbours: list[tuple[int, ...]], readers: list[int]
) -> None:
    """N = 4: vehicle i's neighbours in the law's order (0: the leader), and how many vehicles read each state."""
    assert [topology.neighbours(i, 4) for i in range(1, 5)] == neighbours
    assert topology.readers(4) == readers


@budget(50)
@given(st.sampled_from(sorted(TOPOLOGIES)), st.integers(1, 60))
def test_the_table_is_the_neighbours_and_the_readers_count_them(kind: str, N: int) -> None:
    topology = parse_topology(kind)
    table = topology.table(N)
    for i in range(1, N + 1):
        assert tuple(table.vehicle[i - 1][table.present[i - 1]]) == topology.neighbours(i, N)
    assert np.bincount(table.vehicle[table.present], minlength=N + 1).tolist() == topology.readers(N)
    topology.check(N)  # every vehicle reaches the leader


@dataclasses.dataclass(frozen=True, kw_only=True)
class FollowersOnly(Topology):
    """A made-up topology in which no vehicle reads towards the leader."""

    kind = "followers-only"

    def neighbours(self, index: int, num_vehicles: int) -> tuple[int, ...]:
        return (index + 1,) if index < num_vehicles else (index - 1,)


def test_a_topology_in_which_a_vehicle_does_not_reach_the_leader_is_refused() -> None:
    with pytest.raises(ParameterError) as refused:
        FollowersOnly().check(3)
    assert refused.value.name == "topology" and "vehicle 1 reaches the leader through none of those it reads" in refused.value.reason


@pytest.mark.parametrize(
    ("text", "said"),
    [
        ("ring", "unknown topology 'ring'; choose one of pf, bd, plf, bdl, tpf, r-pf"),
        ("pf:r=2", "pf: unknown option 'r=2'; options are none"),
        ("r-pf:r=0", "r-pf: r must be a whole number of predecessors >= 1"),
        ("r-pf:r=1.5", "r-pf: r must be a whole number of predecessors >= 1"),
    ],
)
def test_a_bad_topology_is_refused_naming_the_flag(text: str, said: str) -> None:
    with pytest.raises(ParameterError) as refused:
        parse_topology(text)
    assert refused.value.name == "topology" and said in refused.value.reason
