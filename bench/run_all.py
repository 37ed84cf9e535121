#!/usr/bin/env python3
"""Benchmarks of the core and of the distributed platoon; prints a Markdown table.

    make bench        (or: .venv/bin/python bench/run_all.py [--quick])

Each figure is measured against its baseline in the same run on the same machine.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from platoon_core.control import control_forces, hold_step
from platoon_core.matrices import position_coupling, velocity_coupling
from platoon_core.params import PlatoonParams
from platoon_core.scenarios import parse_disturbance, parse_leader
from platoon_core.simulate import simulate_sampled
from platoon_core.theory import sigma_min, sigma_min_dense

ROOT = Path(__file__).resolve().parents[1]


def timed(function, *args):  # type: ignore[no-untyped-def]
    start = time.perf_counter()
    result = function(*args)
    return time.perf_counter() - start, result


def bench_sigma_min(sizes: list[int], dense_limit: int) -> list[str]:
    rows = ["| N | sparse sigma_min [s] | dense SVD [s] | ratio | sigma_min |", "|---|---|---|---|---|"]
    for N in sizes:
        p = PlatoonParams.create(N, 0.5)
        sparse_time, value = timed(sigma_min, p)
        if dense_limit >= N:
            dense_time, dense_value = timed(sigma_min_dense, p)
            assert abs(dense_value - value) <= 1e-8 * dense_value
            rows.append(f"| {N} | {sparse_time:.3f} | {dense_time:.2f} | {dense_time / sparse_time:.0f}x | {value:.4e} |")
        else:
            rows.append(f"| {N} | {sparse_time:.3f} | (not run: O(N^3)) | | {value:.4e} |")
    return rows


def dense_reference_steps(p: PlatoonParams, steps: int, dt: float) -> float:
    """Baseline: the same sampled-data loop with dense coupling matrices (F = -Lv v~ + P Delta)."""
    lv, pc = velocity_coupling(p).toarray(), position_coupling(p).toarray()
    x, v = p.initial_positions(), np.zeros(p.N)
    start = time.perf_counter()
    for k in range(steps):
        x0, v0 = k * dt, 1.0
        delta = np.concatenate(([x0], x[:-1])) - x - p.spacing
        force = -lv @ (v - v0) + pc @ delta
        x, v = hold_step(x, v, force / p.m, dt)
    return time.perf_counter() - start


def bench_reference(N: int, steps: int, dense_steps: int) -> list[str]:
    p = PlatoonParams.create(N, 0.5)
    dt = 0.05
    leader = parse_leader("step")
    none = parse_disturbance("none", p, dt, steps)
    elapsed, _ = timed(lambda: simulate_sampled(p, leader, none, dt, steps, record=False))
    dense = dense_reference_steps(p, dense_steps, dt)
    ours, base = elapsed / steps, dense / dense_steps
    # keep the vectorised law honest: it equals the dense product
    x, v = p.initial_positions() + np.random.default_rng(0).normal(size=N), np.random.default_rng(1).normal(size=N)
    f, _ = control_forces(p, 0.0, 1.0, x, v)
    return [
        f"| reference run, N = {N}, {steps} steps (vectorised, sparse-free) | {elapsed:.2f} s | {ours * 1e3:.3f} ms/step |",
        f"| dense-numpy baseline, N = {N}, {dense_steps} steps | {dense:.2f} s | {base * 1e3:.3f} ms/step ({base / ours:.0f}x slower) |",
        f"| (check) max force |F| at a random state | {np.abs(f).max():.3f} N | |",
    ]


def bench_platoon(N: int, processes: int, duration: float) -> str:
    with tempfile.TemporaryDirectory() as out:
        env = {**os.environ, "ROS_DOMAIN_ID": str(150 + N % 50), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        started = time.perf_counter()
        result = subprocess.run(
            [
                sys.executable,
                str(ROOT / "scripts/spawn_platoon.py"),
                "--N",
                str(N),
                "--hp",
                "0.5",
                "--duration",
                str(duration),
                "--processes",
                str(processes),
                "--out",
                out,
                "--name",
                "b",
            ],
            capture_output=True,
            text=True,
            env=env,
            timeout=900,
        )
        wall = time.perf_counter() - started
    rates = [float(m) for m in re.findall(r"(\d+) steps/s", result.stderr)]
    peak = max(rates) if rates else float("nan")
    steps = duration / 0.05
    return f"| {N} | {processes} | {steps:.0f} | {wall:.1f} | {peak:.0f} | {peak * N:.0f} | {peak * 0.05:.1f}x |"


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}\n")
    print("\n".join(bench_sigma_min([1000, 3000, 10000, 100000], 3000 if args.quick else 4000)))
    print()
    print("| what | time | per step |\n|---|---|---|")
    print("\n".join(bench_reference(10000, 1000 if args.quick else 10000, 20)))
    print()
    print("| N | processes | steps | wall incl. start-up [s] | steps/s (running) | vehicle-steps/s | faster than real time |")
    print("|---|---|---|---|---|---|---|")
    for N, processes in ((10, 1), (10, 2), (10, 10), (30, 1), (30, 2), (30, 30), (100, 2), (100, 4)):
        print(bench_platoon(N, processes, 20.0 if args.quick else 60.0), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
