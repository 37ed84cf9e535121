"""The graph's picture is drawn from the contract: every topic once, one publisher each (but /diagnostics), the
readers the topology names, and the committed docs/figures/graph.svg is what the contract draws today."""

from __future__ import annotations

import html
import re
import sys
from collections import Counter

import pytest

from platoon_core.graph.contract import DIAGNOSTICS_TOPIC, run_endpoints, run_topics, state_topic
from platoon_core.graph.picture import graph_dot
from platoon_core.graph.streams import StreamContract
from platoon_core.model.topologies import parse_topology
from tests.helpers import ROOT

sys.path.insert(0, str(ROOT / "docs" / "_tools"))
import graph_picture

EDGE = re.compile(r'^  "(.+)" -> "(.+)";$')
NODE = re.compile(r'^  "([^"]+)" \[')


def parts(dot: str) -> tuple[set[str], set[tuple[str, str]]]:
    lines = dot.splitlines()
    edges = {(m.group(1), m.group(2)) for m in map(EDGE.match, lines) if m}
    return {m.group(1) for m in map(NODE.match, lines) if m}, edges


@pytest.mark.parametrize("spec", ["pf", "bd", "plf", "bdl", "tpf", "r-pf:r=3"])
def test_every_topic_has_one_writer_and_the_readers_its_topology_names(spec: str) -> None:
    N = 5
    topology = parse_topology(spec)
    neighbours = [topology.neighbours(i, N) for i in range(1, N + 1)]
    endpoints = run_endpoints(neighbours)
    names = {topic.name for topic in run_topics(StreamContract(num_vehicles=N))}
    assert {endpoint.topic for endpoint in endpoints} == names
    writers = Counter(endpoint.topic for endpoint in endpoints if endpoint.publishes)
    # a bag records one offered profile per publisher, as rosbag2's recorder does: the contract says how many
    assert {topic.name: topic.publishers for topic in run_topics(StreamContract(num_vehicles=N))} == writers
    assert writers.pop(DIAGNOSTICS_TOPIC) == N and set(writers.values()) == {1}
    readers = Counter(endpoint.topic for endpoint in endpoints if not endpoint.publishes and endpoint.node != "/platoon/supervisor")
    assert [readers[state_topic(j)] for j in range(N + 1)] == topology.readers(N)


def test_the_committed_picture_is_what_the_contract_draws() -> None:
    nodes, edges = parts(graph_picture.picture_dot())
    svg = graph_picture.PICTURE.read_text()
    titles = [html.unescape(title) for title in re.findall(r"<title>([^<]*)</title>", svg)]
    drawn_edges = {tuple(title.split("->")) for title in titles if "->" in title}
    drawn_nodes = {title for title in titles if "->" not in title} - {"platoon"}
    assert (drawn_nodes, drawn_edges) == (nodes, edges), "redraw it: make docs (or python docs/_tools/graph_picture.py)"


def test_the_picture_shows_each_vehicle_reading_its_neighbours() -> None:
    nodes, edges = parts(graph_dot([(0,), (1,)]))
    assert ("/platoon/leader/state", "/platoon/vehicle_1") in edges and ("/platoon/vehicle_1/state", "/platoon/vehicle_2") in edges
    assert ("/platoon/vehicle_2/state", "/platoon/vehicle_1") not in edges
    assert {"/platoon/supervisor", "/platoon/vehicle_1", "/platoon/vehicle_2", "/platoon/poses"} <= nodes
