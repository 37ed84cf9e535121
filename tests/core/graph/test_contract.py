"""The graph contract: every topic of a run once, its vehicle found from its name, its QoS as rosbag2 records it,
and a namespace short enough for every name of the run."""

from __future__ import annotations

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos

from platoon_core.common.errors import ParameterError
from platoon_core.graph.contract import (
    MAX_NAME_LENGTH,
    NODE_SERVICES,
    SUPERVISOR_NODE,
    check_namespace_length,
    longest_name,
    run_topics,
    state_topic,
    vehicle_node,
    vehicle_of_topic,
)
from platoon_core.graph.qos import Qos
from platoon_core.graph.streams import StreamContract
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


@pytest.mark.parametrize("services", [False, True])
@pytest.mark.parametrize("N", [1, 9, 10, 99, 100, 1000])
def test_the_longest_name_of_a_run_is_the_longest_of_its_topics_and_its_full_nodes_services(N: int, services: bool) -> None:
    namespace = "/ns"
    names = [topic.name for topic in run_topics(StreamContract(N), namespace) if topic.name.startswith(namespace + "/")]
    if services:
        nodes = [SUPERVISOR_NODE, *(vehicle_node(i) for i in range(1, N + 1))]
        names += [f"{namespace}/{node}/{service}" for node in nodes for service in NODE_SERVICES]
    assert len(longest_name(N, services, namespace)) == max(map(len, names))


@pytest.mark.parametrize(
    ("N", "services", "limit"), [(2, False, 225), (10, False, 224), (1000, False, 222), (2, True, 210), (1000, True, 208)]
)
def test_a_namespace_is_refused_one_character_beyond_what_rmw_takes_for_the_run_s_longest_name(N: int, services: bool, limit: int) -> None:
    at_limit = "/" + "a" * (limit - 1)
    assert check_namespace_length(at_limit, N, services) == at_limit
    assert len(at_limit + longest_name(N, services)) == MAX_NAME_LENGTH
    with pytest.raises(ParameterError, match=f"at most {limit} characters") as refused:
        check_namespace_length(at_limit + "a", N, services)
    assert refused.value.name == "namespace" and str(MAX_NAME_LENGTH) in refused.value.reason
