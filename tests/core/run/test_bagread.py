"""Reading bags back: the bulk numpy decoder against rosbags' generic one, and what a bag must contain."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.bag.file import BagError, read_states_generic
from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.run.bagread import read_run
from platoon_core.run.config import RunConfig
from platoon_core.run.record import reference_run
from tests.fuzzing import budget


def recorded(tmp_path: Path, *flags: str) -> Path:
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    config = config_from_args(parser.parse_args([*flags, "--out", str(tmp_path), "--name", "run"]))
    reference_run(config, tmp_path / "run")
    return tmp_path / "run"


@pytest.mark.parametrize(
    "links",
    [[], ["--law", "ploeg", "--dynamics", "lag:tau=0.2", "--link", "ge:p=0.3,r=0.2", "--fallback", "acc", "--fallback-after", "0.1"]],
)
def test_the_bulk_decoder_equals_the_rosbags_decoder(tmp_path: Path, links: list[str]) -> None:
    flags = ["--N", "6", "--hp", "0.3", "--r", "1,2,1,2,1,2", "--disturbance", "noise:norm=2", "--duration", "4", *links]
    bag = recorded(tmp_path, *flags)
    run = read_run(bag)
    if links:  # what the links gave each vehicle: old samples, and the fallback law for a while
        assert run.states["link_age"].max() > 0.1 and set(np.unique(run.states["law_in_use"])) == {0, 1}
    states, counts = read_states_generic(bag, run.config.params.N, run.config.num_steps, run.config.run_id)
    assert np.array_equal(counts, run.counts) and (counts == 1).all()
    for field, values in states.items():
        assert np.array_equal(values, run.states[field], equal_nan=True), field
    assert np.isfinite(run.states["disturbance"][1:, 1:]).all() and np.abs(run.states["disturbance"]).max() > 0


def test_a_directory_without_a_bag_is_named_as_such(tmp_path: Path) -> None:
    with pytest.raises(BagError, match=r"metadata\.yaml"):
        read_run(tmp_path)
    (tmp_path / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    with pytest.raises(BagError, match=r"no \.mcap file"):
        read_run(tmp_path)


def test_a_truncated_bag_is_read_up_to_its_last_complete_chunk(tmp_path: Path) -> None:
    bag = recorded(tmp_path, "--N", "10", "--hp", "0.5", "--duration", "200")
    whole = read_run(bag)
    assert whole.truncated is None
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])  # what a writer killed mid-run leaves: no summary, a partial chunk
    cut = read_run(bag)
    assert cut.truncated is not None
    kept = int(cut.counts.sum())
    assert 0 < kept < int(whole.counts.sum())
    # what was read is exactly what was written, and whole steps of it are complete
    complete = np.flatnonzero((cut.counts == 1).all(axis=0))
    assert complete.size > 100
    for field in cut.states:
        assert np.array_equal(cut.states[field][:, complete], whole.states[field][:, complete])


def test_a_file_that_is_not_mcap_or_not_a_platoon_run_is_named_as_such(tmp_path: Path) -> None:
    bag = recorded(tmp_path, "--N", "2", "--duration", "1")
    mcap = next(bag.glob("*.mcap"))
    mcap.write_bytes(b"this is not an mcap file at all" * 10)
    with pytest.raises(BagError, match="not an MCAP file"):
        read_run(bag)


def test_a_bag_without_a_platoon_config_is_foreign(tmp_path: Path) -> None:
    from platoon_core.bag.writer import BagWriter
    from platoon_core.graph.qos import Qos

    writer = BagWriter(tmp_path / "foreign")
    writer.add_topic("/chatter", "std_msgs/msg/String", Qos())
    writer.write("/chatter", 1, b"\\x00\\x01\\x00\\x00\\x03\\x00\\x00\\x00hi\\x00")
    writer.close()
    with pytest.raises(BagError, match="not a platoon run"):
        read_run(tmp_path / "foreign")


def state_bag(directory: Path, config: RunConfig, messages: list[tuple[int, int, int, str, float]]) -> None:
    """A bag of ``config`` whose state topics hold ``messages``: (topic's vehicle, index field, step, run ID, position)."""
    from platoon_core.bag.writer import BagWriter
    from platoon_core.graph.cdr import StateCodec
    from platoon_core.graph.contract import CONFIG_TYPE, STATE_TYPE
    from platoon_core.graph.qos import Qos
    from platoon_core.run.record import serialize_config

    bag = BagWriter(directory)
    bag.add_topic("/platoon/config", CONFIG_TYPE, Qos(durability="transient_local", depth=1))
    topics = ["/platoon/leader/state"] + [f"/platoon/vehicle_{i}/state" for i in range(1, config.params.N + 1)]
    for topic in topics:
        bag.add_topic(topic, STATE_TYPE, Qos())
    bag.write("/platoon/config", 0, serialize_config(config, 0, 0))
    for n, (vehicle, index, step, run_id, position) in enumerate(messages):
        data = StateCodec(run_id).encode(n, index, step, (position, 1.0, 0.0, 0.0, 0.0, 0.0))
        bag.write(topics[vehicle], n, data)
    bag.close()


@budget(60)
@given(
    messages=st.lists(
        st.tuples(
            st.integers(0, 3),  # the topic: leader, vehicles 1..3
            st.integers(0, 5),  # its index field: its own, or another's
            st.one_of(st.integers(0, 12), st.sampled_from([2**63, 2**64 - 1])),  # steps past K, and past int64
            st.sampled_from(["ours", "theirs", "ours-but-longer"]),
            st.one_of(st.floats(-10, 10), st.sampled_from([math.nan, math.inf])),
        ),
        max_size=80,
    )
)
def test_any_states_are_read_as_the_generic_decoder_reads_them(tmp_path_factory: pytest.TempPathFactory, messages: list) -> None:
    """Duplicates (the first counts), other runs' states, other vehicles', steps past the run, non-finite values."""
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    config = config_from_args(parser.parse_args(["--N", "3", "--duration", "0.5", "--dt", "0.05", "--name", "ours"]))
    directory = tmp_path_factory.mktemp("states") / "bag"
    state_bag(directory, config, [(v, i, k, config.run_id if r == "ours" else r, x) for v, i, k, r, x in messages])
    run = read_run(directory)
    states, counts = read_states_generic(directory, config.params.N, config.num_steps, config.run_id)
    assert np.array_equal(run.counts, counts)
    for field, values in states.items():
        assert np.array_equal(values, run.states[field], equal_nan=True), field
