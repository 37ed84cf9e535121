"""Test-run isolation: every pytest run gets its own ROS_DOMAIN_ID and LOCALHOST discovery.

Set in os.environ at import, so every process a test starts inherits it.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

import pytest
from hypothesis import settings

ROOT = Path(__file__).resolve().parents[1]


def _domain_id() -> int:
    """A domain in 1..100 of this test run's own, from the pid, so that concurrent runs do not meet; the workers of
    one ``pytest -n`` run (pytest-xdist) take theirs from their parent's pid, spread over the 100, so that they never
    meet each other."""
    worker, workers = os.environ.get("PYTEST_XDIST_WORKER", ""), os.environ.get("PYTEST_XDIST_WORKER_COUNT", "")
    if worker.startswith("gw") and worker[2:].isdigit() and workers.isdigit():
        return 1 + (os.getppid() + int(worker[2:]) * 100 // int(workers)) % 100
    return 1 + os.getpid() % 100


os.environ["ROS_DOMAIN_ID"] = str(_domain_id())
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
PYTHON = sys.executable

# CI (.ci/run sets CI) checks the same fuzz cases on every run, so that a run fails only when the code changed;
# `make fuzz` (PLATOON_FUZZ_SCALE) and a developer's runs draw new cases each time.
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI") and not os.environ.get("PLATOON_FUZZ_SCALE"):
    settings.load_profile("ci")

#: Suites that start real processes and talk over DDS: marked slow, so that `pytest -m "not slow"` runs the rest.
END_TO_END = ("nodes", "faults", "scripts")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if Path(item.path).relative_to(ROOT / "tests").parts[0] in END_TO_END:
            item.add_marker(pytest.mark.slow)


@pytest.hookimpl(trylast=True)  # after each part's own --durations
def pytest_terminal_summary(terminalreporter: Any) -> None:
    """``make test`` runs the suite in two parts (the tests a loaded machine leaves alone on two workers, then those
    marked ``alone``): each part adds its tests' durations to the file PLATOON_DURATIONS names, and the part run
    with PLATOON_DURATIONS_LAST prints the 15 slowest of both, as one run's ``--durations=15`` would."""
    path = os.environ.get("PLATOON_DURATIONS")
    if not path or os.environ.get("PYTEST_XDIST_WORKER"):  # the controller reports for its workers
        return
    file = Path(path)
    durations: dict[str, float] = json.loads(file.read_text()) if file.exists() else {}
    for reports in terminalreporter.stats.values():
        for report in reports:
            if hasattr(report, "duration") and hasattr(report, "when") and hasattr(report, "nodeid"):
                durations[f"{report.when:<8} {report.nodeid}"] = report.duration
    file.write_text(json.dumps(durations))
    if os.environ.get("PLATOON_DURATIONS_LAST"):
        tests = len({name.split(maxsplit=1)[1] for name in durations})
        terminalreporter.write_sep("=", f"slowest 15 durations of both parts ({tests} tests, {sum(durations.values()):.0f} s of test time)")
        for name, seconds in sorted(durations.items(), key=lambda item: -item[1])[:15]:
            terminalreporter.write_line(f"{seconds:.2f}s {name}")
