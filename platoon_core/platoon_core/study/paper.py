"""The paper's claims, judged in one study: what ``sweep.py --preset paper`` computes after its runs.

Everything is on the paper's continuous-time model (r = a = m = 1, zero spacing and initial states):

* the leader's step, measured exactly (:mod:`platoon_core.study.exact`) at :data:`STEP_LENGTHS`, no bag;
* the momentum-parallel worst-case input, integrated by DOP853 and recorded as bags by the sweep
  (:func:`worst_case_points`), with the bound and the exact worst case (the Gramian) beside it;
* the theory: σ_min, N_stab in exact arithmetic, the N = 2 lemma;

and the sampled-data platoon the network runs, against that model at several dt. The result is one
JSON-ready dict (``docs/figures/scaling.json``); :mod:`platoon_core.study.paper_report` renders it.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from platoon_core.model import theory
from platoon_core.model.hurwitz import is_stable_string
from platoon_core.model.params import PlatoonParams
from platoon_core.model.spec import parse_spec
from platoon_core.model.trajectory import Trajectory
from platoon_core.run.config import RunConfig
from platoon_core.run.simulate import Model, simulate_sampled
from platoon_core.scenarios import DISTURBANCE_KINDS
from platoon_core.study import claims, exact
from platoon_core.study.analysis import DEFAULT_THRESHOLD, scenario
from platoon_core.study.claims import CONFIGURATIONS, Claim, Law, Outcome, Verdict
from platoon_core.study.scaling import Fit, fit_power

#: Lengths of the exact leader-step study (the paper's N = 10 ... 150, more densely).
STEP_LENGTHS = (10, 15, 20, 30, 40, 60, 80, 110, 150)
#: The sampling period of the step's metrics (the grid its maxima and convergence time are taken on) [s].
STEP_DT = 0.1
#: The sampled-data platoon against the continuous model: at this length, these periods.
GAP_LENGTH = 10
GAP_PERIODS = (0.2, 0.1, 0.05, 0.02, 0.01, 0.005)
#: The worst-case input (the paper's Fig. 4): T_f in [200, 10000] s, N = 25 ... 200.
WORST_DURATIONS = (200, 300, 500, 700, 1000, 1400, 2000, 5000, 10000)
WORST_LENGTHS = (25, 35, 50, 70, 100, 140, 200)
#: SPAV's curves come closest to the bound beyond N = 200 for every T_f >= 500 s: followed further, to see where.
SPAV_LENGTHS = (*WORST_LENGTHS, 280, 400, 560, 800)
#: Samples of H over a worst-case run (1.2 T_f): H is smooth there; sampling every 2 s instead of 0.25 s moves
#: H_max by 3e-8 (SPSV, N = 25, T_f = 10000), so each run keeps 1200 samples whatever its T_f.
WORST_SAMPLES_PER_TF = 1000
#: The greedy input's start from rest, drawn from these seeds (seeded=1), against the uniform 1/sqrt(N), at every
#: (N, T_f) of the grid above.
SEEDS = (1, 2, 3)
#: The time-response figure: N = 150, as the paper's Fig. 5.
RESPONSE_LENGTH, RESPONSE_DURATION, RESPONSE_DT = 150, 600.0, 0.1
#: σ_min's figure: the paper's values of hp, up to N = 10^4.
SIGMA_HP = (0.0, 0.001, 0.1, 0.5, 1.0)
SIGMA_LENGTHS = tuple(int(n) for n in np.unique(np.round(np.geomspace(2, 10_000, 40))))
#: APAV's σ_min(E (B + hp|B|) R Bᵀ) is dense (E is graded): up to this N.
SCALED_LENGTHS = (5, 10, 15, 20, 25, 30, 40, 50, 60)
#: The N_stab map: hp in [0, 2], hd in [0, 4] on this many points per axis; N_stab > MAP_N_MAX - 1 is "stable".
MAP_GRID, MAP_N_MAX = 81, 11

Map = Callable[[Callable[[Any], Any], Iterable[Any]], Iterable[Any]]
Json = dict[str, Any]


def params_of(configuration: str, N: int) -> PlatoonParams:
    hp, hd = CONFIGURATIONS[configuration]
    return PlatoonParams.create(N, hp, hd, warn=False)


@dataclasses.dataclass(frozen=True)
class WorstRun:
    """One run of the paper's worst-case input: a configuration, N, the input's duration T_f and its start."""

    configuration: str
    N: int
    tf: float
    seeded: bool = False
    seed: int = 0

    @property
    def disturbance(self) -> str:
        return worst_spec(self.tf, self.seeded)

    @property
    def dt(self) -> float:
        return self.tf / WORST_SAMPLES_PER_TF

    @property
    def duration(self) -> float:
        return 1.2 * self.tf  # H peaks by T_f (it cannot grow once the input stops) and is seen falling after it


def worst_spec(tf: float, seeded: bool = False) -> str:
    return f"worst:tf={tf:g},seeded={int(seeded)}"


def worst_case_runs() -> list[WorstRun]:
    """Every worst-case run the preset records: SPSV and SPAV for each T_f and N, and from seeded starts."""
    runs = []
    for name, lengths in (("SPSV", WORST_LENGTHS), ("SPAV", SPAV_LENGTHS)):
        runs += [WorstRun(name, N, tf) for tf in WORST_DURATIONS for N in lengths]
        runs += [WorstRun(name, N, tf, True, seed) for tf in WORST_DURATIONS for N in WORST_LENGTHS for seed in SEEDS]
    return runs


# --- the leader's step, exactly ---------------------------------------------------------------------------


def _step_row(job: tuple[str, int, str, float, float]) -> Json:
    name, N, model, dt, threshold = job
    metrics = exact.step_metrics(params_of(name, N), Model(model), dt, threshold=threshold)
    return {"configuration": name, "N": N, "model": model, "dt": dt, **dataclasses.asdict(metrics)}


def _verdict_json(verdict: Verdict) -> Json:
    fit = verdict.fit
    return {
        "claim": verdict.claim.text,
        "configuration": verdict.claim.configuration,
        "metric": verdict.claim.metric,
        "law": str(verdict.claim.law),
        "outcome": str(verdict.outcome),
        "evidence": verdict.evidence,
        "fit": None if fit is None else _fit_json(fit),
        "line": verdict.claim.line or None,
        "line_ratio": None if verdict.line_ratio is None else list(verdict.line_ratio),
        "line_outcome": None if verdict.line_outcome is None else str(verdict.line_outcome),
        "trimmed": None
        if verdict.trimmed is None
        else {"from_N": verdict.trimmed[0], "outcome": str(verdict.trimmed[1]), "evidence": verdict.trimmed[2]},
    }


def _fit_json(fit: Fit) -> Json:
    return {
        "model": fit.model,
        "coefficient": fit.coefficient,
        "exponent": fit.exponent,
        "interval": list(fit.interval),
        "points": fit.points,
    }


def _by_configuration(rows: Sequence[Json]) -> dict[str, list[Json]]:
    grouped: dict[str, list[Json]] = {}
    for row in rows:
        grouped.setdefault(row["configuration"], []).append(row)
    return grouped


def leader_step(run: Map, lengths: Sequence[int] = STEP_LENGTHS, threshold: float = DEFAULT_THRESHOLD) -> Json:
    """The step's metrics at every length, exactly, and the verdict on each of the paper's step claims."""
    jobs = [(name, N, str(Model.CONTINUOUS), STEP_DT, threshold) for name in CONFIGURATIONS for N in lengths]
    rows = list(run(_step_row, sorted(jobs, key=lambda job: -job[1])))  # the longest first: the pool ends together
    rows.sort(key=lambda r: (list(CONFIGURATIONS).index(r["configuration"]), r["N"]))
    verdicts = claims.judge_all(_by_configuration(rows))
    checks = [
        _spav_overshoot_below_spsv(rows),
        _spav_faster_than_spsv(rows),
        apav_peak_states(rows),
        apav_faster(rows),
        spav_similar_to_apav(rows),
        spav_best(rows),
    ]
    return {"threshold": threshold, "dt": STEP_DT, "rows": rows, "verdicts": [_verdict_json(v) for v in verdicts], "checks": checks}


def _check(claim: str, outcome: Outcome, evidence: str) -> Json:
    return {"claim": claim, "outcome": str(outcome), "evidence": evidence}


def _at(rows: Sequence[Json], configuration: str, key: str) -> dict[int, float]:
    return {r["N"]: r[key] for r in rows if r["configuration"] == configuration}


def at_each(claim: str, where: Sequence[str], holds: Sequence[bool], values: str) -> Json:
    """A claim judged at each of ``where`` (lengths, durations): it agrees where it holds at all, differs where at
    none, and is "sensitive" in between, with the places where it holds (the paper does not say where it means)."""
    kept = [w for w, ok in zip(where, holds, strict=True) if ok]
    outcome = Outcome.AGREES if len(kept) == len(where) else Outcome.SENSITIVE if kept else Outcome.DIFFERS
    said = "at all of them" if outcome == Outcome.AGREES else "at none of them" if not kept else "for " + ", ".join(kept) + " only"
    return _check(claim, outcome, f"{values}; holds {said}")


def _ratios(over: Mapping[int, float], under: Mapping[int, float]) -> tuple[list[int], list[float], str]:
    lengths = sorted(over)
    ratios = [over[N] / under[N] for N in lengths]
    return lengths, ratios, ", ".join(f"{r:.3g} (N = {N})" for N, r in zip(lengths, ratios, strict=True))


def _spav_faster_than_spsv(rows: Sequence[Json]) -> Json:
    """ "SPAV has shorter convergence time ... than SPSV" (said of N = 150's responses; judged at each N)."""
    lengths, ratios, per_N = _ratios(_at(rows, "SPSV", "convergence_time"), _at(rows, "SPAV", "convergence_time"))
    return at_each(
        "SPAV converges faster than SPSV", [f"N = {N}" for N in lengths], [r > 1 for r in ratios], f"SPSV / SPAV convergence time {per_N}"
    )


def spav_similar_to_apav(rows: Sequence[Json]) -> Json:
    """ "SPAV has similar convergence time as APAV", within the verdicts' factor 1.5 at each N. The same paragraph's
    "about 4 times faster" cannot hold at an N where this does."""
    lengths, ratios, per_N = _ratios(_at(rows, "SPAV", "convergence_time"), _at(rows, "APAV", "convergence_time"))
    similar = [1 / claims.CONSTANT_FACTOR <= r <= claims.CONSTANT_FACTOR for r in ratios]
    values = f"SPAV / APAV convergence time {per_N} (similar: within a factor {claims.CONSTANT_FACTOR:g})"
    return at_each("SPAV has a similar convergence time as APAV", [f"N = {N}" for N in lengths], similar, values)


#: "SPAV performs the best in all cases. The only exception is the convergence time": the step's other metrics.
BEST_METRICS = ("max_spacing_error", "max_control_effort", "total_error")
#: A tie within this relative margin counts as best (SPSV's and SPAV's control effort are "the same value").
TIE = 1e-9


def spav_best(rows: Sequence[Json]) -> Json:
    """SPAV at most the others' value of every metric but the convergence time, at every N: "all cases" differs where
    a metric is not SPAV's best at any N, and is "sensitive" where a metric fails at some lengths only."""
    lengths = sorted(_at(rows, "SPAV", "total_error"))
    failing, nowhere = [], False
    for metric in BEST_METRICS:
        spav = _at(rows, "SPAV", metric)
        others = [_at(rows, name, metric) for name in CONFIGURATIONS if name != "SPAV"]
        worse = [N for N in lengths if spav[N] > min(o[N] for o in others) * (1 + TIE)]
        if worse:
            failing.append(f"{claims.METRIC_NAMES[metric]} not at N = " + ", ".join(map(str, worse)))
            nowhere |= len(worse) == len(lengths)
    outcome = Outcome.AGREES if not failing else Outcome.DIFFERS if nowhere else Outcome.SENSITIVE
    evidence = "SPAV's value at most SPSV's and APAV's at every N" + (f" but: {'; '.join(failing)}" if failing else "")
    return _check("SPAV performs the best in all cases except convergence time", outcome, evidence)


def _spav_overshoot_below_spsv(rows: Sequence[Json]) -> Json:
    spsv, spav = _at(rows, "SPSV", "max_spacing_error"), _at(rows, "SPAV", "max_spacing_error")
    lower = all(spav[N] < spsv[N] for N in spsv)
    ratio = max(spav[N] / spsv[N] for N in spsv)
    return _check("SPAV overshoot lower than SPSV's", Outcome.AGREES if lower else Outcome.DIFFERS, f"SPAV / SPSV at most {ratio:.3g}")


def apav_peak_states(rows: Sequence[Json]) -> Json:
    """ "during the transient the states of some vehicles reached up to the order of 10^6" (APAV, N = 150).

    "States" reads two ways: the errors the law acts on (Δ and v − v₀), or what the paper's Fig. 5d plots, each
    vehicle's position error from where the leader puts it ("Pos. error") beside its speed error. Both are judged
    (the order: log10 rounded); the verdict is theirs where they agree, and "sensitive" where they do not.
    """
    largest = max((r for r in rows if r["configuration"] == "APAV"), key=lambda r: r["N"])
    readings = {
        "Δ and v − v₀": max(largest["max_spacing_error"], largest["max_speed_error"]),
        "position error and v − v₀ (Fig. 5d)": max(largest["max_position_error"], largest["max_speed_error"]),
    }
    orders = {reading: round(math.log10(peak)) for reading, peak in readings.items()}
    judged = {Outcome.AGREES if order == 6 else Outcome.DIFFERS for order in orders.values()}
    outcome = judged.pop() if len(judged) == 1 else Outcome.SENSITIVE
    evidence = (
        f"max Δ = {largest['max_spacing_error']:.3g} m, max |v − v₀| = {largest['max_speed_error']:.3g} m/s, "
        f"max position error = {largest['max_position_error']:.3g} m; "
        + "; ".join(f"{reading}: order 10^{order}" for reading, order in orders.items())
    )
    return _check(f"APAV states of the order of 10^6 at N = {largest['N']}", outcome, evidence)


def apav_faster(rows: Sequence[Json]) -> Json:
    """ "APAV achieved about 4 times faster transient" (than SPAV: the one exception to SPAV being best), judged at
    each N: "about 4" is within the verdicts' factor 1.5 of 4; where it holds on part of the range only, "sensitive"
    (the paper does not say at which N), with the range where it holds."""
    lengths, ratios, per_N = _ratios(_at(rows, "SPAV", "convergence_time"), _at(rows, "APAV", "convergence_time"))
    holds = [N for N, r in zip(lengths, ratios, strict=True) if 4 / claims.CONSTANT_FACTOR <= r <= 4 * claims.CONSTANT_FACTOR]
    where = f"; about 4 (within {4 / claims.CONSTANT_FACTOR:.3g}–{4 * claims.CONSTANT_FACTOR:.3g}) for N = " + ", ".join(map(str, holds))
    evidence = f"SPAV / APAV convergence time {per_N}" + (where if holds else "; about 4 at no N")
    outcome = Outcome.AGREES if len(holds) == len(lengths) else Outcome.SENSITIVE if holds else Outcome.DIFFERS
    return _check("APAV converges about 4 times faster than SPAV", outcome, evidence)


# --- the sampled-data platoon against the continuous model ------------------------------------------------

GAP_METRICS = ("total_error", "convergence_time", "max_spacing_error")


def sampled_gap(run: Map, N: int = GAP_LENGTH, periods: Sequence[float] = GAP_PERIODS) -> Json:
    """Each step metric of the sampled-data platoon relative to the continuous one's, at each dt, and the order."""
    jobs = [(name, N, str(model), dt, DEFAULT_THRESHOLD) for name in CONFIGURATIONS for dt in periods for model in Model]
    results = {(r["configuration"], r["model"], r["dt"]): r for r in run(_step_row, jobs)}
    rows, orders = [], {}
    for name in CONFIGURATIONS:
        for metric in GAP_METRICS:
            gaps = [
                results[(name, str(Model.SAMPLED), dt)][metric] / results[(name, str(Model.CONTINUOUS), dt)][metric] - 1 for dt in periods
            ]
            rows.append({"configuration": name, "metric": metric, "gaps": gaps})
            if all(g > 0 for g in gaps):
                orders[f"{name} {metric}"] = _fit_json(fit_power(np.array(periods), np.array(gaps)))
    return {"N": N, "periods": list(periods), "rows": rows, "orders": orders}


# --- the worst-case input ----------------------------------------------------------------------------------

#: Fig. 4: "On the curve for each T_f, consider the point which is the closest to the bound ... [it] scales
#: quadratically with N" (SPSV), linearly (SPAV). Beside it, informational (the paper claims nothing of it): the
#: envelope, the largest H_max over T_f at each N.
CLOSEST, ENVELOPE = "H_max where each T_f's curve comes closest to the bound", "H_max over all T_f (envelope)"
WORST_CASE_CLAIMS = (
    Claim("SPSV", "h_max", Law.QUADRATIC, subject=CLOSEST),
    Claim("SPAV", "h_max", Law.LINEAR, subject=CLOSEST),
    Claim("SPSV", "h_max", Law.QUADRATIC, subject=ENVELOPE),
    Claim("SPAV", "h_max", Law.LINEAR, subject=ENVELOPE),
)


def worst_options(row: Mapping[str, Any]) -> dict[str, float] | None:
    """tf and seeded of a run of the worst-case input (from its recorded scenario), or None for another run."""
    disturbance = str(row["scenario"]).split(" / ")[-1]
    if not disturbance.startswith("worst:"):
        return None
    return parse_spec("disturbance", disturbance, DISTURBANCE_KINDS).options


def configuration_of(row: Mapping[str, Any]) -> str | None:
    return next((name for name, gains in CONFIGURATIONS.items() if gains == (row["hp"], row["hd"])), None)


def worst_case(
    runs: Sequence[Mapping[str, Any]], run: Map, bound_scan: Sequence[int] | None = None, apav_bound_scan: Sequence[int] | None = None
) -> Json:
    """The paper's input run for every T_f and N: its H_max, the bound, the exact worst case, and the verdicts; the
    bound checked against the exact worst case at ``bound_scan`` (:data:`BOUND_SCAN`) and, for APAV's,
    ``apav_bound_scan`` (:data:`APAV_BOUND_SCAN`)."""
    curves: list[Json] = []
    seeded: list[Json] = []
    for row in runs:
        options, name = worst_options(row), configuration_of(row)
        if options is None or name is None:
            continue
        entry = {"configuration": name, "N": row["N"], "tf": options["tf"], "h_max": row["h_max"], "bound": row["energy_bound"]}
        entry["status"] = row["status"]
        (seeded if options["seeded"] else curves).append(entry)
    curves.sort(key=lambda e: (e["configuration"], e["tf"], e["N"]))
    names = sorted({e["configuration"] for e in curves}, key=list(CONFIGURATIONS).index)
    envelope: dict[str, list[Json]] = {}
    closest: list[Json] = []
    for name in names:
        mine = [e for e in curves if e["configuration"] == name]
        lengths = sorted({e["N"] for e in mine})
        envelope[name] = [{"N": N, "h_max": max(e["h_max"] for e in mine if e["N"] == N)} for N in lengths]
        for tf in sorted({e["tf"] for e in mine}):
            nearest = max((e for e in mine if e["tf"] == tf), key=lambda e: e["h_max"] / e["bound"])
            inside = lengths[0] < nearest["N"] < lengths[-1]  # at an end of the range, the closest point may lie beyond it
            closest.append({**nearest, "ratio": nearest["h_max"] / nearest["bound"], "resolved": inside})
    verdicts = []
    for claim in (c for c in WORST_CASE_CLAIMS if c.configuration in envelope):
        if claim.subject == ENVELOPE:
            rows = envelope[claim.configuration]
        else:  # one point per T_f, where the range of N resolves it (several T_f can share one)
            rows = [c for c in closest if c["configuration"] == claim.configuration and c["resolved"]]
        verdict = _verdict_json(claims.judge(claim, [r["N"] for r in rows], [r["h_max"] for r in rows]))
        if claim.subject == ENVELOPE:
            verdict |= {"outcome": str(Outcome.INFORMATIONAL), "evidence": f"{verdict['evidence']} (measured, not claimed)"}
        else:  # near the bound, a fit repeats the bound's own growth: each point's ratio to it shows how near
            near = ", ".join(f"{r['ratio']:.2f} (N = {r['N']})" for r in sorted(rows, key=lambda r: r["N"]))
            verdict["evidence"] += f"; H_max / bound at the points fitted: {near}"
        verdicts.append(verdict)
    # the exact worst case once for every length either use needs: the curves' and the bound's scan
    run_lengths = {(e["configuration"], e["N"]) for e in curves}
    scans = {**{name: bound_scan or BOUND_SCAN for name in names}, "APAV": apav_bound_scan or APAV_BOUND_SCAN}
    exact_jobs = sorted(run_lengths | {(name, N) for name, scan in scans.items() for N in scan}, key=lambda job: -job[1])  # longest first
    gains = {(e["configuration"], e["N"]): e for e in run(_exact_worst, exact_jobs)}
    exact_rows = [gains[job] for job in sorted(run_lengths)]
    held = [e for e in curves if e["h_max"] <= e["bound"]]
    checks = [
        _check(
            "the paper's input stays below the bound H(0) + ‖d‖²/(2σ_min)",
            Outcome.AGREES if len(held) == len(curves) else Outcome.DIFFERS,
            f"{len(held)} of {len(curves)} runs below it; H_max / bound at most {max(e['h_max'] / e['bound'] for e in curves):.3g}",
        ),
        _spav_far_lower(curves),
        *longer_input(curves),
        *(_bound_for_every_input(name, {N: gains[(name, N)] for N in scan}) for name, scan in scans.items()),
        *(worst_case_growth(name, [e for e in exact_rows if e["configuration"] == name]) for name in names),
    ]
    spread = _seed_spread(seeded, curves)
    return {
        "curves": curves,
        "envelope": envelope,
        "closest": closest,
        "exact": exact_rows,
        "verdicts": verdicts,
        "checks": checks,
        "seeds": spread,
        "seed_range": seed_range(spread),
    }


def _exact_worst(job: tuple[str, int]) -> Json:
    name, N = job
    params = params_of(name, N)
    gain = theory.worst_case_gain(params).gain
    return {
        "configuration": name,
        "N": N,
        "gain": gain,
        "bound": theory.energy_bound(params),
        "corrected": 1 / (4 * theory.dissipation_rate(params)),
    }


def _spav_far_lower(curves: Sequence[Json]) -> Json:
    spsv = {(e["N"], e["tf"]): e["h_max"] for e in curves if e["configuration"] == "SPSV"}
    ratios = [e["h_max"] / spsv[(e["N"], e["tf"])] for e in curves if e["configuration"] == "SPAV" and (e["N"], e["tf"]) in spsv]
    if not ratios:
        return _check("H_max much smaller for SPAV than for SPSV", Outcome.INSUFFICIENT, "no pair of runs")
    outcome = Outcome.AGREES if max(ratios) < 1 else Outcome.DIFFERS
    return _check(
        "H_max much smaller for SPAV than for SPSV", outcome, f"SPAV / SPSV {min(ratios):.3g} to {max(ratios):.3g} at equal N and T_f"
    )


def longer_input(curves: Sequence[Json], name: str = "SPSV") -> list[Json]:
    """Fig. 4a (SPSV): "the longer the duration T_f is chosen, the lower the value for low N and the higher the
    maximal value of H become", judged for each T_f against the next shorter one (at the shortest N; over N)."""
    mine = [e for e in curves if e["configuration"] == name]
    durations = sorted({e["tf"] for e in mine})
    if len(durations) < 2:
        return []
    shortest = min(e["N"] for e in mine)
    low = {e["tf"]: e["h_max"] for e in mine if e["N"] == shortest}
    peak = {tf: max(e["h_max"] for e in mine if e["tf"] == tf) for tf in durations}
    pairs = list(itertools.pairwise(durations))
    where = [f"T_f = {shorter:g} → {longer:g} s" for shorter, longer in pairs]

    def values(of: Mapping[float, float]) -> str:
        return ", ".join(f"{of[tf]:.4g} (T_f = {tf:g} s)" for tf in durations)

    return [
        at_each(
            f"{name}: a longer T_f gives a lower H_max at low N",
            where,
            [low[b] < low[a] for a, b in pairs],
            f"H_max at N = {shortest}: {values(low)}",
        ),
        at_each(
            f"{name}: a longer T_f gives a higher maximum of H",
            where,
            [peak[b] > peak[a] for a, b in pairs],
            f"largest H_max over N: {values(peak)}",
        ),
    ]


#: Theorem 5's growth of the worst-case energy: SPSV at most N², SPAV at most N.
THEOREM_5_EXPONENTS = {"SPSV": 2, "SPAV": 1}


def worst_case_growth(name: str, exact_rows: Sequence[Json]) -> Json:
    """Theorem 5: H(t) ≤ H(0) + ‖d‖² N^k / c, judged on the exact worst case of a unit-energy input (the Gramian) by
    its local exponent between each two lengths: at most k (within the verdicts' margin) where the theorem holds."""
    bound = THEOREM_5_EXPONENTS[name]
    ordered = sorted((e["N"], e["gain"]) for e in exact_rows)
    pairs = list(itertools.pairwise(ordered))
    slopes = [math.log(g2 / g1) / math.log(n2 / n1) for (n1, g1), (n2, g2) in pairs]
    where = [f"N = {n1}–{n2}" for (n1, _), (n2, _) in pairs]
    values = "local exponents of the exact worst case " + ", ".join(f"{k:.3g} ({w})" for k, w in zip(slopes, where, strict=True))
    holds = [k <= bound + claims.EXPONENT_MARGIN for k in slopes]
    law = {1: "linearly", 2: "quadratically"}[bound]
    return at_each(f"{name}: the worst-case energy grows at most {law} in N (Theorem 5)", where, holds, values)


#: The lengths at which the exact worst case is compared with the bound: every N to 100, then every 10 to 200.
BOUND_SCAN = (*range(1, 101), *range(110, 201, 10))
#: APAV's bound (Theorem 3(ii), on H_Δ with σ_min(E (B + hp|B|) R Bᵀ)) as far as SCALED_LENGTHS: beyond, E's
#: smallest entries, ((1 − hd)/(1 + hd))^(N−1), take σ_min below what a dense SVD resolves.
APAV_BOUND_SCAN = tuple(range(1, SCALED_LENGTHS[-1] + 1))


def _bound_for_every_input(name: str, gains: Mapping[int, Json]) -> Json:
    """Theorem: H ≤ H(0) + ‖d‖²/(2σ_min) for every input (H_Δ and σ_min(E ...) where hd > 0, Theorem 3(ii)); the
    exact worst case (Gramian, by N) is the test."""
    lengths = sorted(gains)
    ratios = {N: gains[N]["gain"] / gains[N]["bound"] for N in lengths}
    claim = f"{name}: the energy bound holds for every unit-energy input" + (" (on H_Δ, Theorem 3(ii))" if CONFIGURATIONS[name][1] else "")
    failing = [k for k, N in enumerate(lengths) if ratios[N] > 1]
    if not failing:
        last = gains[lengths[-1]]
        evidence = (
            f"exact worst case / bound at most {max(ratios.values()):.3g} for N = {lengths[0]} to {lengths[-1]} "
            f"(at N = {lengths[-1]}: {last['gain']:.4g} against {last['bound']:.4g})"
        )
        return _check(claim, Outcome.AGREES, evidence)
    first = lengths[failing[0]]
    before = f"; {ratios[lengths[failing[0] - 1]]:.4f} at N = {lengths[failing[0] - 1]}" if failing[0] else ""
    evidence = f"the exact worst case exceeds it from N = {first} ({ratios[first]:.4f} × the bound{before})"
    return _check(claim, Outcome.DIFFERS, evidence)


def _seed_spread(seeded: Sequence[Json], curves: Sequence[Json]) -> list[Json]:
    """At each (configuration, N, T_f) run from seeded starts: their H_max against the uniform start's."""
    uniform = {(e["configuration"], e["N"], e["tf"]): e["h_max"] for e in curves}
    points = sorted({(e["configuration"], e["N"], e["tf"]) for e in seeded}, key=lambda p: (list(CONFIGURATIONS).index(p[0]), p[2], p[1]))
    spread = []
    for point in points:
        values = [e["h_max"] for e in seeded if (e["configuration"], e["N"], e["tf"]) == point]
        name, N, tf = point
        spread.append(
            {
                "configuration": name,
                "N": N,
                "tf": tf,
                "uniform": uniform.get(point),
                "seeds": len(values),
                "min": min(values),
                "max": max(values),
            }
        )
    return spread


def seed_range(spread: Sequence[Json]) -> list[Json]:
    """For each configuration, how far a seeded start moves H_max from the uniform start's over the grid: at each
    point the largest |H_max / uniform − 1| of its seeds, the points where that is least and most, and at how many
    points no seeded start reaches the uniform start's H_max (there the uniform start is the more adverse)."""
    ranges = []
    for name in sorted({s["configuration"] for s in spread}, key=list(CONFIGURATIONS).index):
        mine = [s for s in spread if s["configuration"] == name and s["uniform"]]
        if not mine:
            continue
        moves = [(max(abs(s["min"] / s["uniform"] - 1), abs(s["max"] / s["uniform"] - 1)), s["N"], s["tf"]) for s in mine]
        (least, *least_at), (most, *most_at) = min(moves), max(moves)
        ranges.append(
            {
                "configuration": name,
                "points": len(moves),
                "least": least,
                "least_at": least_at,
                "most": most,
                "most_at": most_at,
                "median": float(np.median([m[0] for m in moves])),
                "uniform_higher": sum(s["max"] < s["uniform"] for s in mine),
            }
        )
    return ranges


# --- the theory --------------------------------------------------------------------------------------------

SIGMA_CLAIMS = (
    Claim("SPSV", "inverse_sigma_min", Law.QUADRATIC),
    Claim("SPAV", "inverse_sigma_min", Law.LINEAR),
    Claim("APAV", "inverse_sigma_min", Law.EXPONENTIAL),
)


def _sigma(job: tuple[float, int]) -> float:
    hp, N = job
    return theory.sigma_min(PlatoonParams.create(N, hp, 0.0, warn=False))


def _local_slope(hp: float, N: int) -> float:
    """d log σ_min / d log N at N (from N and 1.05 N, or N + 1)."""
    M = max(N + 1, round(1.05 * N))
    return math.log(_sigma((hp, M)) / _sigma((hp, N))) / math.log(M / N)


#: The discussion: "the case hp = hd = 1 corresponds to the predecessor following (PF) case, for which Seiler et al.
#: proved that the H∞ norm grows exponentially ... generalised to 0 ≤ hp = hd ≤ 1. However, these popular choices are
#: clearly outperformed by case A" (hp > 0, hd = 0). Judged on the H∞ norm from d to Δ (theory.hinf_norm), at:
HINF_LENGTHS = (5, 10, 15, 20, 25, 30, 40)
#: Region D of the paper's Fig. 1 (hd ≥ 1, hd ≤ hp, inside the map's hp ≤ 2): on its edges and inside it.
REGION_D_PROBES = ((1.2, 1.1), (1.5, 1.0), (2.0, 1.5), (2.0, 2.0))
HINF_EQUAL = (0.5, 1.0)  # hp = hd


def sigma_study(run: Map, hinf_lengths: Sequence[int] = HINF_LENGTHS) -> Json:
    """σ_min((B + hp|B|) R Bᵀ) for the paper's hp up to N = 10^4, APAV's σ_min(E ...), the claims on them, and the
    discussion's on the H∞ norm at ``hinf_lengths``."""
    jobs = [(hp, N) for hp in SIGMA_HP for N in SIGMA_LENGTHS]
    values = dict(zip(jobs, run(_sigma, jobs)))
    curves = [{"hp": hp, "N": list(SIGMA_LENGTHS), "sigma_min": [values[(hp, N)] for N in SIGMA_LENGTHS]} for hp in SIGMA_HP]
    scaled = [theory.sigma_min_scaled(params_of("APAV", N)) for N in SCALED_LENGTHS]
    tail = [N for N in SIGMA_LENGTHS if N >= 10]
    rows = {
        "SPSV": [{"N": N, "inverse_sigma_min": 1 / values[(0.0, N)]} for N in tail],
        "SPAV": [{"N": N, "inverse_sigma_min": 1 / values[(0.5, N)]} for N in tail],
        "APAV": [{"N": N, "inverse_sigma_min": 1 / s} for N, s in zip(SCALED_LENGTHS, scaled)],
    }
    verdicts = [_verdict_json(v) for v in claims.judge_all(rows, SIGMA_CLAIMS)]
    onset = []
    for hp in (h for h in SIGMA_HP if 0 < h < 1):
        paper = max(2, math.ceil(1 / (4 * hp)))
        slope = _local_slope(hp, paper)
        linear_from = next(N for N in _doubling(paper) if abs(_local_slope(hp, N) + 1) <= 0.1)
        onset.append(
            {"hp": hp, "paper_onset": paper, "slope_there": slope, "linear_from": linear_from, "linear_from_times_hp": linear_from * hp}
        )
    worst = min(onset, key=lambda o: o["slope_there"])
    onset_check = _check(
        "σ_min scales as 1/N from N ≥ 1/(4hp) on",
        Outcome.AGREES if all(abs(o["slope_there"] + 1) <= 0.1 for o in onset) else Outcome.DIFFERS,
        f"local slope at N = 1/(4hp): {worst['slope_there']:.2f} (hp = {worst['hp']:g}); within 0.1 of −1 only from "
        + ", ".join(f"N ≈ {o['linear_from']} (hp = {o['hp']:g})" for o in onset),
    )
    return {
        "curves": curves,
        "scaled": {"N": list(SCALED_LENGTHS), "sigma_min": scaled},
        "verdicts": verdicts,
        "onset": onset,
        "checks": [
            onset_check,
            sigma_grows_with_hp(curves),
            lemma_lower_bound(curves),
            passivity(),
            *predecessor_following(run, hinf_lengths),
        ],
    }


def _hinf(job: tuple[float, float, int]) -> float:
    hp, hd, N = job
    return theory.hinf_norm(PlatoonParams.create(N, hp, hd, warn=False))[0]


def predecessor_following(run: Map, lengths: Sequence[int] = HINF_LENGTHS) -> list[Json]:
    """The discussion's hp = hd claims: exponential growth of the H∞ norm, and SPAV (hp = 0.5, hd = 0) below it;
    and the conjecture for region D (hd ≥ 1, hd ≤ hp), on the same norm at :data:`REGION_D_PROBES`."""
    gains = [(h, h) for h in HINF_EQUAL] + [CONFIGURATIONS["SPAV"], *REGION_D_PROBES]
    jobs = sorted(((hp, hd, N) for hp, hd in gains for N in lengths), key=lambda job: -job[2])  # the longest first
    norms = dict(zip(jobs, run(_hinf, jobs), strict=True))
    checks = []
    for h in HINF_EQUAL:
        claim = Claim(f"hp = hd = {h:g}", "hinf", Law.EXPONENTIAL, subject="H∞ norm from d to Δ")
        verdict = claims.judge(claim, lengths, [norms[(h, h, N)] for N in lengths])
        checks.append(_check(claim.text, verdict.outcome, verdict.evidence))
    spav = [norms[(*CONFIGURATIONS["SPAV"], N)] for N in lengths]
    lowest = [min(norms[(h, h, N)] for h in HINF_EQUAL) for N in lengths]
    values = "H∞ norm SPAV / the lowest of hp = hd = " + ", ".join(f"{h:g}" for h in HINF_EQUAL) + ": "
    values += ", ".join(f"{a / b:.3g} (N = {N})" for a, b, N in zip(spav, lowest, lengths, strict=True))
    below = [a < b for a, b in zip(spav, lowest, strict=True)]
    checks.append(at_each("hp > 0, hd = 0 (SPAV) outperforms hp = hd", [f"N = {N}" for N in lengths], below, values))
    checks.append(region_d({probe: [norms[(*probe, N)] for N in lengths] for probe in REGION_D_PROBES}, lengths))
    return checks


def region_d(norms: Mapping[tuple[float, float], Sequence[float]], lengths: Sequence[int]) -> Json:
    """ "We conjecture, based on numerical simulations, that the same exponential scaling occurs also in the region
    D": each probe's H∞ norm from d to Δ judged as exponential in N; agrees where every probe does."""
    verdicts = {
        probe: claims.judge(Claim(f"hp = {probe[0]:g}, hd = {probe[1]:g}", "hinf", Law.EXPONENTIAL), lengths, values)
        for probe, values in norms.items()
    }
    outcomes = {v.outcome for v in verdicts.values()}
    outcome = outcomes.pop() if len(outcomes) == 1 else Outcome.DIFFERS if Outcome.DIFFERS in outcomes else Outcome.SENSITIVE
    evidence = f"H∞ norm from d to Δ over N = {lengths[0]}–{lengths[-1]}: " + "; ".join(
        f"(hp, hd) = ({hp:g}, {hd:g}): {v.evidence} ({v.outcome})" for (hp, hd), v in verdicts.items()
    )
    return _check("conjecture: exponential scaling in region D (hd ≥ 1, hd ≤ hp)", outcome, evidence)


def sigma_grows_with_hp(curves: Sequence[Json]) -> Json:
    """The remark after Lemma 2: σ_min increases with hp ("mathematically true"), at every N of the curves."""
    ordered = sorted(curves, key=lambda c: c["hp"])
    lengths = ordered[0]["N"]
    holds = [all(a["sigma_min"][k] < b["sigma_min"][k] for a, b in itertools.pairwise(ordered)) for k in range(len(lengths))]
    hps = ", ".join(f"{c['hp']:g}" for c in ordered)
    values = f"σ_min at hp = {hps}, N = {lengths[0]} to {lengths[-1]}"
    return at_each("σ_min increases with hp", [f"N = {N}" for N in lengths], holds, values)


def lemma_lower_bound(curves: Sequence[Json]) -> Json:
    """Lemma 1: σ_min ≥ r √(1/(16N⁴) + hp² γ/N²), γ = min(1, 1/hp) (theory.sigma_min_lower_bound), at every hp and
    N of the curves."""
    ratios = [
        (sigma / theory.sigma_min_lower_bound(PlatoonParams.create(N, curve["hp"], 0.0, warn=False)), curve["hp"], N)
        for curve in curves
        for N, sigma in zip(curve["N"], curve["sigma_min"], strict=True)
    ]
    low, hp, N = min(ratios)
    below = sum(r < 1 for r, _, _ in ratios)
    outcome = Outcome.AGREES if not below else Outcome.DIFFERS
    evidence = f"σ_min / the bound at least {low:.3g} (hp = {hp:g}, N = {N}); {below} of {len(ratios)} points below it"
    return _check("Lemma 1: σ_min ≥ √(1/(16N⁴) + hp²γ/N²)", outcome, evidence)


#: The lengths at which Theorem 1's condition is checked.
PASSIVITY_LENGTHS = tuple(N for N in SIGMA_LENGTHS if N <= 1000)


def passivity(lengths: Sequence[int] = PASSIVITY_LENGTHS) -> Json:
    """Theorem 1 (i) and (ii) for SPSV and SPAV rest on dH/dt = −yᵀ L_v y + yᵀ d with the velocity coupling's
    symmetric part positive definite: then the string is passive from d to y = ∇_p H with storage H, and without d
    asymptotically stable. Its smallest eigenvalue (theory.dissipation_rate), at every length."""
    rates = [
        (theory.dissipation_rate(PlatoonParams.create(N, CONFIGURATIONS[name][0], 0.0, warn=False)), name, N)
        for name in ("SPSV", "SPAV")
        for N in lengths
    ]
    low, name, N = min(rates)
    outcome = Outcome.AGREES if low > 0 else Outcome.DIFFERS
    evidence = f"λ_min of the symmetric part of L_v at least {low:.3g} ({name}, N = {N}) over N = {lengths[0]} to {lengths[-1]}"
    return _check("Theorem 1: SPSV and SPAV are passive and, without d, asymptotically stable", outcome, evidence)


def _doubling(start: int) -> Iterable[int]:
    """start, then up by about 1.2× at a time (the N at which 1/N is reached, to within 20 %)."""
    N = start
    while True:
        yield N
        N = max(N + 1, round(N * 1.2))


#: Probes of the conjecture beyond the map: hd = 1.9 hp at this N.
CONJECTURE_PROBE, CONJECTURE_LENGTH = 1.9, 100


def _long_string(job: tuple[float, float]) -> bool:
    return is_stable_string(CONJECTURE_LENGTH, *job)


def _map_point(job: tuple[float, float]) -> int | None:
    return theory.critical_length(job[0], job[1], MAP_N_MAX).n_stab


def stability(run: Map, grid: int = MAP_GRID, n_max: int = MAP_N_MAX) -> Json:
    """N_stab on the paper's (hp, hd) plane, exactly, and what it says of the paper's region, conjecture and lemma."""
    hps, hds = np.linspace(0, 2, grid), np.linspace(0, 4, grid)
    jobs = [(float(hp), float(hd)) for hp in hps for hd in hds]
    n_stab = list(run(_map_point, jobs))
    stable = {job for job, n in zip(jobs, n_stab) if n is None}
    paper = {(hp, hd) for hp, hd in jobs if hd <= hp + 1e-12 and hd < 1}
    twice = {(hp, hd) for hp, hd in jobs if hd <= 2 * hp + 1e-12}
    conjectured = {(hp, hd) for hp, hd in jobs if hd > hp + 1e-12}
    lemma_unstable = {(hp, hd) for hp, hd in jobs if hd >= theory.n2_instability_bounds(hp)[0] - 1e-12}
    n2_unstable = {job for job, n in zip(jobs, n_stab) if n == 1}  # N = 1 is always stable
    extra = sorted(stable - twice)
    # beyond the map: strings well above hd = hp, and long, decided in exact arithmetic
    probes = [(hp, CONJECTURE_PROBE * hp) for hp in (0.25, 0.5, 1.0)]
    long_stable = [probe for probe, ok in zip(probes, run(_long_string, probes)) if ok]
    checks = [
        _check(
            f"strings of every length are stable where hd ≤ hp and hd < 1 (on the grid, N ≤ {n_max})",
            Outcome.AGREES if paper <= stable else Outcome.DIFFERS,
            f"{len(paper & stable)} of the region's {len(paper)} points stable",
        ),
        _check(
            "conjecture: hd > hp is unstable beyond a critical N",
            Outcome.AGREES if not (conjectured & stable) else Outcome.DIFFERS,
            f"{len(conjectured & stable)} points with hd > hp stable up to N = {n_max}; the stable set is hd ≤ 2hp "
            f"({len(twice & stable)} of {len(twice)}) plus {len(extra)} just above it"
            + (f" (hd − 2hp at most {max(hd - 2 * hp for hp, hd in extra):.3g}; the margin shrinks as N grows)" if extra else "")
            + f"; stable at N = {CONJECTURE_LENGTH}: "
            + (", ".join(f"(hp, hd) = ({hp:g}, {hd:g})" for hp, hd in long_stable) or "none of the probes"),
        ),
        _check(
            "N = 2 lemma: strings of N ≥ 2 are unstable where hd ≥ its bound",
            Outcome.AGREES if lemma_unstable <= n2_unstable else Outcome.DIFFERS,
            f"N = 2 unstable at {len(n2_unstable)} grid points, the lemma's bound predicts {len(lemma_unstable)}; "
            f"{len(n2_unstable ^ lemma_unstable)} differ",
        ),
    ]
    return {"hp": hps.tolist(), "hd": hds.tolist(), "n_max": n_max, "n_stab": n_stab, "checks": checks}


# --- the network against the sampled reference -------------------------------------------------------------

#: A network run equals its sampled reference to this (the same arithmetic, in the same order).
NETWORK_TOLERANCE = 1e-9


def network_check(recorded: Sequence[tuple[RunConfig, Trajectory]]) -> Json:
    """Each network run against the sampled-data reference of its own recorded configuration."""
    rows: list[Json] = []
    for config, trajectory in recorded:
        p = config.params
        reference = simulate_sampled(p, config.leader, config.disturbance, config.dt, trajectory.num_steps)
        deviation = max(
            float(np.max(np.abs(trajectory.position - reference.position))), float(np.max(np.abs(trajectory.velocity - reference.velocity)))
        )
        rows.append(
            {
                "N": p.N,
                "hp": p.hp,
                "hd": p.hd,
                "scenario": scenario(config),
                "steps": trajectory.num_steps,
                "deviation": deviation,
            }
        )
    equal = all(r["deviation"] <= NETWORK_TOLERANCE for r in rows)
    worst = max((r["deviation"] for r in rows), default=0.0)
    check = _check(
        f"the network equals the sampled reference to {NETWORK_TOLERANCE:g}",
        Outcome.AGREES if equal and rows else Outcome.DIFFERS if rows else Outcome.INSUFFICIENT,
        f"{len(rows)} runs; largest |x − x_ref|, |v − v_ref| {worst:.3g}",
    )
    return {"rows": rows, "checks": [check]}


#: The paper's sentences that claim something no run or computation here can judge, each with the reason.
NOT_TESTABLE = (
    (
        "the first paper to prove analytically that symmetric position and asymmetric velocity coupling scale better",
        "a claim about the literature, not about platoons",
    ),
    (
        "the results should lead to a new standard: hp > 0 and hd = 0",
        "a recommendation; its grounds, SPAV against hp = hd and against SPSV, are judged in the rows above",
    ),
    (
        "claims similar to Theorem 5 can be made for more realistic vehicle models and more general topologies",
        "a future direction that names no model, topology or law to judge it on (the testbed runs others: --dynamics, "
        "--topology, theory.py string)",
    ),
)


def not_testable() -> list[Json]:
    return [_check(claim, Outcome.NOT_TESTABLE, reason) for claim, reason in NOT_TESTABLE]


def study(runs: Sequence[Mapping[str, Any]], run: Map = map) -> Json:
    """Every part, timed; ``runs`` are the metrics of the preset's bags (analysis.run_metrics), ``run`` a map."""
    results: Json = {"model": str(Model.CONTINUOUS), "timings": {}}
    parts: Mapping[str, Callable[[], Json]] = {
        "leader_step": lambda: leader_step(run),
        "sampled_gap": lambda: sampled_gap(run),
        "worst_case": lambda: worst_case(runs, run),
        "sigma_min": lambda: sigma_study(run),
        "stability": lambda: stability(run),
    }
    for name, part in parts.items():
        start = time.monotonic()
        results[name] = part()
        results["timings"][name] = round(time.monotonic() - start, 1)
    results["not_testable"] = {"checks": not_testable()}
    return results
