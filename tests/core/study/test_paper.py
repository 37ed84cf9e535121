"""The paper study: the preset's runs, each part's verdicts, and the report rendered from its JSON alone."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import pytest

from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.run.config import RunConfig
from platoon_core.run.simulate import simulate_continuous, simulate_sampled
from platoon_core.study import paper, paper_report
from platoon_core.study.analysis import run_metrics
from platoon_core.study.claims import Outcome
from platoon_core.study.sweeps import paper_points

ROOT = Path(__file__).resolve().parents[3]
COMMITTED = ROOT / "docs" / "figures" / "scaling.json"


def config(*flags: str) -> RunConfig:
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    return config_from_args(parser.parse_args(list(flags)))


def test_the_preset_records_the_paper_s_worst_case_grid_on_the_continuous_model() -> None:
    points = paper_points("reference")
    assert {p.integrator for p in points} == {paper.Model.CONTINUOUS}
    worst = [p for p in points if "worst:tf=" in " ".join(p.flags)]
    uniform = [p for p in worst if "seeded=0" in " ".join(p.flags)]
    assert len(uniform) == len(paper.WORST_DURATIONS) * (len(paper.WORST_LENGTHS) + len(paper.SPAV_LENGTHS))
    for point in worst:
        c = config(*point.flags)
        tf = c.disturbance.tf  # type: ignore[attr-defined]
        assert min(paper.WORST_DURATIONS) <= tf <= max(paper.WORST_DURATIONS) and c.params.hd == 0
        assert c.num_steps == round(1.2 * paper.WORST_SAMPLES_PER_TF)  # the same samples whatever T_f
    seeds = {config(*p.flags).seed for p in worst if "seeded=1" in " ".join(p.flags)}
    assert seeds == set(paper.SEEDS)
    responses = [config(*p.flags) for p in points if "step:speed=1" in p.flags]
    assert sorted((c.params.hp, c.params.hd) for c in responses) == sorted(paper.CONFIGURATIONS.values())
    assert {c.params.N for c in responses} == {paper.RESPONSE_LENGTH}
    assert len({p.name for p in points}) == len(points)


def test_the_leader_step_judges_every_claim_and_the_checks_beside_them() -> None:
    step = paper.leader_step(map, (10, 20, 30, 40))
    outcomes = {v["claim"]: v["outcome"] for v in step["verdicts"]}
    assert len(outcomes) == 12
    assert outcomes["SPSV convergence time: quadratic (2N²)"] == "agrees"
    assert outcomes["SPAV control effort: equal to 1"] == "differs"  # 1 + hp, the first vehicle at the step
    checks = {c["claim"]: c for c in step["checks"]}
    assert checks["SPAV overshoot lower than SPSV's"]["outcome"] == "agrees"
    assert "SPAV / APAV convergence time" in checks["APAV converges about 4 times faster than SPAV"]["evidence"]
    assert checks["SPAV converges faster than SPSV"]["outcome"] == "agrees"
    # SPAV's first vehicle pushes 1 + hp at the step, SPSV's 1: SPAV is not the best in control effort
    best = checks["SPAV performs the best in all cases except convergence time"]
    assert best["outcome"] == "differs" and "control effort not at N = 10, 20, 30, 40" in best["evidence"]
    assert checks["SPAV has a similar convergence time as APAV"]["outcome"] in {"agrees", "sensitive", "differs"}
    assert {r["N"] for r in step["rows"]} == {10, 20, 30, 40} and all(math.isfinite(r["convergence_time"]) for r in step["rows"])


def test_the_sampled_data_gap_is_of_first_order_in_dt() -> None:
    gap = paper.sampled_gap(map, 6, (0.1, 0.05, 0.025))
    for name in ("SPSV", "SPAV", "APAV"):
        order = gap["orders"][f"{name} total_error"]
        assert 0.9 <= order["exponent"] <= 1.1, (name, order)
    totals = [r for r in gap["rows"] if r["metric"] == "total_error"]
    assert all(r["gaps"][0] > r["gaps"][1] > r["gaps"][2] > 0 for r in totals)  # halving dt shrinks it


def worst_rows(durations: tuple[float, ...], lengths: tuple[int, ...], seeded: bool = False, seed: int = 0) -> list[dict[str, object]]:
    rows = []
    for hp in (0.0, 0.5):
        for tf in durations:
            for N in lengths:
                flags = ["--N", str(N), "--hp", str(hp), "--leader", "constant:speed=0", "--disturbance", paper.worst_spec(tf, seeded)]
                c = config(*flags, "--dt", f"{tf / 100:g}", "--duration", f"{1.2 * tf:g}", "--seed", str(seed))
                trajectory = simulate_continuous(c.params, c.leader, c.disturbance, c.dt, c.num_steps)
                rows.append(run_metrics(c, trajectory, "completed"))
    return rows


@pytest.mark.parametrize(
    ("apav", "outcome", "holds"),
    [
        ((40.0, 40.0, 40.0), "agrees", "N = 10, 20, 40"),
        ((10.0, 40.0, 40.0), "sensitive", "N = 20, 40"),
        ((80, 80, 80), "differs", "at no N"),
    ],
)
def test_about_four_times_faster_is_judged_at_each_length(apav: tuple[float, ...], outcome: str, holds: str) -> None:
    """SPAV's convergence time over APAV's, at each N: where "about 4" holds on part of the range only, sensitive."""
    rows = [{"configuration": "SPAV", "N": N, "convergence_time": 160.0} for N in (10, 20, 40)]
    rows += [{"configuration": "APAV", "N": N, "convergence_time": t} for N, t in zip((10, 20, 40), apav, strict=True)]
    check = paper.apav_faster(rows)
    assert check["outcome"] == outcome and holds in check["evidence"]
    assert f"{160 / apav[0]:.3g} (N = 10)" in check["evidence"]


@pytest.mark.parametrize(
    ("where", "holds", "outcome", "said"),
    [
        (["N = 10", "N = 20"], [True, True], "agrees", "holds at all of them"),
        (["N = 10", "N = 20"], [False, True], "sensitive", "holds for N = 20 only"),
        (["N = 10", "N = 20"], [False, False], "differs", "holds at none of them"),
    ],
)
def test_a_claim_judged_at_each_length_says_where_it_holds(where: list[str], holds: list[bool], outcome: str, said: str) -> None:
    check = paper.at_each("a claim", where, holds, "the values")
    assert check == {"claim": "a claim", "outcome": outcome, "evidence": f"the values; {said}"}


@pytest.mark.parametrize(("apav", "outcome"), [((150.0, 150.0), "agrees"), ((40.0, 150.0), "sensitive"), ((40.0, 40.0), "differs")])
def test_similar_convergence_times_are_within_the_verdicts_factor_at_each_length(apav: tuple[float, ...], outcome: str) -> None:
    rows = [{"configuration": "SPAV", "N": N, "convergence_time": 160.0} for N in (10, 20)]
    rows += [{"configuration": "APAV", "N": N, "convergence_time": t} for N, t in zip((10, 20), apav, strict=True)]
    assert paper.spav_similar_to_apav(rows)["outcome"] == outcome


def test_spav_is_best_where_its_value_is_at_most_the_others_in_every_metric_but_the_convergence_time() -> None:
    def rows(spav_total: float) -> list[dict[str, object]]:
        values = {"SPSV": (2.0, 1.0, 3.0), "SPAV": (1.0, 1.0, spav_total), "APAV": (5.0, 9.0, 9.0)}
        return [
            {"configuration": name, "N": N, **dict(zip(paper.BEST_METRICS, v, strict=True)), "convergence_time": 1.0}
            for name, v in values.items()
            for N in (10, 20)
        ]

    assert paper.spav_best(rows(2.0))["outcome"] == "agrees"  # a tie in control effort is best
    worse = paper.spav_best(rows(4.0))
    assert worse["outcome"] == "differs" and "total error not at N = 10, 20" in worse["evidence"]
    shorter = [r if (r["configuration"], r["N"]) != ("SPAV", 20) else {**r, "total_error": 2.0} for r in rows(4.0)]
    assert paper.spav_best(shorter)["outcome"] == "sensitive"  # worse at N = 10 only


@pytest.mark.parametrize(
    ("spacing", "position", "outcome"),
    [(2e6, 3e6, "agrees"), (1e3, 2e6, "sensitive"), (2e6, 1e8, "sensitive"), (1e3, 2e3, "differs")],
)
def test_apav_s_order_of_its_states_is_judged_on_both_readings_of_states(spacing: float, position: float, outcome: str) -> None:
    rows = [
        {
            "configuration": "APAV",
            "N": N,
            "max_spacing_error": spacing / k,
            "max_speed_error": spacing / 2 / k,
            "max_position_error": position / k,
        }
        for N, k in ((150, 1), (10, 1e3))
    ]
    check = paper.apav_peak_states(rows)
    assert check["outcome"] == outcome and check["claim"].endswith("at N = 150")
    assert "Δ and v − v₀: order 10^" in check["evidence"] and "position error and v − v₀ (Fig. 5d): order 10^" in check["evidence"]


@pytest.mark.parametrize(("exponent", "outcome"), [(1.0, "agrees"), (1.1, "agrees"), (1.5, "differs")])
def test_theorem_5_is_judged_on_the_local_exponents_of_the_exact_worst_case(exponent: float, outcome: str) -> None:
    rows = [{"configuration": "SPAV", "N": N, "gain": 3.0 * N**exponent} for N in (25, 50, 100)]
    check = paper.worst_case_growth("SPAV", rows)
    assert check["outcome"] == outcome and f"{exponent:.3g} (N = 25–50)" in check["evidence"]


@pytest.mark.parametrize(("second", "outcome"), [(lambda N: 0.3 * math.exp(0.2 * N), "agrees"), (lambda N: 0.1 * N, "differs")])
def test_region_d_s_conjecture_holds_where_every_probe_grows_exponentially(second: Callable[[int], float], outcome: str) -> None:
    lengths = (5, 10, 20, 40)
    norms = {(1.5, 1.0): [0.5 * math.exp(0.14 * N) for N in lengths], (2.0, 2.0): [second(N) for N in lengths]}
    check = paper.region_d(norms, lengths)
    assert check["outcome"] == outcome and "(hp, hd) = (2, 2)" in check["evidence"] and "N = 5–40" in check["evidence"]


def test_a_longer_input_is_judged_against_the_next_shorter_at_the_shortest_length_and_at_its_peak() -> None:
    h_max = {(100, 10): 5.0, (100, 20): 8.0, (200, 10): 6.0, (200, 20): 9.0, (400, 10): 2.0, (400, 20): 12.0}
    curves = [{"configuration": "SPSV", "tf": tf, "N": N, "h_max": h} for (tf, N), h in h_max.items()]
    low, peak = paper.longer_input(curves)
    assert low["outcome"] == "sensitive" and low["evidence"].endswith("holds for T_f = 200 → 400 s only")
    assert peak["outcome"] == "agrees"


def test_the_worst_case_part_has_an_envelope_the_bound_and_the_exact_worst_case() -> None:
    rows = worst_rows((20.0, 40.0), (4, 6, 8, 12))
    rows += worst_rows((20.0,), (6,), seeded=True, seed=1) + worst_rows((20.0,), (6,), seeded=True, seed=2)
    worst = paper.worst_case(rows, map, bound_scan=range(1, 71), apav_bound_scan=range(1, 21))  # SPAV's fails at 68
    claims = {v["claim"]: v for v in worst["verdicts"]}
    assert {v["outcome"] for v in worst["verdicts"] if paper.ENVELOPE in v["claim"]} == {"informational"}  # not claimed
    assert all("H_max / bound at the points fitted" in v["evidence"] for v in worst["verdicts"] if paper.CLOSEST in v["claim"])
    assert set(claims) == {
        f"{name} {subject}: {law}"
        for name, law in (("SPSV", "quadratic"), ("SPAV", "linear"))
        for subject in (paper.CLOSEST, paper.ENVELOPE)
    }
    for point in worst["closest"]:  # one per (configuration, T_f); an end of the range of N does not resolve it
        assert point["resolved"] == (4 < point["N"] < 12)
    for name in ("SPSV", "SPAV"):
        envelope = worst["envelope"][name]
        curves = [e for e in worst["curves"] if e["configuration"] == name]
        assert [e["N"] for e in envelope] == [4, 6, 8, 12] and len(curves) == 8
        assert all(e["h_max"] == max(c["h_max"] for c in curves if c["N"] == e["N"]) for e in envelope)
        exact = [e for e in worst["exact"] if e["configuration"] == name]
        assert [e["N"] for e in exact] == [4, 6, 8, 12]  # no input of unit energy does better than the exact worst case
        assert all(e["gain"] >= max(c["h_max"] for c in curves if c["N"] == e["N"]) for e in exact)
    checks = {c["claim"]: c for c in worst["checks"]}
    assert checks["the paper's input stays below the bound H(0) + ‖d‖²/(2σ_min)"]["outcome"] == "agrees"
    assert checks["SPAV: the energy bound holds for every unit-energy input"]["outcome"] == "differs"
    assert "from N = 68" in checks["SPAV: the energy bound holds for every unit-energy input"]["evidence"]
    assert checks["SPSV: the energy bound holds for every unit-energy input"]["outcome"] == "agrees"
    apav = checks["APAV: the energy bound holds for every unit-energy input (on H_Δ, Theorem 3(ii))"]
    assert apav["outcome"] == "agrees" and "for N = 1 to 20" in apav["evidence"]  # Theorem 3(ii), on H_Δ
    growth = checks["SPSV: the worst-case energy grows at most quadratically in N (Theorem 5)"]
    assert "(N = 4–6)" in growth["evidence"] and growth["outcome"] in {"agrees", "sensitive", "differs"}
    assert all(f"(T_f = {tf} s)" in checks["SPSV: a longer T_f gives a higher maximum of H"]["evidence"] for tf in (20, 40))
    assert [(s["configuration"], s["N"], s["tf"], s["seeds"]) for s in worst["seeds"]] == [("SPSV", 6, 20.0, 2), ("SPAV", 6, 20.0, 2)]
    assert all(s["uniform"] is not None and s["min"] <= s["max"] for s in worst["seeds"])
    assert [r["least_at"] for r in worst["seed_range"]] == [[6, 20.0], [6, 20.0]]


def test_the_seeded_starts_range_names_the_points_that_move_h_max_least_and_most() -> None:
    spread = [
        {"configuration": "SPSV", "N": N, "tf": tf, "uniform": 10.0, "seeds": 3, "min": 10.0 - low, "max": 10.0 + high}
        for N, tf, low, high in ((25, 200.0, 0.1, 0.2), (50, 200.0, 0.5, -0.1), (25, 1000.0, 0.0, 3.0))
    ]
    (spsv,) = paper.seed_range(spread)
    assert spsv["points"] == 3 and spsv["least"] == pytest.approx(0.02) and spsv["least_at"] == [25, 200.0]
    assert spsv["most"] == pytest.approx(0.3) and spsv["most_at"] == [25, 1000.0] and spsv["median"] == pytest.approx(0.05)
    assert spsv["uniform_higher"] == 1  # at N = 50, T_f = 200 s every seeded start stays below the uniform one


def test_sigma_min_is_judged_and_its_linear_regime_starts_later_than_the_paper_says() -> None:
    sigma = paper.sigma_study(map, hinf_lengths=(5, 10, 15, 20))
    assert [v["outcome"] for v in sigma["verdicts"]] == ["agrees", "agrees", "agrees"]
    onset, grows, lemma, passive, *hinf = sigma["checks"]
    assert passive["outcome"] == "agrees" and f"over N = 2 to {paper.PASSIVITY_LENGTHS[-1]}" in passive["evidence"]
    half, one, spav_lower, region_d = hinf
    assert half["outcome"] == one["outcome"] == "agrees" and "e^(" in half["evidence"]  # exponential, as Seiler et al.
    assert region_d["outcome"] == "agrees" and region_d["evidence"].count("e^(") == len(paper.REGION_D_PROBES)
    assert spav_lower["outcome"] == "sensitive" and spav_lower["evidence"].endswith("holds for N = 20 only")
    assert onset["outcome"] == "differs"
    assert (
        grows["outcome"] == "agrees"
        and lemma["outcome"] == "agrees"
        and f"0 of {len(paper.SIGMA_HP) * len(paper.SIGMA_LENGTHS)} points" in lemma["evidence"]
    )
    small = next(o for o in sigma["onset"] if o["hp"] == 0.001)
    assert small["slope_there"] < -1.5 and 3 <= small["linear_from_times_hp"] <= 6  # from about 4/hp, not 1/(4hp)
    assert max(sigma["curves"][0]["N"]) == 10_000


def test_the_stability_map_finds_the_paper_s_region_stable_and_a_wider_one() -> None:
    stability = paper.stability(map, grid=11)
    assert len(stability["n_stab"]) == 121
    region, conjecture, lemma = stability["checks"]
    assert region["outcome"] == "agrees" and lemma["outcome"] == "agrees"
    assert conjecture["outcome"] == "differs" and "hd ≤ 2hp" in conjecture["evidence"]
    assert "(hp, hd) = (0.5, 0.95)" in conjecture["evidence"]  # stable at N = 100, exactly


def test_a_network_run_is_checked_against_the_sampled_reference_of_its_own_configuration() -> None:
    c = config("--N", "4", "--hp", "0.5", "--duration", "2", "--dt", "0.1", "--disturbance", "pulse:vehicle=2")
    sampled = simulate_sampled(c.params, c.leader, c.disturbance, c.dt, c.num_steps)
    assert paper.network_check([(c, sampled)])["checks"][0]["outcome"] == "agrees"
    continuous = simulate_continuous(c.params, c.leader, c.disturbance, c.dt, c.num_steps)
    (check,) = paper.network_check([(c, sampled), (c, continuous)])["checks"]
    assert check["outcome"] == "differs"


def test_the_committed_report_and_the_paper_page_are_rendered_from_the_committed_json() -> None:
    results = json.loads(COMMITTED.read_text())
    pictures = [name for name in paper_report.FIGURES if (COMMITTED.parent / name).exists()]
    assert len(pictures) == len(paper_report.FIGURES)
    assert (COMMITTED.parent / "paper-report.md").read_text() == paper_report.markdown(results, pictures)
    page = (ROOT / "docs" / "paper.md").read_text()
    assert paper_report.page_section(results) in page, "regenerate it: python scripts/sweep.py --preset paper --publish"


def test_every_claim_of_the_committed_study_has_a_verdict_with_evidence() -> None:
    table = paper_report.verdicts(json.loads(COMMITTED.read_text()))
    assert len(table) > 25
    for claim, verdict, evidence, _ in table[1:]:
        assert verdict.strip("*") in tuple(Outcome) and evidence, claim
    untestable = [claim for claim, verdict, _, _ in table[1:] if verdict == Outcome.NOT_TESTABLE]
    assert untestable == [claim for claim, _ in paper.NOT_TESTABLE]  # each with its reason, unmarked: not a finding


def test_the_page_section_is_replaced_between_its_markers_only() -> None:
    text = f"before\n{paper_report.BEGIN}\nold\n{paper_report.END}\nafter\n"
    assert paper_report.replace_section(text, "NEW") == "before\nNEW\nafter\n"
    with pytest.raises(ValueError, match="no generated paper-study section"):
        paper_report.replace_section("no markers here", "NEW")


@pytest.mark.parametrize(
    ("value", "text"), [(0.618, "0.618"), (88952.8, "88953"), (1136275.0, "1.14·10⁶"), (7.13e12, "7.13·10¹²"), (None, "—")]
)
def test_numbers_are_printed_with_four_digits_and_powers_of_ten(value: float | None, text: str) -> None:
    assert paper_report.number(value) == text


def test_the_figures_are_drawn_from_a_study(tmp_path: Path) -> None:
    results = json.loads(COMMITTED.read_text())
    c = config("--N", "6", "--hp", "0.5", "--leader", "step:speed=1", "--duration", "5")
    response = simulate_continuous(c.params, c.leader, c.disturbance, c.dt, c.num_steps)
    drawn = paper_report.draw(results, {"SPAV": response}, tmp_path)
    assert sorted(drawn) == sorted(paper_report.FIGURES)
    assert all((tmp_path / name).stat().st_size > 10_000 for name in drawn)
    assert np.isfinite(response.position).all()
    (tmp_path / "pool").mkdir()
    with ProcessPoolExecutor(2, mp_context=get_context("spawn")) as pool:  # one a worker, as a sweep draws them
        assert paper_report.draw(results, {"SPAV": response}, tmp_path / "pool", pool.map) == drawn
    assert all((tmp_path / "pool" / name).read_bytes() == (tmp_path / name).read_bytes() for name in drawn), "the same bytes"
