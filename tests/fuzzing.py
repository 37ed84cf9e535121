"""The case budget of every property test: a CI budget, times PLATOON_FUZZ_SCALE in `make fuzz`."""

from __future__ import annotations

import os
from typing import Any

from hypothesis import HealthCheck, settings

SCALE = int(os.environ.get("PLATOON_FUZZ_SCALE", "1"))


def budget(examples: int) -> Any:
    """Settings for `examples` cases in CI, SCALE times as many in a campaign; no deadline (CI machines stall)."""
    return settings(
        max_examples=examples * SCALE,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    )
