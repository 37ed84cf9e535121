"""What a run's links gave its vehicles, in its metrics: as old as the bag's states say, and the fallback's share,
switches and vehicles as the steps on it add up."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from platoon_core.model.params import PlatoonParams
from platoon_core.run.bagread import read_run
from platoon_core.run.config import RunConfig
from platoon_core.run.record import reference_run, sampled_run
from platoon_core.study.analysis import run_metrics
from platoon_core.study.runs import recorded_metrics


def lossy(**fields: object) -> RunConfig:
    params = PlatoonParams.create(6, spacing=5.0)
    return RunConfig.create(
        params, leader="ramp:accel=0.5,initial=10,start=1,end=5", duration=30, law="ploeg", dynamics="lag:tau=0.2", seed=3, **fields
    )  # type: ignore[arg-type]


def test_the_metrics_say_how_old_the_samples_were_and_how_long_each_vehicle_fell_back(tmp_path: Path) -> None:
    config = lossy(link="ge:p=0.02,r=0.1", fallback="acc:h=0.5", fallback_after=0.4, name="lossy")
    reference_run(config, tmp_path / "lossy")
    trajectory = read_run(tmp_path / "lossy").trajectory()
    assert trajectory.fallback is not None and trajectory.link_age is not None
    metrics = recorded_metrics(tmp_path / "lossy")
    assert (metrics["links"], metrics["fallback"]) == (str(config.links), "acc:h=0.5,lambda=0.5")
    assert metrics["max_link_age"] == trajectory.link_age.max() > 0.4
    assert metrics["fallback_share"] == trajectory.fallback.mean() > 0
    entered = trajectory.fallback[1:] & ~trajectory.fallback[:-1]
    left = ~trajectory.fallback[1:] & trajectory.fallback[:-1]
    assert metrics["fallback_switches"] == int(entered.sum() + left.sum() + trajectory.fallback[0].sum())
    assert metrics["fallback_vehicles"] == [int(i) + 1 for i in np.flatnonzero(trajectory.fallback.any(axis=0))]


def test_perfect_links_and_no_fallback_say_nothing(tmp_path: Path) -> None:
    reference_run(lossy(name="perfect"), tmp_path / "perfect")
    metrics = recorded_metrics(tmp_path / "perfect")
    assert metrics["links"] == "none" and metrics["fallback"] is None
    assert [metrics[key] for key in ("max_link_age", "fallback_share", "fallback_switches", "fallback_vehicles")] == [None] * 4


def test_under_burst_loss_ploeg_collides_and_its_fallback_to_acc_does_not() -> None:
    """The braking study of docs/howto/compare-controllers.md: an emergency stop over links that lose half their
    samples in bursts of half a second; Ploeg's CACC, which feeds forward what it hears, runs into the vehicle ahead,
    and falls back to ACC in time when it may."""
    params = PlatoonParams.create(10, spacing=10.0)
    common = {"leader": "emergency", "dt": 0.01, "duration": 20, "seed": 1, "link": "ge:p=0.02,r=0.02", "dynamics": "lag:tau=0.5"}
    runs = {
        name: run_metrics(config, sampled_run(config), "completed")
        for name, config in (
            ("ploeg", RunConfig.create(params, law="ploeg", **common)),  # type: ignore[arg-type]
            ("fallback", RunConfig.create(params, law="ploeg", fallback="acc", fallback_after=0.1, **common)),  # type: ignore[arg-type]
            ("perfect", RunConfig.create(params, law="ploeg", **{**common, "link": "none"})),  # type: ignore[arg-type]
        )
    }
    assert runs["perfect"]["collisions"] == 0 and runs["ploeg"]["collisions"] > 0
    assert runs["fallback"]["collisions"] == 0 and runs["fallback"]["min_gap"] > 0.5 * runs["perfect"]["min_gap"]
    assert 0 < runs["fallback"]["fallback_share"] < 1
