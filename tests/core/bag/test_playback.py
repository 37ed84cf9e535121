"""What a replay plays: ros2 bag play's topic selection, start offset and end, from a bag directory or a bare MCAP file."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.bag.file import BagContents, BagError, bag_file
from platoon_core.bag.playback import QOS_DURATIONS, QOS_KEYS, QOS_POLICIES, Selection, load, playlist, qos_override
from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.run.record import reference_run
from tests.core.bag.test_mcapscan import Written, message_lists, write, writer_options
from tests.fuzzing import budget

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
    assert played(bag, selection=Selection(exclude_regex=".*(state|disturbance)")) == every - states - {
        f"/platoon/vehicle_{i}/disturbance" for i in (1, 2, 3)
    }
    with pytest.raises(BagError, match="no message to replay"):
        load(bag, Selection(topics=("/nothing",)))


def test_a_regular_expression_matches_a_whole_topic_name_as_rosbag2_s_regex_match() -> None:
    assert Selection(regex="/platoon/.*").keeps("/platoon/vehicle_2/state")
    assert not Selection(regex="/platoon/").keeps("/platoon/vehicle_2/state"), "a part of the name is no match"
    assert not Selection(regex="^/platoon/").keeps("/platoon/vehicle_2/state")
    assert not Selection(regex="state").keeps("/platoon/vehicle_2/state")
    assert Selection(exclude_regex="/clock").keeps("/clock/extra") and not Selection(exclude_regex="/clock").keeps("/clock")


def test_start_offset_duration_and_until_cut_the_bag_time(bag: Path) -> None:
    """The bag is on the simulation clock from 0: these windows are in simulated seconds."""
    times = [m.log_time for m in load(bag, Selection(regex=STATE), start_offset=0.5, duration=1.0)[0]]
    assert min(times) == 500_000_000 and max(times) == 1_500_000_000
    times = [m.log_time for m in load(bag, Selection(regex=STATE), until_ns=250_000_000)[0]]
    assert min(times) == 0 and max(times) == 250_000_000
    with pytest.raises(BagError, match="nothing to replay"):
        load(bag, start_offset=0.5, until_ns=100_000_000)


@pytest.mark.parametrize(("duration", "until_ns", "last"), [(1.0, 250_000_000, 1_000_000_000), (0.25, 1_500_000_000, 1_500_000_000)])
def test_with_a_duration_and_an_until_time_playback_stops_at_the_later_of_the_two(
    bag: Path, duration: float, until_ns: int, last: int
) -> None:
    times = [m.log_time for m in load(bag, Selection(regex=STATE), duration=duration, until_ns=until_ns)[0]]
    assert min(times) == 0 and max(times) == last


def test_a_duration_of_zero_plays_nothing_unless_an_until_time_is_given(bag: Path) -> None:
    with pytest.raises(BagError, match="nothing to replay"):
        load(bag, duration=0.0)
    times = [m.log_time for m in load(bag, Selection(regex=STATE), duration=0.0, until_ns=100_000_000)[0]]
    assert max(times) == 100_000_000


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
    assert build_parser().parse_args(["runs/x", "--read-ahead-queue-size", "5"]).read_ahead_queue_size == 5
    defaults = build_parser().parse_args(["runs/x"])
    assert (defaults.clock, defaults.delay, defaults.playback_duration, defaults.playback_until_sec) == (0.0, 0.0, -1.0, -1.0)
    assert defaults.read_ahead_queue_size == 1000, "rosbag2's default"


@budget(120)
@given(messages=message_lists, options=writer_options, window=st.tuples(st.floats(0, 1), st.floats(0, 1)))
def test_any_file_plays_in_log_time_order_with_ties_in_file_order(
    tmp_path_factory: pytest.TempPathFactory, messages: Written, options: dict, window: tuple[float, float]
) -> None:
    """Chunks may overlap in time and come in any order; the stream is the file's messages sorted as a whole."""
    path = tmp_path_factory.mktemp("any") / "any.mcap"
    write(path, messages, **options)
    if not messages:
        with pytest.raises(BagError, match="no message to replay"):
            playlist(path)
        return
    start, end = min(t for _, t, _ in messages), max(t for _, t, _ in messages)
    offset_ns, length_ns = round(window[0] * (end - start)), round(window[1] * (end - start))
    first = start + round(offset_ns / 1e9 * 1e9)  # --start-offset is in seconds
    if first > end:
        with pytest.raises(BagError, match="nothing to replay"):
            playlist(path, start_offset=offset_ns / 1e9)
        return
    plan = playlist(path, start_offset=offset_ns / 1e9, until_ns=first + length_ns)
    expected = [m for m in sorted(messages, key=lambda m: m[1]) if first <= m[1] <= first + length_ns]
    assert [(m.topic, m.log_time, m.data) for m in plan.messages()] == expected
    assert (plan.bag_start, plan.bag_end) == (start, end)


def test_a_pass_holds_back_only_what_a_later_chunk_may_precede(tmp_path: Path) -> None:
    """Memory is bounded by how far chunks overlap in time, not by the bag's size; a seek starts a new pass."""
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    reference_run(
        config_from_args(parser.parse_args(["--N", "4", "--duration", "600", "--out", str(tmp_path), "--name", "r"])), tmp_path / "r"
    )
    plan = playlist(tmp_path / "r")
    outline = BagContents(plan.mcap).outline()
    assert outline.starts.size > 5, "several chunks, or this says nothing"
    times = [m.log_time for m in plan.messages()]
    assert times == sorted(times) and len(times) > 50_000
    assert plan.held_most < len(times) / 10, "a pass held back a good part of the bag"
    assert next(plan.messages(start=plan.bag_end)).log_time == plan.bag_end


#: What a QoS overrides file may hold as a value, anything YAML gives.
YAML_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats() | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3),
    max_leaves=6,
)


@budget(300)
@given(st.dictionaries(st.sampled_from([*QOS_KEYS, "reliabilty", "depht", "qos"]), YAML_VALUES, max_size=5))
def test_any_qos_override_is_taken_as_ros2bag_takes_it_or_refused_naming_the_topic_and_key(profile: dict[str, object]) -> None:
    try:
        checked = qos_override("/t", profile)
    except ValueError as error:
        assert str(error).startswith("/t: "), error
        return
    assert set(checked) == set(profile) <= set(QOS_KEYS)
    for key, value in checked.items():
        if key in QOS_POLICIES:
            assert value in QOS_POLICIES[key]
        elif key == "depth":
            assert isinstance(value, int) and value >= 0
        elif key in QOS_DURATIONS:
            assert value["sec"] * 10**9 + value["nsec"] >= 0


@pytest.mark.parametrize(
    ("profile", "said"),
    [
        ({"reliabilty": "reliable"}, "/t: unexpected key 'reliabilty' for a QoS profile"),
        ({"depth": -1}, "/t: depth: must be an integer >= 0, got -1"),
        ({"deadline": {"sec": 1}}, "/t: deadline: must give both seconds (sec) and nanoseconds (nsec)"),
        ({"lifespan": {"sec": -1, "nsec": 0}}, "/t: lifespan: may not be a negative duration"),
        ({"durability": "transient"}, "/t: durability: must be one of volatile, transient_local"),
    ],
)
def test_a_qos_override_ros2bag_refuses_is_refused_with_what_is_wrong(profile: dict[str, object], said: str) -> None:
    with pytest.raises(ValueError) as refused:
        qos_override("/t", profile)
    assert str(refused.value).startswith(said)


def test_policy_names_are_taken_in_any_case_and_durations_as_given() -> None:
    profile = {"reliability": "BEST_EFFORT", "deadline": {"sec": 0, "nsec": 5}, "depth": 0}
    assert qos_override("/t", profile) == {"reliability": "best_effort", "deadline": {"sec": 0, "nsec": 5}, "depth": 0}
