"""The theory tools against closed forms, and the paper's claims checked rather than assumed."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as la

from platoon_core.model import theory
from platoon_core.model.matrices import closed_loop, hamiltonian, incidence
from platoon_core.model.params import PlatoonParams
from platoon_core.run.simulate import simulate_sampled
from platoon_core.scenarios import parse_disturbance, parse_leader


def test_eigenvalues_of_b_bt_are_the_closed_form() -> None:
    N = 12
    B = incidence(N).toarray()
    expected = 4 * np.sin((2 * np.arange(1, N + 1) - 1) * np.pi / (4 * N + 2)) ** 2
    assert np.linalg.eigvalsh(B @ B.T) == pytest.approx(np.sort(expected), abs=1e-12)


@pytest.mark.parametrize("hp", [0.0, 0.3, 1.0])
def test_sparse_sigma_min_equals_dense_svd(hp: float) -> None:
    for N in (3, 17, 60):
        p = PlatoonParams.create(N, hp, r=np.linspace(2, 1, N), warn=False)
        assert theory.sigma_min(p) == pytest.approx(theory.sigma_min_dense(p), rel=1e-8)


def test_sigma_min_for_hp_zero_is_the_smallest_eigenvalue_of_b_bt() -> None:
    N = 100_000
    assert theory.sigma_min(PlatoonParams.create(N)) == pytest.approx(4 * math.sin(math.pi / (4 * N + 2)) ** 2, rel=1e-6)


@pytest.mark.parametrize(("hp", "slope"), [(0.0, -2.0), (0.5, -1.0)])
def test_sigma_min_scales_as_n_to_the_minus_two_or_one(hp: float, slope: float) -> None:
    Ns = np.array([100, 200, 400, 800, 1600])
    sigmas = [theory.sigma_min(PlatoonParams.create(int(N), hp)) for N in Ns]
    fitted = np.polyfit(np.log(Ns), np.log(sigmas), 1)[0]
    assert fitted == pytest.approx(slope, abs=0.05)


@pytest.mark.parametrize("hp", [0.0, 0.001, 0.1, 0.5, 1.0, 2.0])
def test_the_lemmas_lower_bound_holds_at_every_n_tried(hp: float) -> None:
    for N in (1, 2, 3, 5, 10, 30, 100, 300):
        p = PlatoonParams.create(N, hp, warn=False)
        assert theory.sigma_min(p) >= theory.sigma_min_lower_bound(p)


def test_n2_stability_agrees_with_the_hurwitz_conditions_of_the_lemma() -> None:
    for hp in np.linspace(0, 3, 13):
        first, second = theory.n2_instability_bounds(hp)
        for hd in np.linspace(0, 6, 25):
            hurwitz = hd <= first and hd <= second
            if abs(hd - first) < 0.02 or abs(hd - second) < 0.02:
                continue  # on the border, stability is marginal
            assert theory.is_stable(PlatoonParams.create(2, hp, hd, warn=False)) == hurwitz, (hp, hd)


@pytest.mark.parametrize("hp", [0.0, 0.5, 1.0, 2.0, 3.0])
def test_the_n2_lemma_is_routh_hurwitz_with_one_redundant_condition_and_a_marginal_border(hp: float) -> None:
    """p(s) = s^4 + (3 + hp) s^3 + (4 + hd + 2hp + hp^2) s^2 + 2 (1 + hp)(1 + hd) s + (1 + hd)^2: Delta_3 > 0 is
    hd < first; Delta_2 > 0 (the second bound) follows from it; at hd = first two roots sit on the axis at
    +-i sqrt(a1 / a3): marginally stable, neither stable nor unstable as the Lemma's >= / <= have it."""
    first, second = theory.n2_instability_bounds(hp)
    if hp > 1:
        redundant_by = (hp + 3) ** 3 * (hp**2 + 2 * hp + 3) / ((hp - 1) * (3 * hp**2 + 6 * hp + 7))
        assert second - first == pytest.approx(redundant_by, rel=1e-12) and redundant_by > 0
    eigenvalues = la.eigvals(closed_loop(PlatoonParams.create(2, hp, first, warn=False))[0].toarray())
    on_axis = eigenvalues[np.argmax(eigenvalues.real)]
    assert abs(on_axis.real) < 1e-9 and abs(on_axis.imag) == pytest.approx(math.sqrt(2 * (1 + hp) * (1 + first) / (3 + hp)), rel=1e-9)


def test_the_n2_condition_is_necessary_but_not_sufficient_for_longer_strings() -> None:
    """hd < first(hp) keeps 2 vehicles stable, not 3: at hp = 0, hd = 1.3 < 11/7 the third vehicle destabilises."""
    assert theory.n2_instability_bounds(0.0)[0] == pytest.approx(11 / 7)
    assert theory.is_stable(PlatoonParams.create(2, 0.0, 1.3, warn=False))
    assert not theory.is_stable(PlatoonParams.create(3, 0.0, 1.3, warn=False))


@pytest.mark.parametrize(("hp", "hd"), [(0.0, 0.0), (0.5, 0.0), (0.5, 0.2), (0.8, 0.8), (0.3, 0.1)])
def test_strings_with_hd_at_most_hp_below_one_stay_stable(hp: float, hd: float) -> None:
    scan = theory.critical_length(hp, hd, n_max=40)
    assert scan.n_stab is None and scan.unstable == []


@pytest.mark.parametrize("hp", [0.25, 0.5, 1.0, 2.0])
def test_the_stable_region_up_to_12_vehicles_is_hd_below_2hp_wider_than_the_paper_s(hp: float) -> None:
    """On the map's lengths (N <= 12) strings are stable up to hd = 2 hp (+ a margin that shrinks with N), beyond
    the paper's hd <= hp, hd < 1: at c = 1 the modes solve (s^2 + 2s)^2 + 4 (hp s + hd)^2 = 0, stable iff hd < 2 hp."""
    assert theory.critical_length(hp, 2 * hp - 0.05, n_max=12).n_stab is None
    assert theory.critical_length(hp, 2 * hp + 0.1, n_max=12).n_stab is not None


def test_hd_above_hp_has_a_finite_critical_length() -> None:
    scan = theory.critical_length(0.0, 0.5, n_max=40)
    assert scan.n_stab is not None and 1 <= scan.n_stab < 40


def test_energy_is_conserved_without_damping() -> None:
    """With r -> 0 (no dampers) and hd = 0, H is constant along the continuous flow."""
    p = PlatoonParams.create(6, 0.0, 0.0, r=1e-12, a=[2, 1, 3, 1, 2, 1], m=[1, 2, 1, 1, 3, 1], warn=False)
    a_cl, _ = __import__("platoon_core.model.matrices", fromlist=["closed_loop"]).closed_loop(p)
    from scipy.linalg import expm

    z0 = np.random.default_rng(1).normal(size=12)
    energies = []
    for t in (0.0, 1.0, 5.0, 20.0):
        z = expm(a_cl.toarray() * t) @ z0
        energies.append(hamiltonian(p, z[:6], z[6:]))
    assert energies == pytest.approx([energies[0]] * 4, rel=1e-8)


def test_paper_worst_case_disturbance_has_unit_l2_norm() -> None:
    p = PlatoonParams.create(7, 0.5)
    dt, K = 0.1, 800
    run = simulate_sampled(p, parse_leader("constant:speed=0"), parse_disturbance("worst:tf=50", p, dt, K), dt, K)
    assert float(np.sum(run.disturbance**2) * dt) == pytest.approx(1.0, rel=1e-12)


def test_gramian_worst_case_is_attained_in_the_time_domain() -> None:
    p = PlatoonParams.create(6, 0.5, 0.0, r=[1.5, 1.4, 1.2, 1.0, 1.0, 0.9], m=[1, 2, 1, 1, 1.5, 1])
    dt, steps = 0.1, 250
    worst = theory.sampled_worst_case(p, dt, steps)
    assert worst.signal is not None
    assert float(np.sum(worst.signal**2) * dt) == pytest.approx(1.0, rel=1e-9)
    profile = parse_disturbance(f"gramian-worst:tf={steps * dt}", p, dt, steps)
    run = simulate_sampled(p, parse_leader("constant:speed=0"), profile, dt, steps)
    h = hamiltonian(p, run.velocity_errors(), run.spacing_errors_at_states())
    assert h[-1] == pytest.approx(worst.gain, rel=1e-9)
    # No other unit-energy signal does better: the paper's momentum-parallel one neither.
    paper = simulate_sampled(p, parse_leader("constant:speed=0"), parse_disturbance(f"worst:tf={steps * dt}", p, dt, steps), dt, steps)
    assert hamiltonian(p, paper.velocity_errors(), paper.spacing_errors_at_states()).max() <= worst.gain


def test_continuous_gramian_gain_grows_with_the_horizon_to_the_lyapunov_limit() -> None:
    p = PlatoonParams.create(5, 0.5)
    gains = [theory.worst_case_gain(p, T).gain for T in (5.0, 20.0, 80.0, 400.0)]
    assert gains == sorted(gains)
    assert gains[-1] == pytest.approx(theory.worst_case_gain(p).gain, rel=1e-6)


def test_the_paper_energy_bound_holds_for_spsv_and_fails_for_long_spav_strings() -> None:
    """A finding, not an assumption: the proof uses sigma_min(Lv) where lambda_min(sym Lv) is needed."""
    for N in (5, 20, 60):
        p = PlatoonParams.create(N, 0.0)
        assert theory.worst_case_gain(p).gain <= theory.energy_bound(p)
    long_spav = PlatoonParams.create(80, 0.5)
    assert theory.worst_case_gain(long_spav).gain > theory.energy_bound(long_spav)
    # The bound with the true dissipation rate does hold.
    assert theory.worst_case_gain(long_spav).gain <= 1.0 / (2 * theory.dissipation_rate(long_spav))


def local_slope(N: float, hp: float) -> float:
    """d log sigma_min / d log N at N, by central differences over +-5 %."""
    low, high = (theory.sigma_min(PlatoonParams.create(round(N * f), hp)) for f in (0.95, 1.05))
    return math.log(high / low) / math.log(round(N * 1.05) / round(N * 0.95))


@pytest.mark.parametrize("hp", [0.001, 0.01, 0.1])
def test_sigma_min_turns_linear_only_from_about_4_over_hp(hp: float) -> None:
    """The paper's N > 1/(4 hp) is not where sigma_min ~ 1/N starts: there the slope is still below -1.5."""
    if hp < 0.1:  # at hp = 0.1, 1/(4 hp) = 2.5 is too short a string for a slope
        assert local_slope(1 / (4 * hp), hp) < -1.5
    assert abs(local_slope(5 / hp, hp) + 1) < 0.1 and abs(local_slope(50 / hp, hp) + 1) < 0.02
    N = 200 / hp  # and then N sigma_min tends to pi hp
    assert N * theory.sigma_min(PlatoonParams.create(round(N), hp)) == pytest.approx(math.pi * hp, rel=0.05)


def test_the_spav_bound_first_fails_at_68_vehicles() -> None:
    """The exact first N (hp = 0.5) where the exact worst case exceeds H(0) + ||d||^2 / (2 sigma_min)."""
    holds = {N: theory.worst_case_gain(p).gain <= theory.energy_bound(p) for N in range(60, 70) for p in [PlatoonParams.create(N, 0.5)]}
    assert [N for N, held in holds.items() if not held] == [68, 69]


@pytest.mark.parametrize("hp", [0.1, 0.5, 1.0])
def test_the_corrected_bound_holds_and_is_sharp_for_one_vehicle(hp: float) -> None:
    """H <= H(0) + ||d||^2 / (4 lambda), lambda = lambda_min(sym Lv): dH/dt = -y' Lv y + y' d <= -lambda |y|^2 + |y| |d|
    <= |d|^2 / (4 lambda). One vehicle attains it; longer strings stay below."""
    ratios = []
    for N in (1, 2, 5, 10, 20, 40, 80):
        p = PlatoonParams.create(N, hp, warn=False)
        ratios.append(theory.worst_case_gain(p).gain * 4 * theory.dissipation_rate(p))
    assert ratios[0] == pytest.approx(1.0, rel=1e-9) and all(r <= 1 + 1e-9 for r in ratios[1:]), ratios


def test_h2_and_hinf_norms_agree_with_dense_references() -> None:
    p = PlatoonParams.create(8, 0.5)
    hinf, _ = theory.hinf_norm(p)
    from platoon_core.model.matrices import closed_loop

    a_cl, g = closed_loop(p)
    A, G = a_cl.toarray(), g.toarray()
    C = np.hstack((np.zeros((8, 8)), np.eye(8)))
    omegas = np.logspace(-3, 1, 3000)
    dense = max(np.linalg.svd(C @ np.linalg.solve(1j * w * np.eye(16) - A, G), compute_uv=False)[0] for w in omegas)
    assert hinf == pytest.approx(dense, rel=1e-3)
    assert hinf >= dense * (1 - 1e-9)
    # H2 by frequency integration: ||G||_2^2 = 1/pi int_0^inf ||G(jw)||_F^2 dw.
    w = np.linspace(0, 60, 60001)
    frob = [np.linalg.norm(C @ np.linalg.solve(1j * x * np.eye(16) - A, G)) ** 2 for x in w]
    assert theory.h2_norm(p) == pytest.approx(math.sqrt(np.trapezoid(frob, w) / math.pi), rel=2e-3)
