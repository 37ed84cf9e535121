"""What a replay plays: ros2 bag play's topic selection, start offset and end, from a bag directory or a bare MCAP file."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from platoon_core.bagread import BagError, bag_file
from platoon_core.playback import Selection, load
from platoon_core.record import reference_run
from platoon_core.run import add_run_arguments, config_from_args

STATE = "^/platoon/(leader|vehicle_[0-9]+)/state$"


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bags")
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    reference_run(config_from_args(parser.parse_args(["--N", "3", "--duration", "2", "--out", str(out), "--name", "r"])), out / "r")
    return out / "r"


def played(bag: Path, **options: object) -> set[str]:
    messages, _, _ = load(bag, **options)  # type: ignore[arg-type]
    return {m.topic for m in messages}


def test_topics_and_regex_choose_and_the_excludes_take_out(bag: Path) -> None:
    every = played(bag)
    assert {"/clock", "/platoon/config", "/platoon/poses", "/platoon/vehicle_2/state"} <= every
    assert played(bag, selection=Selection(topics=("/clock", "/platoon/config"))) == {"/clock", "/platoon/config"}
    states = {"/platoon/leader/state", *(f"/platoon/vehicle_{i}/state" for i in (1, 2, 3))}
    assert played(bag, selection=Selection(regex=STATE)) == states
    assert played(bag, selection=Selection(topics=("/clock",), regex=STATE)) == states | {"/clock"}, "either chooses"
    assert played(bag, selection=Selection(regex=STATE, exclude_topics=("/platoon/leader/state",))) == states - {"/platoon/leader/state"}
    assert played(bag, selection=Selection(exclude_regex="state|disturbance")) == every - states - {
        f"/platoon/vehicle_{i}/disturbance" for i in (1, 2, 3)
    }
    with pytest.raises(BagError, match="no message to replay"):
        load(bag, Selection(topics=("/nothing",)))


def test_start_offset_duration_and_until_cut_the_bag_time(bag: Path) -> None:
    """The bag is on the simulation clock from 0: these windows are in simulated seconds."""
    times = [m.log_time for m in load(bag, Selection(regex=STATE), start_offset=0.5, duration=1.0)[0]]
    assert min(times) == 500_000_000 and max(times) == 1_500_000_000
    times = [m.log_time for m in load(bag, Selection(regex=STATE), until_ns=250_000_000)[0]]
    assert min(times) == 0 and max(times) == 250_000_000
    with pytest.raises(BagError, match="nothing to replay"):
        load(bag, start_offset=0.5, until_ns=100_000_000)


def test_a_bare_mcap_file_plays_as_its_bag_with_the_channels_qos(bag: Path) -> None:
    whole, topics, _ = load(bag)
    bare, bare_topics, truncated = load(bag_file(bag))
    assert truncated is None and [(m.topic, m.log_time, m.data) for m in bare] == [(m.topic, m.log_time, m.data) for m in whole]
    assert {name: info.qos for name, info in bare_topics.items()} == {name: info.qos for name, info in topics.items()}
    assert bare_topics["/platoon/vehicle_1/state"].qos["durability"] == "transient_local"


def test_the_command_line_is_ros2_bag_play_s() -> None:
    from platoon_nodes.replay import build_parser

    selection = ["--topics", "/a", "/b", "-e", "x", "-x", "y", "--exclude-topics", "/c", "-m", "/a:=/z", "/b:=/y"]
    timing = ["--clock", "-d", "1", "-p", "--playback-duration", "3", "--playback-until-nsec", "5", "--disable-keyboard-controls"]
    args = build_parser().parse_args(["runs/x", "-r", "2", "-l", *selection, *timing])
    assert (args.bag_path, args.rate, args.loop, args.topics) == ("runs/x", 2.0, True, ["/a", "/b"])
    assert (args.regex, args.exclude_regex) == ("x", "y")
    assert (args.exclude_topics, args.remap, args.clock, args.delay, args.start_paused) == (["/c"], ["/a:=/z", "/b:=/y"], 40.0, 1.0, True)
    assert (args.playback_duration, args.playback_until_nsec, args.disable_keyboard_controls) == (3.0, 5, True)
    defaults = build_parser().parse_args(["runs/x"])
    assert (defaults.clock, defaults.delay, defaults.playback_duration, defaults.playback_until_sec) == (0.0, 0.0, -1.0, -1.0)
