"""The graph contract: every topic of a run once, its vehicle found from its name, its QoS as rosbag2 records it."""

from __future__ import annotations

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos

from platoon_core.bag import Qos
from platoon_core.contract import StreamContract
from platoon_core.graph_contract import run_topics, state_topic, vehicle_of_topic
from tests.fuzzing import budget


@pytest.mark.parametrize("namespace", ["/platoon", "/fleet/a"])
@pytest.mark.parametrize("N", [1, 2, 30])
def test_every_topic_of_a_run_is_listed_once_and_every_state_topic_names_its_vehicle(N: int, namespace: str) -> None:
    topics = run_topics(StreamContract(N), namespace)
    names = [topic.name for topic in topics]
    assert len(names) == len(set(names)) == 2 * N + 5  # config, /clock, leader, N states and disturbances, /diagnostics, poses
    states = [name for name in names if vehicle_of_topic(name, N) >= 0]
    assert states == [state_topic(i, namespace) for i in range(N + 1)]
    assert [vehicle_of_topic(name, N) for name in states] == list(range(N + 1))


def test_a_state_topic_of_a_vehicle_beyond_the_run_is_no_vehicle_s() -> None:
    assert vehicle_of_topic(state_topic(4), 3) == -1
    assert vehicle_of_topic("/platoon/vehicle_0/state", 3) == -1
    assert vehicle_of_topic("/platoon/vehicle_2/disturbance", 3) == -1


def test_the_stream_topics_carry_the_contract_s_depths() -> None:
    contract = StreamContract(7, window=3)
    depths = {topic.name: topic.qos.depth for topic in run_topics(contract)}
    assert depths["/platoon/vehicle_7/state"] == depths["/platoon/leader/state"] == contract.state_depth
    assert depths["/platoon/vehicle_1/disturbance"] == contract.disturbance_depth
    assert all(topic.qos.durability == "transient_local" for topic in run_topics(contract) if topic.name.endswith(("state", "disturbance")))


@budget(100)
@given(
    reliability=st.sampled_from(["reliable", "best_effort"]),
    durability=st.sampled_from(["volatile", "transient_local"]),
    depth=st.integers(1, 10_000),
)
def test_a_qos_survives_rosbag2_s_profile_form_and_rosbags_reading_it(reliability: str, durability: str, depth: int) -> None:
    qos = Qos(reliability=reliability, durability=durability, depth=depth)
    (profile,) = yaml.safe_load(qos.to_yaml())
    assert Qos.from_profile(profile) == qos
    # rosbags parses what rosbag2 wrote and writes it back the same
    assert dump_qos_v9(parse_qos([profile])) == [profile]
