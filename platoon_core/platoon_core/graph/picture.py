"""The run's graph as a picture: every node, every topic with its type and QoS, and who reads whom, in Graphviz's
DOT language, made from the contract (:func:`~platoon_core.graph.contract.run_topics` and
:func:`~platoon_core.graph.contract.run_endpoints`), so the README's and the documentation's picture never drift
from what the nodes do."""

from __future__ import annotations

from collections.abc import Sequence

from platoon_core.graph.contract import DEFAULT_NAMESPACE, Endpoint, run_endpoints, run_topics
from platoon_core.graph.qos import Qos
from platoon_core.graph.streams import StreamContract


def _quoted(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _qos(qos: Qos) -> str:
    return f"{qos.reliability}, {qos.durability}, {qos.history}({qos.depth})"


def graph_dot(neighbours: Sequence[Sequence[int]], namespace: str = DEFAULT_NAMESPACE) -> str:
    """DOT text of a run whose vehicle i reads ``neighbours[i - 1]``: nodes as ellipses, topics as boxes, an arrow
    from each publisher to its topic and from each topic to each reader."""
    contract = StreamContract(num_vehicles=len(neighbours))
    topics = run_topics(contract, namespace)
    endpoints: list[Endpoint] = run_endpoints(neighbours, namespace)
    lines = [
        "digraph platoon {",
        "  rankdir=LR;",
        '  graph [fontname="Helvetica", fontsize=11, nodesep=0.15, ranksep=0.9];',
        '  node [fontname="Helvetica", fontsize=10];',
        '  edge [color="#555555", arrowsize=0.6];',
    ]
    for node in dict.fromkeys(endpoint.node for endpoint in endpoints):
        lines.append(f'  {_quoted(node)} [shape=ellipse, style=filled, fillcolor="#dbe9f6"];')
    for topic in topics:
        label = f"{topic.name}\\n{topic.msgtype}\\n{_qos(topic.qos)}"
        lines.append(f'  {_quoted(topic.name)} [shape=box, style="rounded,filled", fillcolor="#f4f4f4", label="{label}"];')
    for endpoint in endpoints:
        edge = (endpoint.node, endpoint.topic) if endpoint.publishes else (endpoint.topic, endpoint.node)
        lines.append(f"  {_quoted(edge[0])} -> {_quoted(edge[1])};")
    return "\n".join([*lines, "}"]) + "\n"
