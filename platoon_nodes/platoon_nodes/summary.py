"""The summary spawn_platoon.py prints at the end of a run, read back from its bag."""

from __future__ import annotations

import math
from pathlib import Path

from platoon_core.bag.file import BagError
from platoon_core.run.bagread import read_run
from platoon_core.study.metrics import diagnostic_totals, summary


def print_summary(bag: Path, wall: float) -> None:
    """Read the bag back and print the run's key figures."""
    if not bag.exists():
        print(f"bag:          none ({bag} was not created)")
        return
    try:
        run = read_run(bag)
    except BagError as error:
        print(f"bag: {error}")
        return
    print(f"bag:          {bag}  ({run.status}, {sum(run.message_counts.values())} messages)")
    trajectory = run.trajectory().complete_prefix()  # a run stopped early: up to its last step every vehicle reached
    steps = trajectory.num_steps
    if steps < 1:  # stopped before every vehicle had made one step: there is nothing to summarise
        print(f"steps:        0 of {run.config.num_steps} (no step completed)")
        return
    s = summary(trajectory)
    bound = "n/a" if not math.isfinite(s["energy_bound"]) else f"{s['energy_bound']:.4g} ({'held' if s['bound_held'] else 'VIOLATED'})"
    print(f"steps:        {steps} of {run.config.num_steps} (sim time {steps * run.config.dt:.2f} s)")
    print(f"max |Delta|:  {s['max_abs_spacing_error']:.4g} m")
    print(f"max |F|:      {s['max_abs_control_force']:.4g} N")
    print(f"H_max:        {s['h_max']:.4g} J   (H(0) + ||d||^2 / (2 sigma_min) = {bound})")
    print(f"sigma_min:    {s['sigma_min']:.4g}")
    print(f"wall time:    {wall:.1f} s  ({steps / wall:.0f} steps/s, {steps * run.config.params.N / wall:.0f} vehicle-steps/s)")
    d = diagnostic_totals(run.diagnostics())
    line = f"vehicles:     {d['vehicles']:.0f} reported, {d.get('rejected', 0):.0f} messages rejected"
    quarantined = int(run.metadata.get("custom_data", {}).get("quarantined_messages", 0))
    line += f" (the recorder kept {quarantined} in the bag's quarantine)" if quarantined else ""
    if "periods" in d:
        line += (
            f"; realtime: {d['missed_periods']:.0f} of {d['periods']:.0f} control periods missed, {d['held_periods']:.0f} held,"
            f" max period {d['max_interval_ms']:.1f} ms, max neighbour age {d['max_neighbour_age_ms']:.1f} ms"
        )
    print(line)
