"""bench/run_all.py reports a run that fails, hangs or is killed in its row and goes on; it never takes the benchmark down."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers import ROOT, alive

sys.path.insert(0, str(ROOT / "bench"))
import run_all

pytestmark = pytest.mark.alone  # see pyproject.toml's markers


def python(code: str) -> list[str]:
    return [sys.executable, "-c", code]


def test_a_completed_run_gives_its_output() -> None:
    assert run_all.run_command(python("print('steps: 3')"), timeout=60) == ("steps: 3\n", "")


@pytest.mark.parametrize(
    ("code", "said"),
    [
        ("import sys; print('boom', file=sys.stderr); sys.exit(3)", "exited 3; stderr: boom"),
        ("import os, signal; os.kill(os.getpid(), signal.SIGALRM)", "was ended by signal 14"),  # the teardown alarm
    ],
)
def test_a_failed_or_ended_run_is_a_bench_error_naming_how(code: str, said: str) -> None:
    with pytest.raises(run_all.BenchError, match=said):
        run_all.run_command(python(code), timeout=60)


def assert_gone(pids: Path) -> None:
    """The processes named in ``pids`` end within 10 s: the grandchild, killed with its session, is reaped by init
    in its own time, which on a loaded machine is not at once."""
    deadline = time.monotonic() + 10
    while any(alive(int(pid)) for pid in pids.read_text().split()) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(int(pid)) for pid in pids.read_text().split()), "the run and its child are gone"


def test_a_run_that_hangs_is_killed_with_every_process_it_started(tmp_path: Path) -> None:
    pids = tmp_path / "pids"
    hang = (
        "import os, subprocess, sys, time\n"
        "child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])\n"
        f"open({str(pids)!r}, 'w').write(f'{{os.getpid()}} {{child.pid}}')\n"
        "time.sleep(600)"
    )
    start = time.monotonic()
    with pytest.raises(run_all.BenchError, match="ran past 3 s and was killed"):
        run_all.run_command(python(hang), timeout=3)
    assert time.monotonic() - start < 30
    assert_gone(pids)


def test_a_benchmark_stopped_by_ctrl_c_ends_the_run_it_was_timing_with_every_process_it_started(tmp_path: Path) -> None:
    """Ctrl-C (KeyboardInterrupt) while a command runs: the command's whole session ends, then the interrupt goes on."""
    pids = tmp_path / "pids"
    started = (
        "import os, subprocess, sys, time\n"
        "child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])\n"
        f"open({str(pids)!r}, 'w').write(f'{{os.getpid()}} {{child.pid}}')\n"
        "time.sleep(600)"
    )

    def interrupt_once_started(_pid: int) -> None:
        if pids.exists() and len(pids.read_text().split()) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_all.run_command(python(started), timeout=60, sample=interrupt_once_started, every=0.05)
    assert_gone(pids)


def test_a_failure_is_recorded_and_its_row_says_so(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(run_all, "FAILURES", [])
    fail = python("import sys; print('no discovery', file=sys.stderr); sys.exit(1)")
    assert run_all.attempt("bare N=30 over 30", run_all.run_command, fail, 60) is None
    assert run_all.attempt("platoon N=30 over 30", lambda: 42.0) == 42.0
    assert run_all.FAILURES == ["bare N=30 over 30: -c exited 1; stderr: no discovery"]
    assert run_all.median_or_failed([None, 3.0, 5.0]) == (4.0, "4 (1 failed)")
    assert run_all.median_or_failed([None, None])[1] == "failed"


def test_the_bare_baseline_prints_its_rate_and_ends_every_relay() -> None:
    """The rate is out before any teardown (30 relays once took longer than the driver's teardown alarm)."""
    marker = "--steps 137"  # this run's relays, and no other process, have it on their command line
    command = [sys.executable, str(ROOT / "bench" / "bare_rclpy.py"), "--N", "4", "--processes", "2", *marker.split()]
    stdout, _ = run_all.run_command(command, timeout=120)
    result = json.loads(stdout.strip().splitlines()[-1])
    assert (result["N"], result["processes"]) == (4, 2) and result["steps_per_s"] > 0
    left = subprocess.run(["pgrep", "-f", f"bare_rclpy.py .*{marker}"], capture_output=True, text=True).stdout.split()
    assert not left, f"relays left running: {left}"


def test_the_hot_path_benchmark_times_more_work_than_its_floor() -> None:
    stdout, _ = run_all.run_command([sys.executable, str(ROOT / "bench" / "hot_path.py"), "--steps", "400"], timeout=120)
    times = json.loads(stdout)
    assert set(times) == {"vehicle_us", "supervisor_us", "floor_us"}
    assert all(math.isfinite(us) and us > 0 for us in times.values())
    assert times["vehicle_us"] > times["floor_us"], "a vehicle-step decodes and encodes what the floor does, and more"


def test_the_sleep_loop_baseline_counts_every_period_of_every_schedule() -> None:
    """Missed periods are counted in, so the total is the schedules' length whatever the machine's load."""
    periods, missed, longest = run_all.sleep_loop_misses(50.0, 1.0, timers=5)
    assert 5 * 40 <= periods <= 5 * 50
    assert 0 <= missed < periods
    assert longest >= 20.0 * 0.9, "the longest interval is at least about a period"


def test_a_failed_run_is_reported_with_the_end_of_its_stdout_too() -> None:
    """spawn_platoon.py says how a run ended on stdout ("run: vehicle_lost: ..."), and --quiet leaves stderr empty."""
    code = "import sys; print('steps: 3'); print('run: vehicle_lost: vehicle 57 is not alive'); sys.exit(4)"
    with pytest.raises(run_all.BenchError, match=r"exited 4; stderr: \(empty\); stdout: steps: 3 \| run: vehicle_lost: vehicle 57"):
        run_all.run_command(python(code), timeout=60)
