"""A reference run written as a bag: every length and period of a run gives a whole, finished bag."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.common.run_rules import Status
from platoon_core.graph.contract import DEFAULT_NAMESPACE, poses_topic
from platoon_core.graph.streams import DEFAULT_WINDOW, pose_steps
from platoon_core.run import record
from platoon_core.run.bagread import read_run
from platoon_core.run.config import RunConfig
from platoon_core.run.record import reference_run
from tests.fuzzing import budget
from tests.protocol_platoon import config_of


def config_in(out: Path, name: str, *flags: str) -> RunConfig:
    """The run ``simulate.py FLAGS --out OUT --name NAME`` makes."""
    return config_of(*flags, "--out", str(out), "--name", name, window=DEFAULT_WINDOW)


@budget(25)
@given(
    N=st.integers(1, 500),
    dt=st.floats(0.001, 0.25),
    steps=st.integers(1, 60),
)
def test_every_length_and_period_records_every_state_and_pose(
    tmp_path_factory: pytest.TempPathFactory, N: int, dt: float, steps: int
) -> None:
    """The writer goes through the run in batches of about one chunk of states: batches without a pose step or a
    disturbance segment (many vehicles, short periods) are written as whole as the others."""
    out = tmp_path_factory.mktemp("runs")
    config = config_in(out, "run", "--N", str(N), "--dt", repr(dt), "--duration", repr(steps * dt), "--leader", "step")
    _, bag, status, _ = reference_run(config, out / "run")
    assert status == Status.COMPLETED and bag.closed
    run = read_run(out / "run")
    assert run.status == Status.COMPLETED and run.truncated is None
    assert (run.counts == 1).all(), "one state of every vehicle (and the leader) at every step"
    assert run.message_counts[poses_topic(DEFAULT_NAMESPACE)] == len(pose_steps(config.dt, 0, config.num_steps))


def test_a_many_vehicle_run_at_a_short_period_completes(tmp_path: Path) -> None:
    """The probe's case: N = 40 at dt = 0.002 s has batches of 49 steps, most of them between two poses (0.1 s apart)."""
    config = config_in(tmp_path, "run", "--N", "40", "--dt", "0.002", "--duration", "5")
    trajectory, _, status, _ = reference_run(config, tmp_path / "run")
    run = read_run(tmp_path / "run")
    assert status == run.status == Status.COMPLETED
    assert np.array_equal(run.trajectory().position, trajectory.position)


def test_a_write_that_fails_still_finishes_the_bag_and_says_why(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Whatever stops the writer half-way, the bag is closed (summary, footer, final metadata) with status error."""

    def fail(*_: object) -> None:
        raise OSError(28, "No space left on device")

    config = config_in(tmp_path, "run", "--N", "3", "--duration", "2")
    monkeypatch.setattr(record, "encode_poses", fail)
    with pytest.raises(OSError, match="No space"):
        reference_run(config, tmp_path / "run")
    run = read_run(tmp_path / "run")
    assert run.status == Status.ERROR and run.truncated is None
    assert "No space left on device" in run.metadata["custom_data"]["message"]
    assert math.isclose(float(run.metadata["custom_data"]["num_steps"]), config.num_steps)


def test_a_topic_s_offered_qos_is_listed_once_per_publisher_as_rosbag2_records_it(tmp_path: Path) -> None:
    """/diagnostics has a publisher in each vehicle: its QoS is listed N times in metadata.yaml, the others' once."""
    config = config_of("--N", "4", "--duration", "0.5")
    reference_run(config, tmp_path / "run")
    run = read_run(tmp_path / "run")
    topics = {entry["topic_metadata"]["name"]: entry["topic_metadata"] for entry in run.metadata["topics_with_message_count"]}
    assert len(topics["/diagnostics"]["offered_qos_profiles"]) == 4
    assert all(len(topics[name]["offered_qos_profiles"]) == 1 for name in topics if name != "/diagnostics")
