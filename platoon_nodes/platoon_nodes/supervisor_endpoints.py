"""The supervisor's publishers and subscriptions: the run's topics with the graph contract's QoS, and where each
of the input scheduler's messages goes."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

from geometry_msgs.msg import PoseArray
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from platoon_core.graph.contract import run_topics
from platoon_core.protocol.input_scheduler import Channel
from platoon_core.protocol.vehicle_stepper import subscribed
from platoon_core.run.config import RunConfig
from platoon_msgs.msg import Disturbance, PlatoonConfig, VehicleState
from platoon_nodes import diagnostics, topics

#: A raw subscription's callback.
OnBytes = Callable[[bytes], None]


class SupervisorEndpoints:
    """Every topic of ``config``'s run, as the supervisor publishes and reads it (raw bytes both ways)."""

    def __init__(
        self,
        node: Node,
        config: RunConfig,
        namespace: str,
        on_config: OnBytes,
        on_state: Callable[[int, str, bytes], None],
        on_diagnostics: OnBytes,
    ) -> None:
        self.node = node
        N = config.vehicles  # every vehicle of the run, those that enter too
        # every topic of the run is recorded: the contract's list, the same the reference bag writer uses
        self.graph = {topic.name: topic for topic in run_topics(config.contract, namespace)}
        self.config_topic = topics.config_topic(namespace)
        self.config_pub = self.publisher(PlatoonConfig, self.config_topic)
        self.subscribe(PlatoonConfig, self.config_topic, on_config)
        self.leader_pub = self.publisher(VehicleState, topics.state_topic(0, namespace))
        self.leader_readers = sum(0 in read for read in subscribed(config))  # the vehicles that read the leader
        self.disturbance_pubs = [self.publisher(Disturbance, topics.disturbance_topic(i, namespace)) for i in range(1, N + 1)]
        self.state_topics = [topics.state_topic(i, namespace) for i in range(1, N + 1)]
        self.state_subscriptions = [
            self.subscribe(VehicleState, topic, functools.partial(on_state, i, topic)) for i, topic in enumerate(self.state_topics, start=1)
        ]
        # KEEP_ALL (guarded): at depth 10 the burst of N = 30 final reports lost some, and a flood of garbage evicts them all
        self.subscribe(diagnostics.DiagnosticArray, diagnostics.TOPIC, on_diagnostics)
        routes = {
            (Channel.CLOCK, 0): self.publisher(Clock, topics.CLOCK_TOPIC),
            (Channel.LEADER, 0): self.leader_pub,
            (Channel.POSES, 0): self.publisher(PoseArray, topics.poses_topic(namespace)),
        }
        routes.update({(Channel.DISTURBANCE, i): pub for i, pub in enumerate(self.disturbance_pubs, start=1)})
        # where each of the scheduler's messages goes, by (channel, vehicle): the vehicle is 0 but for disturbances
        # (the topic's name kept beside its publisher: Publisher.topic_name is a call into rcl)
        self.outputs: dict[tuple[Channel, int], tuple[Any, str]] = {key: (pub, pub.topic_name) for key, pub in routes.items()}

    def publisher(self, msg_class: Any, topic: str) -> Any:
        """A publisher of one of the run's topics, with the contract's QoS."""
        return self.node.create_publisher(msg_class, topic, topics.profile(self.graph[topic].qos))

    def subscribe(self, msg_class: Any, topic: str, callback: OnBytes) -> Any:
        """A raw subscription to one of the run's topics: the contract's QoS, read with KEEP_ALL (topics.guarded)."""
        return self.node.create_subscription(msg_class, topic, callback, topics.guarded(topics.profile(self.graph[topic].qos)), raw=True)

    def unmatched(self) -> list[str]:
        """The endpoints that discovery has not matched with a vehicle yet.

        Leader and disturbances go out only to matched readers, as live data (see VehicleNode.unmatched): the
        leader's state once every vehicle that reads it is matched.
        """
        leader_readers = self.leader_readers - self.leader_pub.get_subscription_count()
        missing = [f"{leader_readers} reader(s) of {self.leader_pub.topic_name}"] if leader_readers > 0 else []
        missing += [f"a reader of {pub.topic_name}" for pub in self.disturbance_pubs if pub.get_subscription_count() == 0]
        missing += [f"a writer of {sub.topic_name}" for sub in self.state_subscriptions if sub.get_publisher_count() == 0]
        return missing
