"""The leader's speed step, measured exactly: the metrics of a run without integrating one or recording a bag.

After the leader's speed steps at t = 0 (from rest, the platoon in equilibrium, no disturbance) the error
system z = (v - v0 1, Delta) is autonomous and linear: z' = A z in the paper's continuous-time model, and
z_{k+1} = Ad z_k for the sampled-data platoon the network runs (each force held over dt). So its samples on
the grid k dt are exact powers of a one-period map, and

* the total error sum_i int (Delta_i^2 + (v_i - v0)^2) dt over [0, inf) is z0' X z0 with A' X + X A = -I
  (continuous, the integral itself), or dt (z0' Xd z0 - |z0|^2 / 2) with Ad' Xd Ad - Xd = -I (the trapezoid
  over the samples, as :func:`platoon_core.study.analysis.total_error` measures a recorded run, to t = inf);
* the maxima and the convergence time are taken over the samples, as :mod:`platoon_core.study.analysis` takes them
  from a bag, for as long as it takes: the propagation stops when a Lyapunov function proves that no later
  sample can exceed the threshold or the maxima found (V = z' Y z never grows, and z_i^2 <= V (Y^-1)_ii).

This is what lets SPSV run to convergence at N = 150 (t_conv ~ 9e4 s, ~1e6 steps) without a bag of 1e8
states; ``tests/core/study/test_exact.py`` checks it against the reference simulators' runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as la

from platoon_core.model.matrices import closed_loop, hamiltonian_weights, position_coupling, sampled_closed_loop, velocity_coupling
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.run.simulate import Model
from platoon_core.study.analysis import DEFAULT_THRESHOLD

#: Samples propagated in one matrix product.
BLOCK = 256
#: The maxima are exact to this fraction of the step's speed (a maximum at t = 0 that later samples approach).
TOLERANCE = 1e-9
#: The longest a step response is followed [steps]; beyond it the run counts as not converged.
MAX_STEPS = 50_000_000


class UnstableError(ValueError):
    """The closed loop is not asymptotically stable: its step response does not converge."""


@dataclass(frozen=True)
class StepMetrics:
    """The metrics :func:`platoon_core.study.analysis.run_metrics` reports for a step run, computed exactly."""

    max_spacing_error: float  # max over samples and vehicles of Delta_i [m]
    max_speed_error: float  # max over samples and vehicles of |v_i - v0| [m/s]
    #: max over samples and vehicles of |x_i - (x0 - delta_1 - ... - delta_i)| = |Delta_1 + ... + Delta_i| [m]: how
    #: far a vehicle is from where the leader's position puts it (the paper's Fig. 5d plots it as "Pos. error")
    max_position_error: float
    max_control_effort: float  # max over samples and vehicles of |F_i| [N]
    convergence_time: float  # first sample after the last one with any |Delta_i| or |v_i - v0| > threshold [s]
    total_error: float  # to t = inf (see the module's docstring for each model's definition)
    h_max: float  # max over samples of H (H_Delta where hd != 0) [J]
    steps: int  # samples followed, until the proof that nothing later matters


def step_system(params: PlatoonParams, model: Model, dt: float) -> tuple[FloatArray, FloatArray | None]:
    """The one-period map on the grid dt, and the generator A of the continuous model (None for the sampled one)."""
    if model == Model.CONTINUOUS:
        generator = closed_loop(params)[0].toarray()
        return la.expm(generator * dt), generator
    return sampled_closed_loop(params, dt)[0], None


def _lyapunov(one_period: FloatArray, generator: FloatArray | None) -> FloatArray:
    """Y with A' Y + Y A = -I (continuous) or Ad' Y Ad - Y = -I (sampled): V = z' Y z falls along every response."""
    identity = np.eye(one_period.shape[0])
    if generator is not None:
        Y = la.solve_continuous_lyapunov(generator.T, -identity)
    else:
        Y = la.solve_discrete_lyapunov(one_period.T, identity)
    return 0.5 * (Y + Y.T)


def step_metrics(params: PlatoonParams, model: Model, dt: float, speed: float = 1.0, threshold: float = DEFAULT_THRESHOLD) -> StepMetrics:
    """The metrics of the run ``--leader step:speed=SPEED --disturbance none`` followed to convergence."""
    N = params.N
    one_period, generator = step_system(params, model, dt)
    if generator is not None:
        stable = float(np.max(np.linalg.eigvals(generator).real)) < 0
    else:
        stable = float(np.max(np.abs(np.linalg.eigvals(one_period)))) < 1
    if not stable:
        raise UnstableError(f"N = {N}, hp = {params.hp}, hd = {params.hd}: the closed loop is unstable ({model}, dt = {dt} s)")
    force_map = np.hstack((-velocity_coupling(params).toarray(), position_coupling(params).toarray()))
    position_map = np.hstack((np.zeros((N, N)), np.tril(np.ones((N, N)))))  # row i: Delta_1 + ... + Delta_i
    w_v, w_d = hamiltonian_weights(params)
    weights = 0.5 * np.concatenate((w_v, w_d))
    z0 = np.concatenate((np.full(N, -float(speed)), np.zeros(N)))
    Y = _lyapunov(one_period, generator)
    try:  # positive definite, or the eigenvalues above were wrong (they can be, for long asymmetric strings)
        np.linalg.cholesky(Y)
    except np.linalg.LinAlgError as error:
        raise UnstableError(f"N = {N}, hp = {params.hp}, hd = {params.hd}: no Lyapunov function ({model}, dt = {dt} s)") from error
    total = float(z0 @ Y @ z0)
    if model == Model.SAMPLED:  # the trapezoid over the samples: dt (sum_k |z_k|^2 - |z_0|^2 / 2)
        total = dt * (total - 0.5 * float(z0 @ z0))
    # how far any later sample can reach, from V(z) at a sample: |c' z| <= sqrt(V c' Y^-1 c)
    Yinv = np.linalg.inv(Y)
    state_reach = math.sqrt(float(np.max(np.diag(Yinv))))
    force_reach = math.sqrt(float(np.max(np.einsum("ij,jk,ik->i", force_map, Yinv, force_map))))
    position_reach = math.sqrt(float(np.max(np.einsum("ij,jk,ik->i", position_map, Yinv, position_map))))
    energy_reach = float(weights @ np.diag(Yinv))  # H = sum_i w_i z_i^2 / 2 <= V sum_i w_i Yinv_ii / 2
    # a window of BLOCK consecutive samples (columns) moves on by BLOCK steps in one matrix-matrix product: the
    # same samples as one step at a time, at BLAS-3 speed (bench/exact_propagation.py, SPSV at N = 80 over
    # 5.9e5 steps: 10.7 s one step at a time, 8.9 s as stacked powers, 0.9 s as this window; BENCHMARKS.md)
    window = np.empty((2 * N, BLOCK))
    window[:, 0] = z0
    for j in range(1, BLOCK):
        window[:, j] = one_period @ window[:, j - 1]
    leap = np.linalg.matrix_power(one_period, BLOCK)
    spacing, speed_error, position, effort, h_max, last_above = -math.inf, 0.0, 0.0, 0.0, 0.0, -1
    floor = TOLERANCE * abs(speed)
    k = 0  # the step of the window's first column
    while True:
        samples = window.T
        spacing = max(spacing, float(np.max(samples[:, N:])))
        speed_error = max(speed_error, float(np.max(np.abs(samples[:, :N]))))
        position = max(position, float(np.max(np.abs(np.cumsum(samples[:, N:], axis=1)))))
        effort = max(effort, float(np.max(np.abs(samples @ force_map.T))))
        h_max = max(h_max, float(np.max(samples**2 @ weights)))
        above = np.flatnonzero(np.max(np.abs(samples), axis=1) > threshold)
        if above.size:
            last_above = k + int(above[-1])
        z = samples[-1]
        V = float(z @ Y @ z)
        reach = math.sqrt(V) * state_reach
        # no later sample exceeds the threshold, nor (within TOLERANCE of the step) a maximum found so far
        if reach <= threshold and reach <= max(min(spacing, speed_error), floor) and math.sqrt(V) * force_reach <= max(effort, floor):
            if V * energy_reach <= max(h_max, floor**2) and math.sqrt(V) * position_reach <= max(position, floor):
                break
        if k + BLOCK >= MAX_STEPS:  # not converged: no convergence time
            return StepMetrics(spacing, speed_error, position, effort, math.inf, total, h_max, k + BLOCK)
        window = leap @ window
        k += BLOCK
    converged_at = 0.0 if last_above < 0 else (last_above + 1) * dt
    return StepMetrics(spacing, speed_error, position, effort, converged_at, total, h_max, k + BLOCK)
