"""A topic's QoS as rosbag2 records it (metadata.yaml's and the MCAP channels' ``offered_qos_profiles``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from platoon_core.common.yamltext import dump_yaml

#: rosbag2's infinite duration (RMW_DURATION_INFINITE as sec/nsec).
INFINITE = {"sec": 9223372036, "nsec": 854775807}


@dataclass(frozen=True)
class Qos:
    """The QoS a topic is offered with, as rosbag2 records it."""

    reliability: str = "reliable"
    durability: str = "volatile"
    depth: int = 10
    history: str = "keep_last"

    def profile(self) -> dict[str, Any]:
        """The profile as rosbag2 (metadata version 9) writes it: policies by name, durations as sec/nsec."""
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": INFINITE,
            "lifespan": INFINITE,
            "liveliness": "automatic",
            "liveliness_lease_duration": INFINITE,
            "avoid_ros_namespace_conventions": False,
        }

    @classmethod
    def from_profile(cls, profile: Mapping[str, Any]) -> Qos:
        """The inverse of :meth:`profile`, for a profile as rosbag2 recorded it (missing policies: their defaults)."""
        return cls(
            reliability=str(profile.get("reliability", "reliable")),
            durability=str(profile.get("durability", "volatile")),
            depth=int(profile.get("depth", 10) or 10),
            history=str(profile.get("history", "keep_last")),
        )

    def to_yaml(self, publishers: int = 1) -> str:
        """The list of profiles as text, the form of an MCAP channel's ``offered_qos_profiles``: one per publisher,
        as rosbag2's recorder lists each publisher it found."""
        return dump_yaml([self.profile()] * publishers)
