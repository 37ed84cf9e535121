"""Topic names and QoS of the platoon graph, in one place.

QoS, per topic:

* vehicle and leader states, disturbances: reliable, transient_local,
  keep_last(depth). Lockstep must lose nothing; transient_local lets a node that
  matches late still receive the first steps, and the depths of
  :class:`platoon_core.contract.StreamContract` are larger than anything flow
  control lets a writer run ahead of its slowest reader, so keep_last never
  drops an unread sample.
* config: reliable, transient_local, depth 1: published once, latched for late
  joiners and for ``ros2 topic echo``.
* /clock: reliable, volatile, depth 10: compatible with the best-effort
  subscription of use_sim_time nodes.
* poses (geometry_msgs/PoseArray, for viewers): reliable, volatile, depth 1 at
  a display rate; a viewer wants the newest picture, not a backlog.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from platoon_core.bag import Qos

DEFAULT_NAMESPACE = "/platoon"


def state_topic(index: int, namespace: str = DEFAULT_NAMESPACE) -> str:
    """State topic of vehicle ``index``; index 0 is the virtual leader."""
    return f"{namespace}/leader/state" if index == 0 else f"{namespace}/vehicle_{index}/state"


def disturbance_topic(index: int, namespace: str = DEFAULT_NAMESPACE) -> str:
    return f"{namespace}/vehicle_{index}/disturbance"


def config_topic(namespace: str = DEFAULT_NAMESPACE) -> str:
    return f"{namespace}/config"


def poses_topic(namespace: str = DEFAULT_NAMESPACE) -> str:
    return f"{namespace}/poses"


CLOCK_TOPIC = "/clock"


def stream_qos(depth: int) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )


def guarded(profile: QoSProfile) -> QoSProfile:
    """The reader's side of ``profile``: KEEP_ALL instead of keep_last.

    A reader's keep_last history is shared by every writer of its topic, so any process on the domain that
    floods the topic (with another run's states, say) pushes the genuine samples out of it before they are
    read: measured, 0 of 60 genuine samples survived a 3000-sample burst. A KEEP_ALL reader drops nothing; when
    it is full, it stops acknowledging, so a reliable writer sends again later and a flooding writer is slowed
    to the rate this node reads at. Matching is unchanged (history is not a requested/offered policy).
    """
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=profile.reliability, durability=profile.durability)


def config_qos() -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )


def clock_qos() -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    )


def poses_qos() -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    )


def recorded_qos(profile: QoSProfile) -> Qos:
    """The bag's description of an rclpy QoS profile."""
    return Qos(
        reliability="reliable" if profile.reliability == ReliabilityPolicy.RELIABLE else "best_effort",
        durability="transient_local" if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL else "volatile",
        depth=profile.depth,
    )
