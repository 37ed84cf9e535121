"""Counting the messages a node refuses, and saying so without being flooded."""

from __future__ import annotations

import math
import time
from typing import Any

#: Seconds between two log lines about rejected messages.
LOG_INTERVAL = 1.0


class Rejections:
    """A count of rejected messages, logged at most once every LOG_INTERVAL seconds.

    A forger can send thousands of messages a second, and a log line each would be the attack's real cost:
    rclpy's own ``throttle_duration_sec`` costs ~280 µs a call here (measured, 20 000 calls), this ~1 µs.
    """

    def __init__(self, logger: Any) -> None:
        self.logger = logger
        self.count = 0
        self._logged_at = -math.inf

    def __call__(self, reason: str) -> None:
        self.count += 1
        now = time.monotonic()
        if now - self._logged_at >= LOG_INTERVAL:
            self._logged_at = now
            self.logger.warning(f"rejected {reason}; {self.count} rejected so far")
