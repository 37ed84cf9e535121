"""Every script ends on SIGINT and SIGTERM in every phase a user can stop it in: the matrix of those tests.

A script added to ``scripts/`` without its rows, or a row whose test is gone or sends only one of the two signals,
fails here; the tests themselves run where their fixtures are.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

from tests.helpers import ROOT, SCRIPTS

#: script -> phase -> the test that stops it there ("file::function").
MATRIX = {
    "analyze.py": {"analysing": "tests/scripts/test_signals.py::test_analyze_ends_on_a_signal_while_it_analyses_leaving_no_worker"},
    "bag_info.py": {"reading": "tests/scripts/test_signals.py::test_bag_info_ends_on_a_signal_while_it_reads_a_bag"},
    "replay_bag.py": {
        "playing": "tests/nodes/test_signals.py::test_a_replay_ends_on_a_signal_while_it_plays_or_is_paused",
        "paused": "tests/nodes/test_signals.py::test_a_replay_ends_on_a_signal_while_it_plays_or_is_paused",
    },
    "service.py": {"waiting": "tests/nodes/test_service_tool.py::test_waiting_for_a_service_ends_on_a_signal"},
    "simulate.py": {
        "simulating": "tests/scripts/test_simulate_stop.py::test_stopped_while_simulating_it_leaves_no_run_directory_and_the_name_is_free",
        "writing": "tests/scripts/test_simulate_stop.py::test_stopped_while_writing_it_leaves_a_finished_interrupted_bag",
    },
    "spawn_platoon.py": {
        "starting": "tests/nodes/test_platoon.py::test_sigint_while_the_run_starts_is_an_interruption_not_a_lost_supervisor",
        "running (SIGINT)": "tests/nodes/test_platoon.py::test_sigint_stops_every_process_and_keeps_the_bag",
        "running (SIGTERM)": "tests/nodes/test_signals.py::test_sigterm_stops_a_running_platoon_as_ctrl_c_does",
    },
    "sweep.py": {
        "running": "tests/scripts/test_sweep_stop_and_share.py::test_a_stopped_reference_sweep_keeps_its_finished_runs_and_leaves_no_process"  # noqa: E501
    },
    "theory.py": {"computing": "tests/scripts/test_signals.py::test_theory_ends_on_a_signal_in_the_middle_of_its_computation"},
    "topic.py": {
        "waiting": "tests/nodes/test_topic_tool.py::test_echo_waiting_for_a_publisher_ends_on_a_signal",
        "receiving": "tests/nodes/test_topic_tool.py::test_receiving_from_a_live_topic_ends_on_a_signal",
    },
}

#: How a test names each signal (in any case): the signal module's names, stop_and_wait's, or its own name's.
SPELLINGS = {"SIGINT": ("sigint", "ctrl-c"), "SIGTERM": ("sigterm",)}


@functools.cache
def function_source(test: str) -> str:
    """The source of a test function with its decorators, from its file."""
    path, name = test.split("::")
    text = (ROOT / path).read_text()
    for node in ast.parse(text).body:
        if isinstance(node, ast.FunctionDef) and node.name == name:
            first = min([node.lineno, *(decorator.lineno for decorator in node.decorator_list)])
            return "\n".join(text.splitlines()[first - 1 : node.end_lineno])
    raise AssertionError(f"{test} is not a test of {path}")


def test_every_script_has_its_rows() -> None:
    assert set(MATRIX) == {path.name for path in Path(SCRIPTS).glob("*.py") if not path.name.startswith("_")}


@pytest.mark.parametrize(("script", "phase"), [(script, phase) for script, phases in MATRIX.items() for phase in phases])
def test_each_phase_of_each_script_is_stopped_by_both_signals(script: str, phase: str) -> None:
    """A row's test exists, and the phase's tests send both signals (a phase may have a test for each)."""
    base = phase.split(" (")[0]
    sources = [function_source(test).lower() for row, test in MATRIX[script].items() if row.split(" (")[0] == base]
    sent = {name for name, spellings in SPELLINGS.items() if any(spelling in source for source in sources for spelling in spellings)}
    assert sent == set(SPELLINGS), f"{script} while {phase}: stopped by {sorted(sent) or 'nothing'} only"
