"""The case budget of every property test: a CI budget, times PLATOON_FUZZ_SCALE in `make fuzz`."""

from __future__ import annotations

import os
from typing import Any

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

SCALE = int(os.environ.get("PLATOON_FUZZ_SCALE", "1"))


def budget(examples: int) -> Any:
    """Settings for `examples` cases in CI, SCALE times as many in a campaign; no deadline (CI machines stall)."""
    return settings(
        max_examples=examples * SCALE,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    )


#: --manoeuvre values: every kind with times, gaps and vehicles in and out of range, and strangers.
_VALUES = st.one_of(
    st.integers(-2, 8).map(str), st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text("0123456789.e-x[]", max_size=6)
)
_OPTION = st.tuples(st.sampled_from(["at", "gap", "ahead-of", "vehicle", "speed", ""]), _VALUES).map("=".join)
_TIME, _GAP, _VEHICLE = st.floats(-1, 7), st.floats(-1, 10), st.integers(0, 8)
well_formed_manoeuvres = st.one_of(
    st.builds("cut-in:at={},ahead-of={},gap={}".format, _TIME, _VEHICLE, _GAP),
    st.builds("leave:at={},vehicle={}".format, _TIME, _VEHICLE),
    st.builds("join:at={},gap={}".format, _TIME, _GAP),
)
manoeuvre_texts = st.one_of(
    well_formed_manoeuvres,
    st.tuples(st.sampled_from(["cut-in", "leave", "join", "overtake", ""]), st.lists(_OPTION, max_size=4)).map(
        lambda kind_options: f"{kind_options[0]}:{','.join(kind_options[1])}"
    ),
    st.text(max_size=30),
)
