"""Interoperability with an independent DDS implementation: Cyclone DDS reads what the platoon publishes."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from platoon_core.run.bagread import read_run
from tests.helpers import ROOT, live_platoon, wait_for_steps


def test_a_cyclone_dds_participant_decodes_vehicle_states(tmp_path: Path) -> None:
    flags = ["--N", "2", "--hp", "0.5", "--mode", "realtime", "--dt", "0.05", "--duration", "100000"]
    with live_platoon(tmp_path, *flags):
        # Cyclone joins once the platoon runs: its type information for VehicleState, which Fast DDS's type lookup
        # rejects ("Inconsistent TypeObject"), held up the platoon's own matching at start-up (2 fresh-clone runs)
        wait_for_steps(tmp_path / "live", 50)
        reader = subprocess.run(
            [sys.executable, "-m", "tests.nodes.cyclone_reader", "/platoon/vehicle_1/state", "20", "60"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        time.sleep(0.5)
    assert reader.returncode == 0, reader.stdout + reader.stderr
    samples = [json.loads(line) for line in reader.stdout.splitlines()]
    assert len(samples) >= 20
    run = read_run(tmp_path / "live")
    steps = [s["step"] for s in samples]
    # In order; not necessarily gapless: Cyclone, reading Fast DDS's reliable writer, misses an occasional
    # sample when the vehicle publishes several held steps back to back (ROS-to-ROS delivery loses none;
    # noted in RELIABILITY.md).
    assert steps == sorted(set(steps)), "in order, each once"
    assert len(steps) >= 0.8 * (steps[-1] - steps[0] + 1)
    stamps = [s["header"]["stamp"]["sec"] * 10**9 + s["header"]["stamp"]["nanosec"] for s in samples]
    assert stamps == sorted(stamps) and stamps[0] > 10**18, "realtime: stamped on the wall clock as the steps were computed"
    for s in samples:
        assert s["index"] == 1 and s["run_id"] == run.config.run_id and s["header"]["frame_id"] == "platoon"
        k = s["step"]
        for field in ("position", "velocity", "acceleration", "control_force", "disturbance", "spacing_error", "link_age", "law_in_use"):
            assert s[field] == run.states[field][1, k], f"{field} at step {k}: what Cyclone decoded is what was recorded"
