"""Information topologies: whom each vehicle reads, and what the run's wiring derives from it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.common.errors import ParameterError
from platoon_core.model.laws import parse_law
from platoon_core.model.params import PlatoonParams
from platoon_core.model.topologies import TOPOLOGIES, BidirectionalTopology, PredecessorFollowing, Topology, parse_topology
from platoon_core.run.simulate import simulate_sampled
from platoon_core.scenarios import parse_disturbance, parse_leader
from tests.fuzzing import budget


def test_the_registry_holds_the_classic_topologies() -> None:
    assert set(TOPOLOGIES) == {"pf", "bd", "plf", "bdl", "tpf", "r-pf", "graph"}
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


#: The kinds a spelling alone builds (a graph lists its vehicles).
CLASSIC = sorted(set(TOPOLOGIES) - {"graph"})


@budget(50)
@given(st.sampled_from(CLASSIC), st.integers(1, 60))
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
        ("ring", "unknown topology 'ring'; choose one of pf, bd, plf, bdl, tpf, r-pf, graph"),
        ("graph:", "graph: lists no vehicle"),
        ("graph:1=[0],3=[1]", "must list vehicles 1..N with no gap, got [1, 3]"),
        ("graph:1=[1]", "vehicle 1 must read other vehicles, each once, got [1]"),
        ("graph:1=[0,0]", "vehicle 1 must read other vehicles, each once"),
        ("graph:1=[0],2=[]", "vehicle 2 reads no vehicle"),
        ("graph:1=[0.5]", "a neighbour of vehicle 1 must be a vehicle index"),
        ("graph:0=[1]", "vehicles are numbered from 1 (0 is the leader)"),
        ("graph:1=[0", "unbalanced brackets"),
        ("graph:1", "write each vehicle's neighbours as vehicle=[j,k,...]"),
        ("missing.yaml", "cannot read missing.yaml"),
        ("pf:r=2", "pf: unknown option 'r=2'; options are none"),
        ("r-pf:r=0", "r-pf: r must be a whole number of predecessors >= 1"),
        ("r-pf:r=1.5", "r-pf: r must be a whole number of predecessors >= 1"),
    ],
)
def test_a_bad_topology_is_refused_naming_the_flag(text: str, said: str) -> None:
    with pytest.raises(ParameterError) as refused:
        parse_topology(text)
    assert refused.value.name == "topology" and said in refused.value.reason


@budget(50)
@given(
    st.integers(1, 12).flatmap(
        lambda N: st.tuples(*(st.lists(st.integers(0, N).filter(lambda j, i=i: j != i), max_size=3, unique=True) for i in range(1, N + 1)))
    )
)
def test_a_graph_reads_as_written_records_inline_and_parses_back_equal(extra: tuple[list[int], ...]) -> None:
    """Any graph in which each vehicle reads its predecessor first (and whatever else): its spelling is the graph."""
    N = len(extra)
    rows = [[i - 1, *(j for j in more if j != i - 1)] for i, more in enumerate(extra, start=1)]
    text = "graph:" + ",".join(f"{i}=[{','.join(map(str, row))}]" for i, row in enumerate(rows, start=1))
    graph = parse_topology(text)
    graph.check(N)
    assert [list(graph.neighbours(i, N)) for i in range(1, N + 1)] == rows
    assert str(graph.spec) == text and parse_topology(str(graph.spec)) == graph
    assert graph.readers(N) == np.bincount([j for row in rows for j in row], minlength=N + 1).tolist()


def test_a_yaml_file_of_neighbours_is_the_graph_it_lists(tmp_path: Path) -> None:
    path = tmp_path / "neighbours.yaml"
    path.write_text("# whom each vehicle reads; 0 is the leader\n1: [0]\n2: [1, 0]\n3: [2, 0]\n")
    assert str(parse_topology(str(path)).spec) == "graph:1=[0],2=[1,0],3=[2,0]"
    for text, said in (("1: [0]\n1: [0]\n", "is given twice"), ("[0, 1]\n", "must hold a mapping"), ("1: [zero]\n", "vehicle index")):
        path.write_text(text)
        with pytest.raises(ParameterError) as refused:
            parse_topology(str(path))
        assert refused.value.name == "topology" and said in refused.value.reason


def test_a_graph_of_another_length_than_the_run_or_beyond_it_is_refused() -> None:
    for text, N, said in (("graph:1=[0],2=[1]", 3, "lists 2 vehicles; the run has N = 3"), ("graph:1=[0,2],2=[1,3]", 2, "reads vehicle 3")):
        with pytest.raises(ParameterError) as refused:
            parse_topology(text).check(N)
        assert said in refused.value.reason


@pytest.mark.parametrize("kind", ["bd", "bdl", "plf", "tpf", "r-pf:r=3"])
def test_the_linear_law_over_a_graph_of_a_classic_topology_is_that_topology_s_run(kind: str) -> None:
    """The same neighbours written as a graph run the same platoon, to the last bit."""
    N = 6
    classic = parse_topology(kind)
    graph = parse_topology("graph:" + ",".join(f"{i}=[{','.join(map(str, classic.neighbours(i, N)))}]" for i in range(1, N + 1)))
    params = PlatoonParams.create(N, m=np.linspace(1, 2, N), spacing=np.linspace(1, 3, N))
    leader, law = parse_leader("brake:speed=2,decel=2,time=0.5"), parse_law("linear:kp=0.7,kv=1.5")
    disturbance = parse_disturbance("sine:vehicle=2,amplitude=1,frequency=1", params, 0.05, 100)
    runs = [simulate_sampled(params, leader, disturbance, 0.05, 100, law=law, topology=t) for t in (classic, graph)]
    assert np.array_equal(runs[0].position, runs[1].position) and np.array_equal(runs[0].velocity, runs[1].velocity)
