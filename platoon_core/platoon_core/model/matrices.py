"""The matrix form of the platoon (sparse), the Hamiltonians and the scaling matrix E.

Error coordinates: z = (v - v0 1, Delta), 2N states. With the leader at
constant speed,

    M (v - v0 1)' = -Lv (v - v0 1) + P Delta + d,   Delta' = -B^T (v - v0 1),

where Lv = (B + hp |B|) R B^T is the velocity coupling and P = (B + hd |B|) A
the position coupling.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from platoon_core.model.params import FloatArray, PlatoonParams


def incidence(N: int) -> sp.csr_matrix:
    """B: 1 on the diagonal and -1 on the first upper diagonal."""
    return sp.diags([np.ones(N), -np.ones(N - 1)], [0, 1], shape=(N, N), format="csr")


def incidence_abs(N: int) -> sp.csr_matrix:
    """|B|, the element-wise absolute value of B."""
    return abs(incidence(N)).tocsr()


def velocity_coupling(params: PlatoonParams) -> sp.csr_matrix:
    """Lv = (B + hp |B|) R B^T, tridiagonal."""
    B = incidence(params.N)
    return ((B + params.hp * incidence_abs(params.N)) @ sp.diags(params.r) @ B.T).tocsr()


def position_coupling(params: PlatoonParams) -> sp.csr_matrix:
    """P = (B + hd |B|) A, upper bidiagonal."""
    return ((incidence(params.N) + params.hd * incidence_abs(params.N)) @ sp.diags(params.a)).tocsr()


def closed_loop(params: PlatoonParams) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """State matrix A_cl (2N x 2N) and disturbance input matrix G (2N x N) in z = (v - v0, Delta)."""
    N = params.N
    minv = sp.diags(1.0 / params.m)
    a_cl = sp.bmat(
        [[-minv @ velocity_coupling(params), minv @ position_coupling(params)], [-incidence(N).T, None]],
        format="csr",
    )
    g = sp.vstack([minv, sp.csr_matrix((N, N))], format="csr")
    return a_cl, g


def scaling_matrix(N: int, hd: float) -> FloatArray:
    """Diagonal of E = diag(1, c, c^2, ...), c = (1 - hd) / (1 + hd); needs |hd| < 1."""
    if not -1.0 < hd < 1.0:
        raise ValueError(f"hd: the scaling matrix E needs -1 < hd < 1, got {hd}")
    return ((1.0 - hd) / (1.0 + hd)) ** np.arange(N)


def hamiltonian_weights(params: PlatoonParams, scaled: bool | None = None) -> tuple[FloatArray, FloatArray]:
    """Diagonal weights (w_v, w_Delta) with H = 1/2 sum w_v (v - v0)^2 + 1/2 sum w_Delta Delta^2.

    Unscaled: H of the paper (w_v = m, w_Delta = a). Scaled (the default where
    hd != 0): H_Delta with w_v = E m, w_Delta = (1 + hd) E a.
    """
    if scaled is None:
        scaled = params.hd != 0.0
    if not scaled:
        return params.m.copy(), params.a.copy()
    e = scaling_matrix(params.N, params.hd)
    return e * params.m, (1.0 + params.hd) * e * params.a


def hamiltonian(
    params: PlatoonParams,
    velocity_error: FloatArray,
    spacing_error: FloatArray,
    scaled: bool | None = None,
) -> FloatArray:
    """H (or H_Delta) for states given along the last axis (any leading shape, e.g. time)."""
    w_v, w_d = hamiltonian_weights(params, scaled)
    return 0.5 * (np.asarray(velocity_error) ** 2 @ w_v + np.asarray(spacing_error) ** 2 @ w_d)


def sampled_closed_loop(params: PlatoonParams, dt: float) -> tuple[FloatArray, FloatArray]:
    """Exact one-period map z_{k+1} = Ad z_k + Bd d_k of the sampled-data loop (dense).

    Each vehicle holds F_k = -Lv (v - v0) + P Delta and d_k over dt; the leader
    moves at constant speed, so Delta_{k+1} = Delta_k - B^T (dt v~ + dt^2/2 a).
    """
    N = params.N
    minv = np.diag(1.0 / params.m)
    force_map = np.hstack((-velocity_coupling(params).toarray(), position_coupling(params).toarray()))
    accel_map = minv @ force_map
    select_v = np.hstack((np.eye(N), np.zeros((N, N))))
    select_d = np.hstack((np.zeros((N, N)), np.eye(N)))
    bt = incidence(N).T.toarray()
    ad = np.vstack((select_v + dt * accel_map, select_d - bt @ (dt * select_v + 0.5 * dt * dt * accel_map)))
    bd = np.vstack((dt * minv, -0.5 * dt * dt * bt @ minv))
    return ad, bd
