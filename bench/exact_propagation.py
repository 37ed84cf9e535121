#!/usr/bin/env python3
"""Why platoon_core.study.exact moves a window of samples: three ways to follow z_{k+1} = Phi z_k, timed.

    .venv/bin/python bench/exact_propagation.py [--N 80] [--steps 585984]

The default is SPSV at N = 80 over the 5.9e5 steps platoon_core.study.exact follows it for (dt = 0.1 s). Each way
computes every sample and the largest |z_i| over all of them; the three maxima must agree.
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable

import numpy as np
import scipy.linalg as la

from platoon_core.model.matrices import closed_loop
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.study.exact import BLOCK


def one_at_a_time(one_period: FloatArray, z0: FloatArray, steps: int) -> float:
    z, largest = z0, 0.0
    for _ in range(steps):
        z = one_period @ z
        largest = max(largest, float(np.abs(z).max()))
    return largest


def stacked_powers(one_period: FloatArray, z0: FloatArray, steps: int, block: int = 64) -> float:
    """[Phi; Phi^2; ...; Phi^block] z: one matrix-vector product per block, memory-bound."""
    n = len(z0)
    powers = np.empty((block, n, n))
    powers[0] = one_period
    for j in range(1, block):
        powers[j] = one_period @ powers[j - 1]
    stack, z, largest = powers.reshape(block * n, n), z0, 0.0
    for _ in range(steps // block):
        samples = (stack @ z).reshape(block, n)
        z, largest = samples[-1], max(largest, float(np.abs(samples).max()))
    return largest


def moving_window(one_period: FloatArray, z0: FloatArray, steps: int, block: int = BLOCK) -> float:
    """What platoon_core.study.exact does: BLOCK consecutive samples, moved on by Phi^BLOCK (matrix-matrix)."""
    window = np.empty((len(z0), block))
    window[:, 0] = z0
    for j in range(1, block):
        window[:, j] = one_period @ window[:, j - 1]
    leap, largest = np.linalg.matrix_power(one_period, block), float(np.abs(window[:, 1:]).max())
    for _ in range(steps // block - 1):
        window = leap @ window
        largest = max(largest, float(np.abs(window).max()))
    return largest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--N", type=int, default=80)
    parser.add_argument("--steps", type=int, default=585_984)
    args = parser.parse_args()
    N = args.N
    one_period = la.expm(closed_loop(PlatoonParams.create(N))[0].toarray() * 0.1)
    z0 = np.concatenate((-np.ones(N), np.zeros(N)))
    ways: dict[str, Callable[[FloatArray, FloatArray, int], float]] = {
        "one step at a time": one_at_a_time,
        "stacked powers (64)": stacked_powers,
        f"moving window ({BLOCK})": moving_window,
    }
    print(f"SPSV, N = {N}, {args.steps} steps ({platform.processor() or platform.machine()}, {platform.python_version()})")
    print("| way | time [s] | max |z_i| |\n|---|---|---|")
    for name, way in ways.items():
        start = time.perf_counter()
        largest = way(one_period, z0, args.steps)
        print(f"| {name} | {time.perf_counter() - start:.1f} | {largest:.12f} |")


if __name__ == "__main__":
    main()
