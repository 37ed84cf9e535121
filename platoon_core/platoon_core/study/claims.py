"""The paper's claims about the leader's step (its Section "Examples and simulations"), as data, and their verdicts.

Each claim names a configuration (SPSV, SPAV, APAV), a metric, the growth law the paper states and, where its
figure draws one, the dashed line. :func:`judge` fits the measured values against N (:mod:`platoon_core.study.scaling`)
and says whether they agree, differ, or cannot tell: the law agrees when the fitted exponent is within
``EXPONENT_MARGIN`` of the claimed one (or its 95 % interval holds it), and a fit on fewer than
``MIN_POINTS`` lengths, or with an interval wider than ``MAX_INTERVAL``, is "insufficient".
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from platoon_core.study.scaling import Fit, fit_exponential, fit_power

#: The paper's set-ups (r = a = m = 1, zero spacing and initial states): (hp, hd).
CONFIGURATIONS = {"SPSV": (0.0, 0.0), "SPAV": (0.5, 0.0), "APAV": (0.5, 0.2)}

#: A fitted exponent this close to the claimed one agrees (exact data: the interval measures the fit's shape,
#: and finite-N corrections keep it off the asymptotic exponent, e.g. SPSV's t_conv: N^1.97 [1.94, 1.99]).
EXPONENT_MARGIN = 0.15
#: Fewer lengths than this cannot tell a law.
MIN_POINTS = 4
#: A 95 % interval of the exponent wider than this cannot tell a law.
MAX_INTERVAL = 0.5
#: A dashed line within this factor of the values (at every N) agrees with them.
CONSTANT_FACTOR = 1.5


class Law(enum.StrEnum):
    BOUNDED = "bounded"
    LINEAR = "linear"
    QUADRATIC = "quadratic"
    CUBIC = "cubic"
    EXPONENTIAL = "exponential"
    ONE = "equal to 1"


EXPONENTS = {Law.BOUNDED: 0, Law.LINEAR: 1, Law.QUADRATIC: 2, Law.CUBIC: 3}


class Outcome(enum.StrEnum):
    AGREES = "agrees"
    DIFFERS = "differs"
    INSUFFICIENT = "insufficient"
    SENSITIVE = "sensitive"  # the verdict turns on the range: it differs without the shortest strings
    INFORMATIONAL = "informational"  # something measured beside a claim, which the paper does not claim
    NOT_TESTABLE = "not testable here"  # a sentence of the paper that no run or computation can judge (its reason given)


#: The shortest lengths a growth law is judged without as well (:func:`judge`): a verdict that changes without them
#: rests on them, and is "sensitive".
ROBUST_DROP = 2


@dataclass(frozen=True)
class Claim:
    """One statement of the paper about how a metric of the leader's step grows with N."""

    configuration: str
    metric: str  # a field of platoon_core.study.exact.StepMetrics (and of analysis.run_metrics)
    law: Law
    line: str = ""  # the dashed line of the paper's figure, as it writes it
    line_of: Callable[[float], float] | None = None
    subject: str = ""  # what is measured, where the metric's name does not say it all

    @property
    def text(self) -> str:
        what = self.subject or METRIC_NAMES.get(self.metric, self.metric.replace("_", " "))
        return f"{self.configuration} {what}: {self.law}" + (f" ({self.line})" if self.line else "")


#: The metrics as the paper names them.
METRIC_NAMES = {
    "max_spacing_error": "overshoot",
    "max_control_effort": "control effort",
    "convergence_time": "convergence time",
    "total_error": "total error",
    "h_max": "H_max",
    "inverse_sigma_min": "1/σ_min",
}


LEADER_STEP_CLAIMS = (
    Claim("SPSV", "max_spacing_error", Law.BOUNDED),
    Claim("SPAV", "max_spacing_error", Law.BOUNDED),
    Claim("APAV", "max_spacing_error", Law.EXPONENTIAL),
    Claim("SPSV", "max_control_effort", Law.ONE),
    Claim("SPAV", "max_control_effort", Law.ONE),
    Claim("APAV", "max_control_effort", Law.EXPONENTIAL),
    Claim("SPSV", "convergence_time", Law.QUADRATIC, "2N²", lambda N: 2 * N**2),
    Claim("SPAV", "convergence_time", Law.LINEAR, "5N", lambda N: 5 * N),
    Claim("APAV", "convergence_time", Law.LINEAR, "1.5N", lambda N: 1.5 * N),
    Claim("SPSV", "total_error", Law.CUBIC, "0.1N³", lambda N: 0.1 * N**3),
    Claim("SPAV", "total_error", Law.QUADRATIC, "0.2N²", lambda N: 0.2 * N**2),
    Claim("APAV", "total_error", Law.EXPONENTIAL, "e^(0.17N)", lambda N: math.exp(0.17 * N)),
)


@dataclass(frozen=True)
class Verdict:
    claim: Claim
    outcome: Outcome
    evidence: str  # the fit (with its interval) or the values that decide it
    fit: Fit | None = None
    line_ratio: tuple[float, float] | None = None  # min and max of value / dashed line over N
    line_outcome: Outcome | None = None
    #: the verdict without the :data:`ROBUST_DROP` shortest lengths (from N = the first kept), where one is made
    trimmed: tuple[float, Outcome, str] | None = None


def _law_of(claim: Claim, N: np.ndarray, y: np.ndarray) -> tuple[Outcome, str, Fit | None]:
    if claim.law == Law.ONE:
        far = float(np.max(np.abs(y - 1.0)))
        return (Outcome.AGREES if far <= 1e-6 else Outcome.DIFFERS), f"values {np.min(y):.6g} to {np.max(y):.6g}", None
    if len(N) < MIN_POINTS:
        return Outcome.INSUFFICIENT, f"{len(N)} lengths (at least {MIN_POINTS} are needed)", None
    power, exponential = fit_power(N, y), fit_exponential(N, y)
    if claim.law == Law.EXPONENTIAL:
        low, high = exponential.interval
        if exponential.residual < power.residual and low > 0:
            return Outcome.AGREES, exponential.describe(), exponential
        if power.residual <= exponential.residual and power.interval[1] - power.interval[0] <= MAX_INTERVAL:
            return Outcome.DIFFERS, f"a power law fits better: {power.describe()}", power
        return Outcome.INSUFFICIENT, exponential.describe(), exponential
    expected = EXPONENTS[claim.law]
    if exponential.residual < power.residual and exponential.interval[0] > 0:
        return Outcome.DIFFERS, f"an exponential fits better: {exponential.describe()}", exponential
    low, high = power.interval
    if high - low > MAX_INTERVAL:
        return Outcome.INSUFFICIENT, power.describe(), power
    close = abs(power.exponent - expected) <= EXPONENT_MARGIN or low <= expected <= high
    return (Outcome.AGREES if close else Outcome.DIFFERS), power.describe(), power


def judge(claim: Claim, N: Sequence[float], values: Sequence[float]) -> Verdict:
    """The verdict on ``claim`` from its metric's ``values`` at the lengths ``N`` (finite ones only): on the whole
    range, and again without the :data:`ROBUST_DROP` shortest lengths; where the two disagree, "sensitive" with both
    fits in the evidence."""
    order = np.argsort(np.asarray(N, dtype=float), kind="stable")
    lengths, y = np.asarray(N, dtype=float)[order], np.asarray(values, dtype=float)[order]
    keep = np.isfinite(y) & (y > 0)
    lengths, y = lengths[keep], y[keep]
    outcome, evidence, fit = _law_of(claim, lengths, y)
    trimmed = None
    decided = (Outcome.AGREES, Outcome.DIFFERS)
    if claim.law != Law.ONE and outcome in decided and len(lengths) - ROBUST_DROP >= MIN_POINTS:
        shorter, said, _ = _law_of(claim, lengths[ROBUST_DROP:], y[ROBUST_DROP:])
        trimmed = (float(lengths[ROBUST_DROP]), shorter, said)
        if shorter in decided and shorter != outcome:
            whole = f"N = {lengths[0]:g}–{lengths[-1]:g}: {evidence} ({outcome})"
            evidence, outcome = f"{whole}; from N = {lengths[ROBUST_DROP]:g}: {said} ({shorter})", Outcome.SENSITIVE
    if claim.line_of is None or not len(lengths):
        return Verdict(claim, outcome, evidence, fit, trimmed=trimmed)
    ratio = y / np.array([claim.line_of(n) for n in lengths])
    bounds = (float(np.min(ratio)), float(np.max(ratio)))
    within = bounds[0] >= 1 / CONSTANT_FACTOR and bounds[1] <= CONSTANT_FACTOR
    return Verdict(claim, outcome, evidence, fit, bounds, Outcome.AGREES if within else Outcome.DIFFERS, trimmed)


def judge_all(rows: Mapping[str, Sequence[Mapping[str, float]]], claims: Sequence[Claim] = LEADER_STEP_CLAIMS) -> list[Verdict]:
    """Verdicts from rows of metrics by configuration (each row has "N" and the claims' metrics)."""
    verdicts = []
    for claim in claims:
        members = sorted(rows.get(claim.configuration, ()), key=lambda r: r["N"])
        values = [math.nan if r.get(claim.metric) is None else float(r[claim.metric]) for r in members]
        verdicts.append(judge(claim, [r["N"] for r in members], values))
    return verdicts
