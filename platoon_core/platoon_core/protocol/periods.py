"""Fixed-rate schedules: when the next period of a control loop is due."""

from __future__ import annotations

import math


def next_deadline(deadline: float, now: float, period: float) -> float:
    """The deadline that follows ``deadline`` on a schedule of ``period`` seconds, as seen at time ``now``.

    On time, the next period; late, the first period of the schedule still ahead of ``now``: a loop that
    overran skips the periods it missed instead of running them back to back, as rcl's timers do, and stays
    on its original phase (the deadlines are ``deadline + k * period``, never "now plus a period").
    """
    following = deadline + period
    if following <= now:
        following += (math.floor((now - following) / period) + 1) * period
    return following
