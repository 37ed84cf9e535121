"""Theory tools: singular values, the paper's bounds, stability, system norms, worst cases.

Each function states what it computes; where a claim of the paper is computed
(a bound, a lemma) the function computes the claim, and the tests and
``scripts/theory.py`` compare it with the exact quantity instead of trusting it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from platoon_core.model.hurwitz import is_stable_string
from platoon_core.model.matrices import (
    closed_loop,
    hamiltonian_weights,
    incidence,
    position_coupling,
    sampled_closed_loop,
    scaling_matrix,
    velocity_coupling,
)
from platoon_core.model.params import FloatArray, PlatoonParams


def sigma_min(params: PlatoonParams) -> float:
    """Smallest singular value of (B + hp |B|) R B^T, without dense matrices.

    sigma_min(L) = 1 / ||L^-1||_2: the largest singular value of L^-1 is found by
    Lanczos on L^-T L^-1, each product two sparse LU solves of the tridiagonal
    L (O(N)). Squaring L itself would square its condition number (~N^2).
    """
    L = velocity_coupling(params).tocsc()
    N = params.N
    if N <= 2:
        return float(np.linalg.svd(L.toarray(), compute_uv=False)[-1])
    lu = spla.splu(L)

    def normal(x: FloatArray) -> FloatArray:
        return np.asarray(lu.solve(lu.solve(x), trans="T"), dtype=np.float64)

    operator = spla.LinearOperator((N, N), matvec=normal, dtype=np.float64)
    largest = spla.eigsh(operator, k=1, which="LA", tol=1e-12, v0=np.ones(N), return_eigenvectors=False)
    return float(1.0 / math.sqrt(largest[0]))


def sigma_min_dense(params: PlatoonParams) -> float:
    """Dense reference for :func:`sigma_min` (O(N^3)); for tests and benchmarks."""
    return float(np.linalg.svd(velocity_coupling(params).toarray(), compute_uv=False)[-1])


def sigma_min_lower_bound(params: PlatoonParams) -> float:
    """The paper's Lemma: r_min sqrt(1/(16 N^4) + hp^2 gamma / N^2), gamma = min(1, 1/hp)."""
    N, hp = params.N, params.hp
    gamma = 1.0 if hp <= 1.0 else 1.0 / hp
    return float(np.min(params.r) * math.sqrt(1.0 / (16.0 * N**4) + hp**2 * gamma / N**2))


def dissipation_rate(params: PlatoonParams) -> float:
    """lambda_min of the symmetric part of Lv, the rate the energy argument really needs.

    dH/dt = -y^T Lv y + y^T d, and y^T Lv y >= lambda_min(sym Lv) |y|^2; the paper
    uses sigma_min(Lv) instead, which is larger when Lv is not symmetric (hp > 0).
    """
    L = velocity_coupling(params)
    sym = ((L + L.T) * 0.5).tocsc()
    N = params.N
    if N <= 64:
        return float(la.eigvalsh(sym.toarray())[0])
    value = spla.eigsh(sym, k=1, sigma=-1e-3 * float(np.min(params.r)), which="LM", return_eigenvectors=False)
    return float(value[0])


def energy_bound(params: PlatoonParams, disturbance_energy: float = 1.0, h0: float = 0.0, sigma: float | None = None) -> float:
    """The paper's bound H(t) <= H(0) + ||d||^2 / (2 sigma_min) (with E for hd > 0: sigma_min(E Lv))."""
    if sigma is None:
        sigma = sigma_min(params) if params.hd == 0.0 else sigma_min_scaled(params)
    return h0 + disturbance_energy / (2.0 * sigma)


def sigma_min_scaled(params: PlatoonParams) -> float:
    """sigma_min(E (B + hp|B|) R B^T), the APAV bound's denominator (dense: E is graded)."""
    matrix = scaling_matrix(params.N, params.hd)[:, None] * velocity_coupling(params).toarray()
    return float(np.linalg.svd(matrix, compute_uv=False)[-1])


def n2_instability_bounds(hp: float) -> tuple[float, float]:
    """The two hd thresholds of the paper's N = 2 instability Lemma (second is inf for hp <= 1)."""
    first = (2 * hp**4 + 12 * hp**3 + 25 * hp**2 + 30 * hp + 11) / (3 * hp**2 + 6 * hp + 7)
    second = (hp**3 + 5 * hp**2 + 8 * hp + 10) / (hp - 1) if hp > 1 else math.inf
    return first, second


def spectral_abscissa(params: PlatoonParams) -> float:
    """max Re(lambda) of the closed-loop matrix, computed with LAPACK balancing.

    Balancing (a diagonal similarity) matters here: for hd > 0 the matrix is
    graded like E and unbalanced eigenvalues lose many digits.
    """
    a_cl, _ = closed_loop(params)
    return float(np.max(la.eigvals(a_cl.toarray(), check_finite=False, overwrite_a=True).real))


#: Relative tolerance on the spectral abscissa below which a string counts as stable.
STABILITY_TOLERANCE = 1e-9


def is_stable(params: PlatoonParams, tolerance: float = STABILITY_TOLERANCE) -> bool:
    """Asymptotically stable: spectral abscissa < -tolerance * (a scale of the gains).

    For any gains, in floating point: not to be trusted for long asymmetric strings (the matrix is graded like
    ((1 - h) / (1 + h))^i; (0.5, 0.5) at N = 150 comes out unstable). Equal gains have an exact test,
    :func:`platoon_core.model.hurwitz.is_stable_string`, which :func:`critical_length` uses.
    """
    scale = float(max(np.max(params.r / params.m), np.sqrt(np.max(params.a / params.m))))
    return spectral_abscissa(params) < -tolerance * scale


@dataclass(frozen=True)
class StabilityScan:
    """Result of scanning string lengths 1..n_max."""

    n_stab: int | None  # largest N with all shorter strings stable; None = stable up to n_max
    unstable: list[int]  # every unstable N in the scan
    n_max: int


def critical_length(hp: float, hd: float, n_max: int = 60, r: float = 1.0, a: float = 1.0, m: float = 1.0) -> StabilityScan:
    """Maximal stable string length N_stab(hp, hd) for homogeneous gains, scanning N = 1..n_max.

    Each length is decided in exact arithmetic (:func:`platoon_core.model.hurwitz.is_stable_string`), not by
    :func:`is_stable`: floating-point eigenvalues called (0.5, 0.95) unstable from N = 59 on, and it is stable
    at every N to 150.
    """
    unstable = [n for n in range(1, n_max + 1) if not is_stable_string(n, hp, hd, r, a, m)]
    return StabilityScan(n_stab=(unstable[0] - 1) if unstable else None, unstable=unstable, n_max=n_max)


def h2_norm(params: PlatoonParams) -> float:
    """H2 norm from the disturbances d to the spacing errors Delta (Lyapunov equation)."""
    a_cl, g = closed_loop(params)
    a = a_cl.toarray()
    gram = la.solve_continuous_lyapunov(a, -(g @ g.T).toarray())
    spacing = gram[params.N :, params.N :]
    return float(math.sqrt(max(np.trace(spacing), 0.0)))


class _Transfer:
    """G(s) = -B^T (s^2 M + s Lv + P B^T)^-1 of one string, its matrices built once for every frequency (building
    them took 80 % of an H-infinity sweep's time at N = 20: 2.5 ms a frequency against 0.4 ms for the rest)."""

    def __init__(self, params: PlatoonParams) -> None:
        B = incidence(params.N)
        self.N = params.N
        self.mass, self.damping, self.stiffness = sp.diags(params.m), velocity_coupling(params), position_coupling(params) @ B.T
        self.BT = B.T.tocsr()

    def gain(self, omega: float) -> float:
        """sigma_max of G(j omega), by sparse solves."""
        N, BT = self.N, self.BT
        s = 1j * omega
        K = (s * s * self.mass + s * self.damping + self.stiffness).tocsc()

        def dense() -> float:
            G = -(BT @ np.linalg.inv(K.toarray()))
            return float(np.linalg.svd(G, compute_uv=False)[0])

        if N <= 256:  # measured: faster than the iterative solve, which also fails to converge for hp = 0 at N = 160
            return dense()
        lu = spla.splu(K)

        def gram(x: FloatArray) -> FloatArray:
            y = BT @ lu.solve(x.astype(complex))
            return np.asarray(lu.solve(np.asarray(BT.T @ y), trans="H"))

        operator = spla.LinearOperator((N, N), matvec=gram, dtype=complex)
        try:
            value = spla.eigsh(operator, k=1, which="LM", tol=1e-10, ncv=min(N, 32), return_eigenvectors=False)
        except spla.ArpackNoConvergence:  # clustered top singular values (hp = 0, low frequencies): exact instead
            return dense()
        return float(math.sqrt(abs(value[0])))


def hinf_norm(params: PlatoonParams, points: int = 400) -> tuple[float, float]:
    """H-infinity norm from d to Delta and its peak frequency [rad/s].

    A log-spaced frequency sweep of sigma_max(G(j omega)), each point O(N) with
    sparse solves, refined around the best grid point by bounded scalar search.
    A lower bound by construction; the tests compare it with a dense
    Hamiltonian-free reference on small N.
    """
    from scipy.optimize import minimize_scalar  # here: 0.60 s to import on top of scipy's linear algebra, for this one use

    if not is_stable(params):
        return math.inf, math.nan
    rate = float(np.max(params.r / params.m) + np.sqrt(np.max(params.a / params.m)))
    omegas = np.logspace(-4, 1, points) * rate
    transfer = _Transfer(params)
    gains = np.array([transfer.gain(w) for w in omegas])
    best = int(np.argmax(gains))
    lo = omegas[max(best - 1, 0)]
    hi = omegas[min(best + 1, points - 1)]
    result = minimize_scalar(
        lambda lw: -transfer.gain(float(np.exp(lw))), bounds=(np.log(lo), np.log(hi)), method="bounded", options={"xatol": 1e-6}
    )
    peak = max(-float(result.fun), float(gains[best]), transfer.gain(0.0))
    where = float(np.exp(result.x)) if -float(result.fun) >= gains[best] else float(omegas[best])
    return peak, where


@dataclass(frozen=True)
class WorstCase:
    """Exact worst-case energy gain sup_{||d||_2 = 1} max_t H(t) and the signal attaining it."""

    gain: float  # sup of max_t H(t) over unit-L2 disturbances, from zero state
    horizon: float  # T [s]; inf for the infinite horizon
    final_state: FloatArray  # z(T) = (v - v0, Delta) reached by the worst signal
    dt: float | None = None  # sampling period of the sampled signal, None for continuous time
    signal: FloatArray | None = None  # (K, N) piecewise-constant forces [N], sampled-data worst case


def worst_case_gain(params: PlatoonParams, horizon: float = math.inf, scaled: bool | None = None) -> WorstCase:
    """Continuous-time worst case from the controllability Gramian.

    With H = 1/2 z^T Q z and W_T the Gramian on [0, T], the reachable set of
    unit-energy inputs is {z : z^T W_T^-1 z <= 1}, so
    sup max_{t<=T} H(t) = 1/2 lambda_max(Q^1/2 W_T Q^1/2) (W_t grows with t).
    Finite T uses Van Loan's block exponential on a short interval and doubling
    (W_2t = W_t + e^At W_t e^A^Tt), which stays accurate for long T and for
    unstable A; T = inf solves the Lyapunov equation.
    """
    a_cl, g = closed_loop(params)
    a = a_cl.toarray()
    gg = (g @ g.T).toarray()
    if math.isinf(horizon):
        gram = la.solve_continuous_lyapunov(a, -gg)
    else:
        gram = _finite_gramian(a, gg, horizon)
    gram = 0.5 * (gram + gram.T)
    return _gain_from_gram(params, gram, horizon, scaled)


def _finite_gramian(a: FloatArray, gg: FloatArray, horizon: float) -> FloatArray:
    """Controllability Gramian on [0, horizon]."""
    n = a.shape[0]
    norm = float(np.linalg.norm(a, 1))
    doublings = max(0, math.ceil(math.log2(max(horizon * norm / 0.5, 1.0))))
    t0 = horizon / 2**doublings
    e = la.expm(np.block([[-a, gg], [np.zeros((n, n)), a.T]]) * t0)
    phi = e[n:, n:].T  # e^{A t0}
    gram = phi @ e[:n, n:]
    for _ in range(doublings):
        gram = gram + phi @ gram @ phi.T
        phi = phi @ phi
    return gram


def _gain_from_gram(params: PlatoonParams, gram: FloatArray, horizon: float, scaled: bool | None) -> WorstCase:
    w_v, w_d = hamiltonian_weights(params, scaled)
    q_sqrt = np.sqrt(np.concatenate((w_v, w_d)))
    values, vectors = la.eigh(q_sqrt[:, None] * gram * q_sqrt[None, :])
    top = vectors[:, -1]
    final_state = top / q_sqrt * math.sqrt(values[-1])
    return WorstCase(gain=0.5 * float(values[-1]), horizon=horizon, final_state=final_state)


def sampled_worst_case(params: PlatoonParams, dt: float, steps: int, scaled: bool | None = None) -> WorstCase:
    """Worst piecewise-constant disturbance over ``steps`` periods of ``dt``, and its gain.

    Exact for the sampled-data reference simulator: with (Ad, Bd) its one-period
    map (:func:`sampled_closed_loop`), z_K = sum_k Ad^{K-1-k} Bd d_k and ||d||^2 = dt sum |d_k|^2.
    The signal is d_k = Bd^T Ad^{(K-1-k)T} W^-1 z* / dt with z* the maximiser,
    which has unit L2 norm.
    """
    ad, bd = sampled_closed_loop(params, dt)
    n, N = ad.shape[0], params.N
    columns = np.empty((steps, n, N))  # Ad^j Bd / sqrt(dt), j = 0..K-1
    columns[0] = bd / math.sqrt(dt)
    for j in range(1, steps):
        columns[j] = ad @ columns[j - 1]
    gram = np.einsum("kij,klj->il", columns, columns)
    gram = 0.5 * (gram + gram.T)
    if not np.isfinite(gram).all():
        raise OverflowError(f"the reachable set overflows within {steps} periods of {dt} s: the sampled-data loop is unstable at this dt")
    worst = _gain_from_gram(params, gram, steps * dt, scaled)
    costate = la.solve(gram, worst.final_state, assume_a="sym")
    # u_k = (Ad^{K-1-k} Bd / sqrt(dt))^T costate, d_k = u_k / sqrt(dt).
    signal = np.einsum("kij,i->kj", columns[::-1], costate) / math.sqrt(dt)
    return WorstCase(gain=worst.gain, horizon=steps * dt, final_state=worst.final_state, dt=dt, signal=signal)
