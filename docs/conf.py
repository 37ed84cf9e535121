"""Sphinx configuration of the documentation site (``make docs``; ``make test`` builds it with -W, so a broken
link or reference fails). Pages are Markdown (MyST); the CLI reference is read from each tool's argparse parser
(sphinx-argparse) and the graph's tables from the contract (``_ext/platoon_reference.py``), so they never drift."""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path[:0] = [str(DOCS / "_ext"), str(ROOT / "scripts")]

project = "platoon"
author = "the platoon developers"
copyright = "2026, the platoon developers"

extensions = ["myst_parser", "sphinxarg.ext", "platoon_reference"]
source_suffix = {".md": "markdown"}
exclude_patterns = ["_build", "_ext", "_tools", "figures/paper-report.md"]
myst_enable_extensions = ["colon_fence", "dollarmath", "deflist"]
myst_heading_anchors = 4
#: Flags stay as typed: smartquotes would print the help's "--out/--name" as "–out/–name", which no shell takes
smartquotes = False
suppress_warnings = ["myst.header"]  # BENCHMARKS.md and RELIABILITY.md, included whole, start at their own level

html_theme = "furo"
html_title = "platoon"
html_static_path: list[str] = []
html_show_sourcelink = False
