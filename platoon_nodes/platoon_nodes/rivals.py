"""Another platoon in this supervisor's namespace and domain: which of the two goes on.

Two platoons on one graph would take each other's recorder and leader for their own (a stall, in the end).
Each supervisor publishes a latched config stamped with its start time; the platoon that started later (the run
ID breaks a tie) is refused, so exactly one of the two goes on.
"""

from __future__ import annotations

import os
import time

from rclpy.node import Node
from rclpy.serialization import deserialize_message

from platoon_msgs.msg import PlatoonConfig

#: What rmw reports for an endpoint whose node's name has not been discovered yet.
UNKNOWN_NODE = ("_NODE_NAME_UNKNOWN_", "_NODE_NAMESPACE_UNKNOWN_")
#: How long another supervisor's config may take to arrive before this one yields [s].
CONFIG_WAIT = 3.0

#: A platoon's claim to its namespace: its config's start time (sec, nanosec) and its run ID.
Claim = tuple[int, int, str]


class Rivals:
    """This supervisor's claim, and what the other supervisors here have shown of theirs."""

    def __init__(self, node: Node, config_topic: str) -> None:
        self.node = node
        self.config_topic = config_topic
        self.own_config = b""
        self.own_claim: Claim = (0, 0, "")
        self.newer_platoons: set[str] = set()  # run IDs of supervisors here that started after this one (they yield)
        self.other_since: float | None = None  # when another config writer was first seen, unexplained

    def claim(self, config: bytes, claim: Claim) -> None:
        self.own_config, self.own_claim = config, claim

    def on_config(self, data: bytes, inputs_started: bool) -> str | None:
        """A config on the shared topic; why this platoon is refused, if it is.

        Raises RuntimeError (rclpy's RMWError) for bytes that are no PlatoonConfig.
        """
        if data == self.own_config or not self.own_config:
            return None
        other = deserialize_message(data, PlatoonConfig)
        claim = (other.started.sec, other.started.nanosec, other.run_id)
        if claim < self.own_claim and not inputs_started:
            return self.refusal(f"another platoon (run {other.run_id!r})")
        if claim > self.own_claim:
            self.newer_platoons.add(other.run_id)
            self.node.get_logger().warning(f"another platoon (run {other.run_id!r}) started in {self.node.get_namespace()}: it is refused")
        return None

    def unexplained(self) -> tuple[bool, str | None]:
        """Whether another supervisor node here has not (yet) shown that it started later, and a refusal if it is time.

        Its latched config normally arrives within a discovery round; a late joiner's history is not always
        delivered (Fast DDS), so the graph is what counts, and the config only says who yields. Without it for
        CONFIG_WAIT seconds, this one yields: the other platoon was there first, or both are refused.
        """
        writers = self.node.get_publishers_info_by_topic(self.config_topic)
        name, namespace = self.node.get_name(), self.node.get_namespace()
        # supervisors, not anyone; a writer whose node is not known yet (ROS names travel on their own topic, later
        # than DDS discovery: 1 in 3 second platoons was missed without this) counts until it is known
        others = sum((w.node_name, w.node_namespace) in ((name, namespace), UNKNOWN_NODE) for w in writers) - 1
        if others <= len(self.newer_platoons):
            self.other_since = None
            return False, None
        now = time.monotonic()
        self.other_since = self.other_since or now
        if now - self.other_since > CONFIG_WAIT:
            return True, f"{self.refusal('another platoon')} (its config never reached this one)"
        return True, None

    def refusal(self, other: str) -> str:
        domain = os.environ.get("ROS_DOMAIN_ID", "0") or "0"
        namespace = self.node.get_namespace()
        return f"{other} is running in namespace {namespace} on ROS_DOMAIN_ID {domain}; give this one another --namespace or --domain-id"
