"""The names a run makes under its namespace: rmw takes them up to the launcher's limit, and not one character more."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import rclpy
from rclpy.exceptions import InvalidServiceNameException, InvalidTopicNameException

from platoon_core.graph.contract import MAX_NAME_LENGTH, NODE_SERVICES, disturbance_topic, longest_name, vehicle_node
from platoon_msgs.msg import Disturbance
from platoon_nodes.environment import FULL_NODES
from platoon_nodes.lean import lean_node


@pytest.fixture
def ros() -> Iterator[None]:
    rclpy.init()
    try:
        yield
    finally:
        rclpy.shutdown()


def make_vehicle(N: int, namespace: str) -> list[str]:
    """Vehicle N's node as the run makes it (lean or full, as PLATOON_FULL_NODES says) with its disturbance reader; its services."""
    node = lean_node(vehicle_node(N), namespace)
    try:
        node.create_subscription(Disturbance, disturbance_topic(N, namespace), lambda _message: None, 1)
        return [service.srv_name for service in node.services]
    finally:
        node.destroy_node()


@pytest.mark.parametrize("full", [False, True])
def test_rmw_takes_the_longest_name_at_the_namespace_limit_and_refuses_one_more_character(
    ros: None, full: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(FULL_NODES, "1" if full else "0")
    N = 1000
    limit = MAX_NAME_LENGTH - len(longest_name(N, full))
    at_limit = "/" + "a" * (limit - 1)
    services = make_vehicle(N, at_limit)
    assert sorted(name.rpartition("/")[2] for name in services) == (sorted(NODE_SERVICES) if full else [])
    with pytest.raises(InvalidServiceNameException if full else InvalidTopicNameException):
        make_vehicle(N, at_limit + "a")
