"""The graph contract: every node and topic of a run, with its type and QoS, as plain data.

The nodes make rclpy profiles of these (:mod:`platoon_nodes.topics`), the recorder and the reference bag
writer advertise the same list (:func:`run_topics`), and the readers find a topic's vehicle with
:func:`vehicle_of_topic`; so a bag recorded on the network and one written by the reference engine describe
the same graph.

QoS, per topic:

* vehicle and leader states, disturbances: reliable, transient_local, keep_last(depth). Lockstep must lose
  nothing; transient_local lets a node that matches late still receive the first steps, and the depths of
  :class:`platoon_core.graph.streams.StreamContract` are larger than anything flow control lets a writer run ahead
  of its slowest reader, so keep_last never drops an unread sample.
* config: reliable, transient_local, depth 1: published once, latched for late joiners and ``ros2 topic echo``.
* /clock: reliable, volatile, depth 10: compatible with the best-effort subscription of use_sim_time nodes.
* poses (geometry_msgs/PoseArray, for viewers): reliable, volatile, depth 1 at a display rate; a viewer wants
  the newest picture, not a backlog.
* /diagnostics: reliable, volatile, depth 10: what diagnostic_updater and its aggregators use.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import NamedTuple

from platoon_core.common.errors import ParameterError
from platoon_core.graph.qos import Qos
from platoon_core.graph.streams import StreamContract

#: The message types of the run's topics.
STATE_TYPE = "platoon_msgs/msg/VehicleState"
DISTURBANCE_TYPE = "platoon_msgs/msg/Disturbance"
CONFIG_TYPE = "platoon_msgs/msg/PlatoonConfig"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
POSES_TYPE = "geometry_msgs/msg/PoseArray"
#: The bag's quarantine: what the recorder refused on the run's topics (a topic of the bag, not of the graph).
REJECTED_TYPE = "platoon_msgs/msg/RejectedMessage"
DIAGNOSTICS_TOPIC = "/diagnostics"
#: keep_last depth of /diagnostics: what diagnostic_updater and its aggregators use.
DIAGNOSTICS_DEPTH = 10
DEFAULT_NAMESPACE = "/platoon"
CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"

CONFIG_QOS = Qos(reliability="reliable", durability="transient_local", depth=1)
CLOCK_QOS = Qos(reliability="reliable", durability="volatile", depth=10)
POSES_QOS = Qos(reliability="reliable", durability="volatile", depth=1)
DIAGNOSTICS_QOS = Qos(reliability="reliable", durability="volatile", depth=DIAGNOSTICS_DEPTH)
#: The quarantine is on no graph while the run runs; a player of the bag offers it with this profile.
REJECTED_QOS = Qos(reliability="reliable", durability="volatile", depth=1000)

_VEHICLE_STATE = re.compile(r"/vehicle_(\d+)/state$")


def stream_qos(depth: int) -> Qos:
    """The states and disturbances: reliable and transient_local, keep_last(``depth``)."""
    return Qos(reliability="reliable", durability="transient_local", depth=depth)


#: The longest topic or service name rmw takes (RMW_TOPIC_MAX_NAME_LENGTH): 255, less 8 kept for what a DDS topic
#: name adds to it ("rt/", "rq/" and "Request"). A longer name stops the node that makes it.
MAX_NAME_LENGTH = 247
#: The services rclpy gives a full node (``--full-nodes``) under its own name: its parameters and its type description.
NODE_SERVICES = (
    "describe_parameters",
    "get_parameter_types",
    "get_parameters",
    "get_type_description",
    "list_parameters",
    "set_parameters",
    "set_parameters_atomically",
)
SUPERVISOR_NODE = "supervisor"


def vehicle_node(index: int) -> str:
    """The name of vehicle ``index``'s node."""
    return f"vehicle_{index}"


def state_topic(index: int, namespace: str = DEFAULT_NAMESPACE) -> str:
    """State topic of vehicle ``index``; index 0 is the virtual leader."""
    return f"{namespace}/leader/state" if index == 0 else f"{namespace}/{vehicle_node(index)}/state"


def disturbance_topic(index: int, namespace: str = DEFAULT_NAMESPACE) -> str:
    return f"{namespace}/{vehicle_node(index)}/disturbance"


def config_topic(namespace: str = DEFAULT_NAMESPACE) -> str:
    return f"{namespace}/config"


def poses_topic(namespace: str = DEFAULT_NAMESPACE) -> str:
    return f"{namespace}/poses"


def rejected_topic(namespace: str = DEFAULT_NAMESPACE) -> str:
    """The bag's quarantine topic."""
    return f"{namespace}/rejected"


def vehicle_of_topic(topic: str, N: int) -> int:
    """The vehicle a state topic belongs to (0 = leader), or -1 (not a state topic of a run of N)."""
    if topic.endswith("/leader/state"):
        return 0
    match = _VEHICLE_STATE.search(topic)
    return int(match.group(1)) if match and 1 <= int(match.group(1)) <= N else -1


class Topic(NamedTuple):
    """A topic of the graph: its name, its message type, the QoS it is offered with, and by how many publishers
    (what a bag records: one offered profile per publisher)."""

    name: str
    msgtype: str
    qos: Qos
    publishers: int = 1


def run_topics(contract: StreamContract, namespace: str = DEFAULT_NAMESPACE) -> list[Topic]:
    """Every topic of a run, in the order a bag lists them: config, clock, leader, each vehicle's, diagnostics, poses."""
    states, disturbances = stream_qos(contract.state_depth), stream_qos(contract.disturbance_depth)
    topics = [
        Topic(config_topic(namespace), CONFIG_TYPE, CONFIG_QOS),
        Topic(CLOCK_TOPIC, CLOCK_TYPE, CLOCK_QOS),
        Topic(state_topic(0, namespace), STATE_TYPE, states),
    ]
    for i in range(1, contract.num_vehicles + 1):
        topics += [
            Topic(state_topic(i, namespace), STATE_TYPE, states),
            Topic(disturbance_topic(i, namespace), DISTURBANCE_TYPE, disturbances),
        ]
    diagnostics = Topic(DIAGNOSTICS_TOPIC, DIAGNOSTICS_TYPE, DIAGNOSTICS_QOS, contract.num_vehicles)  # each vehicle's
    return [*topics, diagnostics, Topic(poses_topic(namespace), POSES_TYPE, POSES_QOS)]


def bag_topics(contract: StreamContract, namespace: str = DEFAULT_NAMESPACE) -> list[Topic]:
    """Every topic a run's bag has: the run's, then the quarantine (what the recorder refused, see RejectedMessage)."""
    return [*run_topics(contract, namespace), Topic(rejected_topic(namespace), REJECTED_TYPE, REJECTED_QOS)]


def longest_name(N: int, services: bool, namespace: str = "") -> str:
    """The longest topic or service name a run of N vehicles makes under ``namespace``; ``services``: its nodes are full."""
    names = [config_topic(namespace), poses_topic(namespace), state_topic(0, namespace), state_topic(N, namespace)]
    names.append(disturbance_topic(N, namespace))  # vehicle N's names are the longest of the vehicles': the most digits
    if services:
        names += [f"{namespace}/{node}/{service}" for node in (SUPERVISOR_NODE, vehicle_node(N)) for service in NODE_SERVICES]
    return max(names, key=len)


def check_namespace_length(namespace: str, N: int, services: bool) -> str:
    """``namespace`` if every name of the run fits rmw's MAX_NAME_LENGTH under it, else a ParameterError that gives the limit."""
    longest = longest_name(N, services)
    limit = MAX_NAME_LENGTH - len(longest)
    if len(namespace) > limit:
        nodes = "full nodes" if services else "lean nodes"
        raise ParameterError(
            "namespace",
            f"must be at most {limit} characters for N = {N} with {nodes}: the run's longest name is the namespace followed by "
            f"{longest} ({len(longest)} characters), and rmw takes names of at most {MAX_NAME_LENGTH}; got {len(namespace)} characters",
        )
    return namespace


class Endpoint(NamedTuple):
    """A node's publisher (``publishes``) or subscription of one of the run's topics."""

    node: str
    topic: str
    publishes: bool


def run_endpoints(neighbours: Sequence[Sequence[int]], namespace: str = DEFAULT_NAMESPACE) -> list[Endpoint]:
    """Who publishes and who reads each topic of a run whose vehicle i reads ``neighbours[i - 1]`` (0: the leader).

    The supervisor publishes the config, ``/clock``, the leader, every disturbance and the poses, and reads the
    config (a rival platoon's), every state and ``/diagnostics``; a vehicle publishes its state and its diagnostics
    and reads its disturbance and the states of the vehicles its topology names. The config is also read by the
    first vehicle of each process, to end with the supervisor: that depends on the layout, so it is left out.
    """
    supervisor = f"{namespace}/{SUPERVISOR_NODE}"
    N = len(neighbours)
    published = [config_topic(namespace), CLOCK_TOPIC, state_topic(0, namespace)]
    published += [disturbance_topic(i, namespace) for i in range(1, N + 1)] + [poses_topic(namespace)]
    read = [config_topic(namespace), *(state_topic(i, namespace) for i in range(1, N + 1)), DIAGNOSTICS_TOPIC]
    endpoints = [Endpoint(supervisor, topic, True) for topic in published] + [Endpoint(supervisor, topic, False) for topic in read]
    for i, reads in enumerate(neighbours, start=1):
        node = f"{namespace}/{vehicle_node(i)}"
        endpoints += [Endpoint(node, state_topic(i, namespace), True), Endpoint(node, DIAGNOSTICS_TOPIC, True)]
        endpoints += [Endpoint(node, disturbance_topic(i, namespace), False)]
        endpoints += [Endpoint(node, state_topic(j, namespace), False) for j in reads]
    return endpoints
