"""The README stays a short way in: every link leads to a file that exists, every command it shows is one its tool
accepts, and the pages it points to are the documentation site's (whose strict build, ``make docs-strict``, checks
their own links)."""

from __future__ import annotations

import argparse
import importlib
import re
import shlex
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.helpers import ROOT, SCRIPTS

README = ROOT / "README.md"
LINK = re.compile(r"\]\(([^)#\s]+)(#[^)]*)?\)")
#: Where each tool's parser is built: its script, or the module the script runs.
PARSERS = {
    "spawn_platoon.py": "platoon_nodes.launch",
    "replay_bag.py": "platoon_nodes.replay",
    "topic.py": "platoon_nodes.graph",
    "service.py": "platoon_nodes.service",
    **{f"{name}.py": name for name in ("simulate", "sweep", "analyze", "theory", "bag_info")},
}


def parser_of(tool: str) -> argparse.ArgumentParser:
    if str(SCRIPTS) not in sys.path:
        sys.path.insert(0, str(SCRIPTS))
    build: Callable[[], argparse.ArgumentParser] = importlib.import_module(PARSERS[tool]).build_parser
    return build()


def readme_commands() -> list[list[str]]:
    """Every command line the README shows: indented code lines and code spans that start with a tool's name."""
    text = README.read_text()
    spans = re.findall(r"`([^`]+)`", text) + [line.strip() for line in text.splitlines() if line.startswith("    ")]
    commands = []
    for span in spans:
        words = shlex.split(span.split("  #")[0].replace("python scripts/", ""))
        if len(words) > 1 and words[0] in PARSERS and not any("[" in word or "..." in word for word in words):
            commands.append(words)
    return commands


def test_the_readme_is_short_and_every_link_leads_to_a_file() -> None:
    text = README.read_text()
    assert len(text.splitlines()) <= 220
    targets = [match.group(1) for match in LINK.finditer(text) if not match.group(1).startswith("http")]
    assert len(targets) > 20
    assert [target for target in targets if not (ROOT / target).exists()] == []


def test_every_page_the_readme_links_is_in_the_documentation_site() -> None:
    pages = {target for target, _ in LINK.findall(README.read_text()) if target.startswith("docs/")}
    assert all(target.endswith((".md", ".svg")) for target in pages)
    assert {Path(target).name for target in pages} >= {"cli.md", "paper.md", "validation.md", "extending.md"}


@pytest.mark.parametrize("command", readme_commands(), ids=lambda words: " ".join(words)[:60])
def test_every_command_the_readme_shows_is_accepted_by_its_tool(command: list[str]) -> None:
    parser_of(command[0]).parse_args(command[1:])  # argparse exits 2 on anything it does not accept


def test_the_readme_shows_a_command_of_every_tool() -> None:
    assert {words[0] for words in readme_commands()} == set(PARSERS)
