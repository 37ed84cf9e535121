"""Reference tables made from the code, so the pages never drift from it: the run's topics with their types, QoS
and endpoints (``{platoon-topics}``, from :mod:`platoon_core.graph.contract`) and the run statuses with their exit
codes (``{platoon-statuses}``, from :class:`platoon_core.common.run_rules.Status`)."""

from __future__ import annotations

from typing import Any

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective

from platoon_core.common.run_rules import Status
from platoon_core.graph.contract import run_endpoints, run_topics
from platoon_core.graph.streams import StreamContract
from platoon_core.model.laws import DEFAULT_LAW, parse_law


class MarkdownTable(SphinxDirective):
    """A directive whose output is a Markdown table, parsed where it stands."""

    def rows(self) -> list[list[str]]:
        raise NotImplementedError

    def run(self) -> list[nodes.Node]:
        header, *body = self.rows()
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header), *("| " + " | ".join(row) + " |" for row in body)]
        container = nodes.container()
        self.state.nested_parse(StringList(lines, source="platoon_reference"), self.content_offset, container)
        return list(container.children)


class Topics(MarkdownTable):
    """Every topic of a run of N = 3 under the default law: type, QoS as offered, publishers and readers."""

    def rows(self) -> list[list[str]]:
        N = 3
        topology = parse_law(DEFAULT_LAW).default_topology()
        endpoints = run_endpoints([topology.neighbours(i, N) for i in range(1, N + 1)])
        rows = [["topic", "type", "QoS (reliability, durability, history)", "published by", "read by"]]
        for topic in run_topics(StreamContract(num_vehicles=N)):
            writers = ", ".join(f"`{e.node}`" for e in endpoints if e.topic == topic.name and e.publishes)
            readers = ", ".join(f"`{e.node}`" for e in endpoints if e.topic == topic.name and not e.publishes)
            qos = f"{topic.qos.reliability}, {topic.qos.durability}, {topic.qos.history}({topic.qos.depth})"
            rows.append([f"`{topic.name}`", f"`{topic.msgtype}`", qos, writers, readers])
        return rows


class Statuses(MarkdownTable):
    """How a run can end: ``custom_data.status`` in the bag's metadata, the launcher's exit code, what it means."""

    def rows(self) -> list[list[str]]:
        return [["status", "exit code", "meaning"], *([f"`{status}`", str(status.exit_code), status.meaning] for status in Status)]


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("platoon-topics", Topics)
    app.add_directive("platoon-statuses", Statuses)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
