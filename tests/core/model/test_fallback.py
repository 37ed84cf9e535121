"""The fallback law: what a vehicle may fall back on, and the age at which it does."""

from __future__ import annotations

import pytest

from platoon_core.common.errors import ParameterError
from platoon_core.model.params import PlatoonParams
from platoon_core.run.config import RunConfig


def config(law: str, topology: str, fallback: str, after: float = 0.5) -> RunConfig:
    return RunConfig.create(
        PlatoonParams.create(5), dt=0.05, law=law, dynamics="lag:tau=0.3", topology=topology, fallback=fallback, fallback_after=after
    )


@pytest.mark.parametrize(
    ("law", "topology", "fallback"),
    [
        ("ploeg", "pf", "acc"),
        ("path", "plf", "acc:h=1"),
        ("linear", "tpf", "linear:kp=0.5,kv=1"),
        ("linear", "bdl", "bidirectional"),
        ("ploeg", "pf", "linear:h=1"),
    ],
)
def test_a_law_that_reads_only_what_a_vehicle_senses_is_a_fallback(law: str, topology: str, fallback: str) -> None:
    run = config(law, topology, fallback, after=0.33)
    assert run.fallback is not None and run.fallback.limit(run.dt) == 6
    assert RunConfig.from_message_fields(run.to_message_fields()).fallback == run.fallback


@pytest.mark.parametrize(
    ("law", "topology", "fallback", "reason"),
    [
        ("ploeg", "pf", "ploeg", "reads accelerations or control forces"),
        ("path", "plf", "path", "over the link"),
        ("ploeg", "pf", "bidirectional", "vehicle 1 would read vehicle 2, which the run's --topology does not give it"),
        ("ploeg", "pf", "pid", "unknown law 'pid'"),
    ],
)
def test_a_fallback_that_reads_over_the_link_or_beyond_the_topology_is_refused(law: str, topology: str, fallback: str, reason: str) -> None:
    with pytest.raises(ParameterError, match=reason) as caught:
        config(law, topology, fallback)
    assert caught.value.name == "fallback"


@pytest.mark.parametrize("after", [0.0, -1.0, float("nan"), float("inf")])
def test_a_fallback_age_that_is_not_positive_and_finite_is_refused(after: float) -> None:
    with pytest.raises(ParameterError) as caught:
        config("ploeg", "pf", "acc", after)
    assert caught.value.name == "fallback_after"


def test_no_fallback_is_recorded_as_none() -> None:
    run = config("ploeg", "pf", "")
    assert run.fallback is None and run.to_message_fields()["fallback"] == ""
