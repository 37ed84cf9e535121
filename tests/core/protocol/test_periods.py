"""A fixed-rate schedule: the next deadline is the next period, or the first one still ahead when late."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from platoon_core.protocol.periods import next_deadline


def test_on_time_the_next_deadline_is_one_period_on() -> None:
    assert next_deadline(10.0, 10.01, 0.05) == 10.05


def test_late_the_loop_skips_the_periods_it_missed_and_keeps_its_phase() -> None:
    assert math.isclose(next_deadline(10.0, 10.13, 0.05), 10.15)
    assert next_deadline(10.0, 10.5, 0.25) == 10.75, "a deadline that is now has passed (times exact in binary)"


@given(
    deadline=st.floats(0, 1e6),
    period=st.floats(1e-3, 10),
    lateness=st.floats(-0.999, 1000),  # periods after the deadline that the loop looks again
)
def test_the_next_deadline_is_the_first_period_of_the_schedule_after_now(deadline: float, period: float, lateness: float) -> None:
    now = deadline + lateness * period
    following = next_deadline(deadline, now, period)
    periods = (following - deadline) / period
    tolerance = 1e-6 * max(1.0, abs(now)) / period  # in periods: what float rounding of the times allows
    assert abs(periods - round(periods)) < tolerance, "on the schedule: a whole number of periods on"
    assert round(periods) >= 1
    assert following > now - tolerance * period, "ahead of now"
    assert round(periods) == 1 or following - period <= now + tolerance * period, "the first such period: none skipped that is still ahead"
