#!/usr/bin/env python3
"""Soak: long runs under load, checked for loss, leaks and drift (make soak).

    .venv/bin/python bench/soak.py [--minutes 10] [--startups 10] [--only lockstep|realtime|startups]

1. N = 100 lockstep for --minutes of sim time (dt = 0.05 s).
2. N = 30 realtime at 50 Hz for --minutes of sim time (as long in wall time).
3. N = 100 with one process per vehicle, started --startups times in a row (5 s of sim time each): how long each
   took to its first step, and how each ended. A start that does not complete fails the soak.

Memory (PSS of every process of the run) and progress are sampled every 5 s.
A run fails the soak if it does not complete, if any step of any vehicle is
missing or doubled in the bag, if memory grows by more than 20 % from 10 % of
the run to its end, or (lockstep) if the step rate in the last tenth is below
half that of the second tenth. Prints a Markdown table; exit 1 on failure.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run_all import ROOT, descendants, pss_kib

from platoon_core.common.children import die_with_parent
from platoon_core.run.bagread import read_run
from platoon_core.study.metrics import diagnostic_totals


def soak(N: int, mode: str, dt: float, minutes: float, processes: int) -> tuple[str, bool]:
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, str(ROOT / "scripts/spawn_platoon.py"), "--N", str(N), "--hp", "0.5", "--mode", mode]
        command += ["--dt", str(dt), "--duration", str(minutes * 60), "--processes", str(processes), "--out", out, "--name", "soak"]
        env = {**os.environ, "ROS_DOMAIN_ID": str(40 + N % 20), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        started = time.monotonic()
        # the launcher ends its run when the soak ends, however it ends (Ctrl-C reaches it too: the same process group)
        proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, preexec_fn=die_with_parent)
        samples: list[tuple[float, float, int]] = []  # (wall s, PSS MiB, step)
        progress = Path(out) / "progress.log"
        with open(progress, "w") as log:
            reader = subprocess.Popen(["cat"], stdin=proc.stderr, stdout=log)
            while proc.poll() is None:
                time.sleep(5)
                memory = sum(pss_kib(pid)[1] for pid in descendants(proc.pid)) / 1024
                reported = [int(m) for m in re.findall(r"step (\d+)/", progress.read_text())]
                samples.append((time.monotonic() - started, memory, reported[-1] if reported else 0))
            reader.wait()
        stdout = proc.stdout.read() if proc.stdout else ""
        run = read_run(Path(out) / "soak")
    wall = time.monotonic() - started
    ok = proc.returncode == 0 and run.status == "completed"
    lossless = bool((run.counts == 1).all())
    live = [sample for sample in samples if sample[1] > 0]  # the last sample may fall after the processes ended
    columns = [np.array(column, dtype=float) for column in zip(*live)] if live else [np.zeros(1)] * 3
    t, memory, steps = columns
    tenth = max(len(t) // 10, 1)
    early_memory, late_memory = float(np.median(memory[tenth : 2 * tenth])), float(np.median(memory[-tenth:]))
    rates = np.diff(steps) / np.maximum(np.diff(t), 1e-9)
    early_rate = float(np.median(rates[tenth : 2 * tenth])) if rates.size > 2 * tenth else float("nan")
    late_rate = float(np.median(rates[-tenth:])) if rates.size else float("nan")
    leak = late_memory > 1.2 * early_memory
    drift = mode == "lockstep" and late_rate < 0.5 * early_rate
    d = diagnostic_totals(run.diagnostics())
    realtime = f"{d.get('missed_periods', 0):.0f} of {d.get('periods', 0):.0f} periods missed" if mode == "realtime" else "—"
    passed = ok and lossless and not leak and not drift
    row = (
        f"| N = {N}, {mode}, dt = {dt:g} s | {minutes:g} min | {run.status} | {int(run.counts.sum())} states, "
        f"{'none lost or doubled' if lossless else 'LOSS'} | {early_memory:.0f} → {late_memory:.0f} MiB | "
        f"{early_rate:.1f} → {late_rate:.1f} steps/s | {realtime} | {wall:.0f} s | {'pass' if passed else 'FAIL'} |"
    )
    if not ok:
        row += f"\n\n{stdout}"
    return row, passed


def startups(count: int) -> tuple[list[str], bool]:
    """Rows of N = 100, one process per vehicle, started ``count`` times in a row; whether every one completed."""
    rows, passed = [], True
    for attempt in range(1, count + 1):
        with tempfile.TemporaryDirectory() as out:
            command = [sys.executable, str(ROOT / "scripts/spawn_platoon.py"), "--N", "100", "--processes", "100", "--hp", "0.5"]
            command += ["--duration", "5", "--out", out, "--name", "start"]
            env = {**os.environ, "ROS_DOMAIN_ID": "57", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
            started = time.monotonic()
            result = subprocess.run(command, capture_output=True, text=True, env=env, preexec_fn=die_with_parent, timeout=900)
            wall = time.monotonic() - started
            first = re.search(r"start-up:\s+([\d.]+) s to the first step", result.stdout)
            ended = re.search(r"^run: (.*)$", result.stdout, flags=re.M)
        completed = result.returncode == 0
        passed = passed and completed
        startup = f"{float(first.group(1)):.1f} s" if first else "—"
        rows.append(f"| {attempt} | {startup} | {wall:.0f} s | {ended.group(1) if ended else result.stderr.strip()[-200:]} |")
    return rows, passed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="sim time of each run [min] (default 10)")
    parser.add_argument("--startups", type=int, default=10, help="starts of N = 100 over 100 processes (default 10)")
    parser.add_argument("--only", choices=("lockstep", "realtime", "startups"), default=None, help="run only one of the soaks")
    args = parser.parse_args()
    verdicts = []
    if args.only != "startups":
        print("| run | sim time | ended | bag | memory (10 % → end) | step rate (10 % → end) | realtime | wall | verdict |")
        print("|---|---|---|---|---|---|---|---|---|")
        for N, mode, dt, processes in ((100, "lockstep", 0.05, 2), (30, "realtime", 0.02, 2)):
            if args.only and mode != args.only:
                continue
            row, passed = soak(N, mode, dt, args.minutes, processes)
            print(row, flush=True)
            verdicts.append(passed)
    if args.only in (None, "startups"):
        print("\n| start | to the first step | wall | how it ended |\n|---|---|---|---|", flush=True)
        rows, passed = startups(args.startups)
        print("\n".join(rows), flush=True)
        verdicts.append(passed)
    return 0 if all(verdicts) else 1


if __name__ == "__main__":
    sys.exit(main())
