"""Draw the run's graph (docs/figures/graph.svg) from the contract with Graphviz's dot: N = 3 vehicles, the default
law over its own topology. ``make docs`` runs it; a test checks that the committed picture is what the contract draws."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from platoon_core.graph.picture import graph_dot
from platoon_core.model.laws import DEFAULT_LAW, parse_law

ROOT = Path(__file__).resolve().parents[2]
PICTURE = ROOT / "docs" / "figures" / "graph.svg"
#: The vehicles the picture shows: enough for a predecessor, a follower and the ends of the string.
VEHICLES = 3


def picture_dot() -> str:
    topology = parse_law(DEFAULT_LAW).default_topology()
    return graph_dot([topology.neighbours(i, VEHICLES) for i in range(1, VEHICLES + 1)])


def main() -> int:
    svg = subprocess.run(["dot", "-Tsvg"], input=picture_dot(), capture_output=True, text=True, check=True).stdout
    if not PICTURE.exists() or PICTURE.read_text() != svg:
        PICTURE.write_text(svg)
        print(f"wrote {PICTURE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
