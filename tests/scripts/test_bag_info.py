"""bag_info.py describes a bag as `ros2 bag info` does, plus the platoon's config and how the run ended."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from platoon_core.bagfile import STILL_RECORDING
from platoon_core.bagread import read_run
from tests.core.test_bagfile import record, write_bag_and_die
from tests.helpers import SCRIPTS, run_script

sys.path.insert(0, str(SCRIPTS))
import bag_info


def test_bag_info_counts_every_topic_and_shows_the_run(tmp_path: Path) -> None:
    flags = ["--N", "3", "--hp", "0.5", "--disturbance", "pulse:vehicle=2", "--duration", "2", "--out", str(tmp_path), "--name", "r"]
    assert run_script("simulate.py", *flags).returncode == 0
    text = run_script("bag_info.py", str(tmp_path / "r"))
    assert text.returncode == 0, text.stderr
    info = json.loads(run_script("bag_info.py", str(tmp_path / "r"), "--json").stdout)
    run = read_run(tmp_path / "r")
    assert {t["name"]: t["count"] for t in info["topics"]} == run.message_counts
    assert info["message_count"] == run.metadata["message_count"]
    assert info["status"] == "completed" and info["truncated"] is None
    assert info["config"]["num_vehicles"] == 3 and info["config"]["hp"] == 0.5
    state = next(t for t in info["topics"] if t["name"] == "/platoon/vehicle_1/state")
    assert state["type"] == "platoon_msgs/msg/VehicleState" and state["qos"].startswith("reliable, transient_local, keep_last(")
    for line in ("Storage id:        mcap", "Messages:          ", "Topic: /platoon/vehicle_2/state", "Run ended:         completed"):
        assert line in text.stdout
    assert "N = 3, hp = 0.5, hd = 0, mode lockstep" in text.stdout


def test_a_bag_being_recorded_is_said_to_be_and_one_whose_recorder_died_is_said_to_be_cut_short(tmp_path: Path) -> None:
    live = record(tmp_path / "live")
    try:
        info = bag_info.describe(tmp_path / "live")
        assert info["status"] == "recording" and info["being_recorded"] is True
        text = bag_info.render(info)
        assert "still being recorded" in text and "killed or crashed" not in text
        assert f"Partial:           {STILL_RECORDING}" in text
    finally:
        live.close()
    write_bag_and_die(tmp_path / "dead")
    dead = run_script("bag_info.py", str(tmp_path / "dead"))
    assert dead.returncode == 3, dead.stderr
    assert "killed or crashed" in dead.stdout and "still being recorded" not in dead.stdout
