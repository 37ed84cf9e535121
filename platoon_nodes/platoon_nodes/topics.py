"""The graph contract's QoS as rclpy profiles (the names, types and policies are platoon_core.graph.contract's)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from platoon_core.graph import contract as graph_contract
from platoon_core.graph.contract import (
    CLOCK_TOPIC,
    DEFAULT_NAMESPACE,
    config_topic,
    disturbance_topic,
    poses_topic,
    state_topic,
)
from platoon_core.graph.qos import Qos

__all__ = ["CLOCK_TOPIC", "DEFAULT_NAMESPACE", "config_topic", "disturbance_topic", "poses_topic", "state_topic"]


def profile(qos: Qos) -> QoSProfile:
    """The rclpy profile of a contract's QoS."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST if qos.history == "keep_last" else HistoryPolicy.KEEP_ALL,
        depth=qos.depth,
        reliability=ReliabilityPolicy.RELIABLE if qos.reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if qos.durability == "transient_local" else DurabilityPolicy.VOLATILE,
    )


def stream_qos(depth: int) -> QoSProfile:
    return profile(graph_contract.stream_qos(depth))


def config_qos() -> QoSProfile:
    return profile(graph_contract.CONFIG_QOS)


def clock_qos() -> QoSProfile:
    return profile(graph_contract.CLOCK_QOS)


def poses_qos() -> QoSProfile:
    return profile(graph_contract.POSES_QOS)


def guarded(profile: QoSProfile) -> QoSProfile:
    """The reader's side of ``profile``: KEEP_ALL instead of keep_last.

    A reader's keep_last history is shared by every writer of its topic, so any process on the domain that
    floods the topic (with another run's states, say) pushes the genuine samples out of it before they are
    read: measured, 0 of 60 genuine samples survived a 3000-sample burst. A KEEP_ALL reader drops nothing; when
    it is full, it stops acknowledging, so a reliable writer sends again later and a flooding writer is slowed
    to the rate this node reads at. Matching is unchanged (history is not a requested/offered policy).
    """
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=profile.reliability, durability=profile.durability)
