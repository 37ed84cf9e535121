"""A tool ends on SIGINT and SIGTERM alike while it works: exit 130, "interrupted", no traceback (scripts/_venv.py),
and leaves no worker of its own behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers import ROOT, SCRIPTS, assert_ends_on_signal

pytestmark = pytest.mark.alone  # see pyproject.toml's markers


@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM])
def test_theory_ends_on_a_signal_in_the_middle_of_its_computation(how: signal.Signals) -> None:
    """The exact leader step of 300 vehicles takes minutes: the signal ends it within 2 s."""
    command = [sys.executable, str(SCRIPTS / "theory.py"), "step", "--hp", "0", "--N", "300", "--model", "continuous"]
    assert_ends_on_signal(command, how, lambda _: time.sleep(2))


#: Runs in the directory analysed: about 5 s of analysis, so the signal always comes while it works.
RUNS = 200


@pytest.fixture(scope="module")
def many_runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two hundred recorded runs (copies of the golden bags): seconds of analysis, metrics.json one run after another."""
    runs = tmp_path_factory.mktemp("many")
    golden = sorted(path for path in (ROOT / "tests" / "golden").iterdir() if path.is_dir())
    for k in range(RUNS):
        source = golden[k % len(golden)]
        target = runs / f"run{k:02d}"
        target.mkdir()
        for file in source.iterdir():
            (target / file.name.replace(source.name, target.name)).write_bytes(file.read_bytes())
        metadata = target / "metadata.yaml"
        metadata.write_text(metadata.read_text().replace(f"{source.name}_0.mcap", f"{target.name}_0.mcap"))
    return runs


@pytest.mark.parametrize(("jobs", "how"), [("1", signal.SIGINT), ("2", signal.SIGTERM)])  # in process, and over a pool
def test_analyze_ends_on_a_signal_while_it_analyses_leaving_no_worker(
    many_runs: Path, tmp_path: Path, how: signal.Signals, jobs: str
) -> None:
    command = [sys.executable, str(SCRIPTS / "analyze.py"), str(many_runs), "--out", str(tmp_path), "--jobs", jobs]

    def analysing(process: subprocess.Popen[str]) -> None:
        deadline = time.monotonic() + 60
        while not list(tmp_path.glob("*/metrics.json")) and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.05)
        assert process.poll() is None and list(tmp_path.glob("*/metrics.json")), "analysing, one run done"

    assert_ends_on_signal(command, how, analysing)
    assert len(list(tmp_path.glob("*/metrics.json"))) < RUNS, "stopped before the end"
    time.sleep(0.5)  # a worker the pool was ending
    left = subprocess.run(["pgrep", "-f", f"analyze.py {many_runs}"], capture_output=True, text=True).stdout.split()
    assert left == [], "no worker left behind"


@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM])
def test_bag_info_ends_on_a_signal_while_it_reads_a_bag(tmp_path: Path, how: signal.Signals) -> None:
    """A bag on storage that stops answering (a stalled network mount; here its MCAP file a FIFO that no one
    writes): bag_info.py is blocked reading it when the signal comes."""
    golden = ROOT / "tests" / "golden" / "noise"
    bag = tmp_path / "noise"
    bag.mkdir()
    (bag / "metadata.yaml").write_bytes((golden / "metadata.yaml").read_bytes())
    os.mkfifo(bag / "noise_0.mcap")

    def reading(process: subprocess.Popen[str]) -> None:
        """Until the kernel says it waits in the open of the FIFO."""
        deadline = time.monotonic() + 60
        wchan = Path(f"/proc/{process.pid}/wchan")
        while wchan.read_text() != "wait_for_partner" and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.05)
        assert wchan.read_text() == "wait_for_partner", "bag_info.py never reached the bag's file"

    assert_ends_on_signal([sys.executable, str(SCRIPTS / "bag_info.py"), str(bag)], how, reading)
