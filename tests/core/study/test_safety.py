"""Safety metrics: the smallest gap and time to collision, and every collision, as the recorded states give them; and
an emergency stop at the tyre limit, which vehicles whose brakes are weaker than the leader's cannot follow."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from platoon_core.model.params import PlatoonParams
from platoon_core.model.trajectory import Trajectory
from platoon_core.run.config import RunConfig
from platoon_core.run.record import sampled_run
from platoon_core.scenarios import parse_leader
from platoon_core.scenarios.leaders import GRAVITY
from platoon_core.study.analysis import run_metrics
from platoon_core.study.metrics import diagnostic_totals
from platoon_core.study.safety import safety


def two_vehicles(gap1: np.ndarray, gap2: np.ndarray, speed: np.ndarray, time: np.ndarray) -> Trajectory:
    """A leader at 10 m/s and two vehicles behind it at the given gaps; vehicle 2 at ``speed``."""
    K = len(time) - 1
    x0 = 10.0 * time
    leader = np.column_stack((x0, np.full_like(time, 10.0), np.zeros_like(time)))
    position = np.column_stack((x0 - gap1, x0 - gap1 - gap2))
    velocity = np.column_stack((np.full_like(time, 10.0), speed))
    zeros = np.zeros((K, 2))
    return Trajectory(PlatoonParams.create(2), 1.0, time, leader, position, velocity, zeros, zeros, zeros)


def test_the_smallest_gap_the_time_to_collision_and_a_collision_are_where_the_states_put_them() -> None:
    time = np.arange(5.0)
    gap2 = np.array([8.0, 6.0, 2.0, -1.0, 3.0])  # vehicle 2 runs into vehicle 1 between t = 2 and 3
    result = safety(two_vehicles(np.full(5, 5.0), gap2, np.array([12.0, 14.0, 12.5, 9.0, 9.0]), time))
    assert (result["min_gap"], result["min_gap_vehicle"], result["min_gap_time"]) == (-1.0, 2, 3.0)
    # closing at 2, 4 and 2.5 m/s with gaps 8, 6 and 2: the least is 2 / 2.5 at t = 2
    assert result["min_time_to_collision"] == pytest.approx(0.8) and result["min_time_to_collision_vehicle"] == 2
    assert result["min_time_to_collision_time"] == 2.0
    assert result["collisions"] == [{"vehicle": 2, "time": 3.0}]


def test_a_string_that_never_closes_in_has_no_time_to_collision_and_no_collision() -> None:
    time = np.arange(4.0)
    result = safety(two_vehicles(np.full(4, 5.0), np.full(4, 7.0), np.full(4, 10.0), time))
    assert result["min_gap"] == 5.0 and result["min_time_to_collision"] is None and result["collisions"] == []


def test_the_emergency_leader_stops_at_the_tyre_limit() -> None:
    leader = parse_leader("emergency:speed=25,friction=0.8,time=2")
    decel = 0.8 * GRAVITY
    assert leader.state(1.0) == (25.0, 25.0, 0.0)
    x, v, a = leader.state(3.0)
    assert x == pytest.approx(50.0 + 25.0 - decel / 2)
    assert (v, a) == pytest.approx((25.0 - decel, -decel))
    stopped = leader.state(2.0 + 25.0 / decel + 1.0)
    assert stopped[1:] == (0.0, 0.0) and stopped[0] == pytest.approx(50.0 + 25.0**2 / (2 * decel))


def braking_string(law: str, dynamics: str) -> tuple[dict[str, Any], Trajectory]:
    """Ten vehicles 10 m apart behind a leader that stops from 90 km/h at the tyre limit: the metrics and states."""
    config = RunConfig.create(
        PlatoonParams.create(10, spacing=10.0), leader="emergency", dt=0.01, duration=20.0, law=law, dynamics=dynamics
    )
    trajectory = sampled_run(config)
    return run_metrics(config, trajectory, "completed"), trajectory


@pytest.mark.parametrize("law", ["acc", "ploeg"])
def test_brakes_weaker_than_the_leader_s_end_in_a_collision_that_the_same_law_unlimited_avoids(law: str) -> None:
    free, _ = braking_string(law, "lag:tau=0.5")
    weak, states = braking_string(law, "lag:tau=0.5,accel_min=-4,accel_max=2")
    assert states.force.min() == -4.0 and states.force.max() <= 2.0, "the limits bind, and are never exceeded"
    assert free["collisions"] == 0 and free["min_gap"] > 0
    collided = weak["safety"]["collisions"]
    assert collided and collided[0]["vehicle"] == 1 and weak["min_gap"] < 0
    assert weak["propagation"]["gamma_hinf"] is None and free["propagation"]["gamma_hinf"] is not None  # the linear loop's


def test_a_formation_at_zero_gaps_has_no_safety_figures() -> None:
    """The paper's relative coordinates put every vehicle at the leader's place: no gap to speak of."""
    time = np.arange(3.0)
    assert safety(two_vehicles(np.zeros(3), np.full(3, 5.0), np.full(3, 10.0), time)) is None
    config = RunConfig.create(PlatoonParams.create(5, 0.5), duration=2.0)
    metrics = run_metrics(config, sampled_run(config), "completed")
    assert metrics["safety"] is None and metrics["min_gap"] is None and metrics["collisions"] is None


def test_the_vehicles_live_safety_figures_add_up_to_the_platoon_s_smallest() -> None:
    reports = {
        "/platoon/vehicle_1": {"min_gap_m": "1.5", "first_collision_step": "none", "rejected": "0"},
        "/platoon/vehicle_2": {"min_gap_m": "-0.25", "first_collision_step": "812", "rejected": "2"},
        "/platoon/vehicle_3": {"min_gap_m": "0.75", "first_collision_step": "640", "rejected": "1"},
    }
    totals = diagnostic_totals(reports)
    assert (totals["min_gap_m"], totals["first_collision_step"], totals["rejected"]) == (-0.25, 640.0, 3.0)
