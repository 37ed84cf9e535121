"""The supervisor's progress lines, as the launcher reads them."""

from __future__ import annotations

import json

from platoon_core.protocol.progress import ProgressMeter


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_a_line_says_how_far_and_how_fast() -> None:
    clock = Clock()
    meter = ProgressMeter(num_steps=600, dt=0.05, monotonic=clock)
    clock.now = 102.0
    assert json.loads(meter.line(40)) == {"step": 40, "num_steps": 600, "sim_time": 2.0, "wall_time": 2.0, "steps_per_s": 20.0}
    assert json.loads(meter.line(-1))["step"] == 0, "before every vehicle's step 0: none"


def test_the_final_line_has_the_outcome_and_the_rate_after_start_up() -> None:
    clock = Clock()
    meter = ProgressMeter(num_steps=600, dt=0.05, monotonic=clock)
    clock.now = 103.0
    meter.reached(0)
    assert meter.first_step_at is None
    meter.reached(1)  # the first step: start-up is over
    clock.now = 105.0
    meter.reached(101)
    assert meter.end() == 105.0
    clock.now = 107.0  # waiting for the final reports does not count
    line = json.loads(meter.line(101, {"status": "completed", "message": "done", "messages": 9}))
    assert line["status"] == "completed" and line["messages"] == 9
    assert line["first_step_monotonic"] == 103.0
    assert line["running_steps_per_s"] == 50.0  # 100 steps in the 2 s after the first
    assert "first_step_monotonic" not in json.loads(ProgressMeter(1, 1.0).line(0, {"status": "refused"}))
