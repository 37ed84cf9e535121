"""The supervisor's progress lines: one JSON object per line on its stdout, which the launcher reads.

A line has ``step`` (every vehicle has reached it), ``num_steps``, ``sim_time``, ``wall_time`` and
``steps_per_s``; the final line also has ``status``, ``message`` and ``messages`` (recorded), and, once the
run got past its first step, ``first_step_monotonic`` and ``running_steps_per_s`` (the rate after start-up).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any


@dataclass
class ProgressMeter:
    """When a run started, reached its first step and ended (monotonic seconds), and the lines that say so."""

    num_steps: int
    dt: float
    monotonic: Callable[[], float] = time.monotonic
    started: float = field(init=False)
    first_step_at: float | None = field(init=False, default=None)  # when every vehicle had reported step 1
    ended_at: float = field(init=False, default=math.inf)

    def __post_init__(self) -> None:
        self.started = self.monotonic()

    def reached(self, complete: int) -> None:
        """Every vehicle has reported every step up to ``complete``."""
        if self.first_step_at is None and complete >= 1:
            self.first_step_at = self.monotonic()

    def end(self) -> float:
        """The run has ended: now."""
        self.ended_at = self.monotonic()
        return self.ended_at

    def line(self, complete: int, final: dict[str, Any] | None = None) -> str:
        """The progress line at ``complete``; ``final`` (status, message, messages) makes it the last one."""
        elapsed = self.monotonic() - self.started
        done = max(complete, 0)
        line: dict[str, Any] = {
            "step": done,
            "num_steps": self.num_steps,
            "sim_time": done * self.dt,
            "wall_time": elapsed,
            "steps_per_s": done / elapsed if elapsed > 0 else 0.0,
        }
        if final is not None:
            line.update(final)
            if self.first_step_at is not None:
                running = self.ended_at - self.first_step_at  # the run, not the wait for its final reports
                line["first_step_monotonic"] = self.first_step_at
                line["running_steps_per_s"] = (done - 1) / running if running > 0 else 0.0
        return json.dumps(line)
