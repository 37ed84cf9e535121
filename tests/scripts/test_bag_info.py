"""bag_info.py describes a bag as `ros2 bag info` does, plus the platoon's config and how the run ended."""

from __future__ import annotations

import json
from pathlib import Path

from platoon_core.bagread import read_run
from tests.helpers import run_script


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
