"""bag_info.py describes a bag as `ros2 bag info` does, plus the platoon's config and how the run ended."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import pytest

from platoon_core.bag.file import STILL_RECORDING
from platoon_core.common.run_rules import file_size
from platoon_core.run.bagread import read_run
from tests.core.bag.test_file import record, write_bag_and_die
from tests.helpers import SCRIPTS, run_script, script_here

sys.path.insert(0, str(SCRIPTS))
import bag_info


def test_bag_info_counts_every_topic_and_shows_the_run(tmp_path: Path) -> None:
    flags = ["--N", "3", "--hp", "0.5", "--disturbance", "pulse:vehicle=2", "--duration", "2", "--out", str(tmp_path), "--name", "r"]
    assert script_here("simulate.py", *flags).returncode == 0
    text = run_script("bag_info.py", str(tmp_path / "r"))
    assert text.returncode == 0, text.stderr
    info = json.loads(script_here("bag_info.py", str(tmp_path / "r"), "--json").stdout)
    run = read_run(tmp_path / "r")
    counted = {t["name"]: t["count"] for t in info["topics"]}
    assert {name: n for name, n in counted.items() if n} == run.message_counts
    assert counted["/platoon/rejected"] == 0, "a topic without a message is listed too, as ros2 bag info lists it"
    assert "Topic: /platoon/rejected" in text.stdout and "Count: 0 |" in text.stdout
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


GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "noise"


def test_a_bare_mcap_file_is_described_as_its_bag_from_the_metadata_it_carries() -> None:
    whole, bare = bag_info.describe(GOLDEN), bag_info.describe(GOLDEN / "noise_0.mcap")
    different = {"path", "size_bytes"}
    assert {k: v for k, v in bare.items() if k not in different} == {k: v for k, v in whole.items() if k not in different}
    assert bare["size_bytes"] == (GOLDEN / "noise_0.mcap").stat().st_size < whole["size_bytes"]
    assert bare["status"] == "completed" and bare["ros_distro"] == "kilted"


def test_the_options_of_ros2_bag_info_list_sort_and_size_the_topics() -> None:
    info = bag_info.describe(GOLDEN)
    names = script_here("bag_info.py", str(GOLDEN), "-t").stdout.splitlines()
    assert names == sorted(t["name"] for t in info["topics"])
    verbose = script_here("bag_info.py", str(GOLDEN), "-v", "--sort", "count").stdout
    listed = [line.split("Topic: ")[1].split(" ")[0] for line in verbose.splitlines() if "Topic: " in line]
    assert listed == [t["name"] for t in sorted(info["topics"], key=lambda t: (t["count"], t["name"]))]
    assert verbose.count("Size Contribution: ") == len(info["topics"])
    both = script_here("bag_info.py", str(GOLDEN), "-t", "-v")
    assert "-t is ignored" in both.stderr and "Size Contribution" in both.stdout
    assert script_here("bag_info.py", str(GOLDEN / "missing")).returncode == 2


def test_sizes_and_times_are_printed_as_rosbag2_prints_them(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TZ", "UTC")  # ros2 bag info prints local time
    time.tzset()
    assert [file_size(n) for n in (0, 512, 1023, 1024, 1536, 3 * 2**20, 2**40 * 5)] == [
        "0 B", "512 B", "1023 B", "1.0 KiB", "1.5 KiB", "3.0 MiB", "5.0 TiB",
    ]  # fmt: skip
    assert bag_info._time(5 * 1_000_000_000 + 7).endswith(":05.000000007 (5.000000007)")
    assert bag_info._time(0).startswith("Jan  1 1970 00:00:00"), "the day of the month space-padded, as %e"
    monkeypatch.undo()
    time.tzset()
