"""The theory tools against closed forms, and the paper's claims checked rather than assumed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platoon_core import theory
from platoon_core.matrices import hamiltonian, incidence
from platoon_core.params import PlatoonParams
from platoon_core.scenarios import parse_disturbance, parse_leader
from platoon_core.simulate import simulate_sampled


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


@pytest.mark.parametrize(("hp", "hd"), [(0.0, 0.0), (0.5, 0.0), (0.5, 0.2), (0.8, 0.8), (0.3, 0.1)])
def test_strings_with_hd_at_most_hp_below_one_stay_stable(hp: float, hd: float) -> None:
    scan = theory.critical_length(hp, hd, n_max=40)
    assert scan.n_stab is None and scan.unstable == []


def test_hd_above_hp_has_a_finite_critical_length() -> None:
    scan = theory.critical_length(0.0, 0.5, n_max=40)
    assert scan.n_stab is not None and 1 <= scan.n_stab < 40


def test_energy_is_conserved_without_damping() -> None:
    """With r -> 0 (no dampers) and hd = 0, H is constant along the continuous flow."""
    p = PlatoonParams.create(6, 0.0, 0.0, r=1e-12, a=[2, 1, 3, 1, 2, 1], m=[1, 2, 1, 1, 3, 1], warn=False)
    a_cl, _ = __import__("platoon_core.matrices", fromlist=["closed_loop"]).closed_loop(p)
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


def test_h2_and_hinf_norms_agree_with_dense_references() -> None:
    p = PlatoonParams.create(8, 0.5)
    hinf, _ = theory.hinf_norm(p)
    from platoon_core.matrices import closed_loop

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
