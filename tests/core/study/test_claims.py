"""Verdicts on the paper's claims: a law agrees, differs or cannot be told, and the dashed lines are compared."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from platoon_core.model.params import PlatoonParams
from platoon_core.run.simulate import Model
from platoon_core.study.claims import LEADER_STEP_CLAIMS, Claim, Law, Outcome, judge, judge_all
from platoon_core.study.exact import step_metrics

N = np.array([10, 20, 40, 80, 150], dtype=float)


@pytest.mark.parametrize(
    ("law", "values", "outcome"),
    [
        (Law.QUADRATIC, 3 * N**2, Outcome.AGREES),
        (Law.QUADRATIC, 3 * N**2.1, Outcome.AGREES),  # within the margin
        (Law.CUBIC, 3 * N**2, Outcome.DIFFERS),
        (Law.LINEAR, np.exp(0.2 * N), Outcome.DIFFERS),  # an exponential is not a power law
        (Law.BOUNDED, 0.6 + 0 * N, Outcome.AGREES),
        (Law.EXPONENTIAL, 2 * np.exp(0.17 * N), Outcome.AGREES),
        (Law.EXPONENTIAL, N**1.5, Outcome.DIFFERS),
        (Law.ONE, 1 + 0 * N, Outcome.AGREES),
        (Law.ONE, 1.5 + 0 * N, Outcome.DIFFERS),
    ],
)
def test_a_law_is_judged_by_the_fit(law: Law, values: np.ndarray, outcome: Outcome) -> None:
    assert judge(Claim("SPSV", "total_error", law), N, values).outcome == outcome


def test_too_few_lengths_or_too_wide_an_interval_cannot_tell() -> None:
    claim = Claim("SPSV", "total_error", Law.QUADRATIC)
    assert judge(claim, N[:3], 3 * N[:3] ** 2).outcome == Outcome.INSUFFICIENT
    scattered = 3 * N**2 * np.array([1.0, 4.0, 0.3, 5.0, 0.5])
    verdict = judge(claim, N, scattered)
    assert verdict.outcome == Outcome.INSUFFICIENT and verdict.fit is not None and np.ptp(verdict.fit.interval) > 0.5


def test_missing_values_are_left_out_of_the_fit() -> None:
    claim = Claim("SPSV", "convergence_time", Law.QUADRATIC)
    values = np.where(N > 50, math.inf, 2 * N**2)  # runs that never converged
    assert judge(claim, N, values).outcome == Outcome.INSUFFICIENT  # three lengths are left
    assert judge(claim, N, np.where(N > 100, math.nan, 2 * N**2)).outcome == Outcome.AGREES  # four are enough


def test_the_dashed_line_agrees_only_within_its_factor() -> None:
    claim = Claim("SPSV", "convergence_time", Law.QUADRATIC, "2N²", lambda n: 2 * n**2)
    near, far = judge(claim, N, 2.2 * N**2), judge(claim, N, 4 * N**2)
    assert near.line_outcome == Outcome.AGREES and near.line_ratio == pytest.approx((1.1, 1.1))
    assert far.line_outcome == Outcome.DIFFERS and far.outcome == Outcome.AGREES  # the law holds, the constant not


def test_a_verdict_that_rests_on_the_shortest_lengths_is_sensitive_and_shows_both_fits() -> None:
    """N²/(1 + N/5) turns from quadratic to linear: fitted over N = 5..150 its exponent is 1.19, beyond the margin of
    a linear law; without the two shortest lengths it is 1.09, within it. The claim "linear" is then sensitive,
    while "quadratic" differs on both ranges and a straight line agrees on both."""
    lengths = np.array([5, 10, 20, 40, 80, 150], dtype=float)
    bending = lengths**2 / (1 + lengths / 5)
    linear, quadratic = Claim("SPSV", "total_error", Law.LINEAR), Claim("SPSV", "total_error", Law.QUADRATIC)
    verdict = judge(linear, lengths, bending)
    assert verdict.outcome == Outcome.SENSITIVE
    assert "N = 5–150: " in verdict.evidence and "(differs); from N = 20: " in verdict.evidence and verdict.evidence.endswith("(agrees)")
    assert judge(quadratic, lengths, bending).outcome == Outcome.DIFFERS
    steady = judge(linear, lengths, 10 * lengths)
    assert steady.outcome == Outcome.AGREES and steady.trimmed is not None and steady.trimmed[:2] == (20.0, Outcome.AGREES)
    assert judge(linear, lengths[:5], 10 * lengths[:5]).trimmed is None, "too few lengths to judge without two"


def test_every_claim_of_the_leader_step_has_a_verdict_on_the_exact_metrics() -> None:
    """The configurations' step metrics at N = 10..40: SPAV's effort is 1 + hp = 1.5, not the paper's 1."""
    configurations = {"SPSV": (0.0, 0.0), "SPAV": (0.5, 0.0), "APAV": (0.5, 0.2)}
    rows = {
        name: [{"N": n, **dataclasses.asdict(step_metrics(PlatoonParams.create(n, hp, hd, warn=False), Model.CONTINUOUS, 0.1))}
               for n in (10, 15, 20, 30, 40)]
        for name, (hp, hd) in configurations.items()
    }  # fmt: skip
    verdicts = {(v.claim.configuration, v.claim.metric): v for v in judge_all(rows)}
    assert len(verdicts) == len(LEADER_STEP_CLAIMS)
    assert verdicts["SPSV", "max_control_effort"].outcome == Outcome.AGREES
    assert verdicts["SPAV", "max_control_effort"].outcome == Outcome.DIFFERS
    assert verdicts["SPSV", "total_error"].outcome == Outcome.AGREES  # cubic: N (N + 1) (2N + 1) / 6
    assert verdicts["SPSV", "total_error"].line_outcome == Outcome.DIFFERS  # 0.1 N^3 is 3.4x too low
