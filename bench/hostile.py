#!/usr/bin/env python3
"""A platoon under a flood: a forger publishing as fast as it can on several topics for the whole run.

    .venv/bin/python bench/hostile.py [--N 30] [--duration 30] [--processes 2]

Runs the same lockstep platoon twice, without and with the forger of tests/faults/forger.py on the leader's,
the first vehicles' state and disturbance topics and /diagnostics, checks that the flooded run equals the
reference simulator to 1e-9 with every step recorded once, and prints a Markdown table of rates and counts.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from platoon_core.common.children import die_with_parent
from platoon_core.run.bagread import read_run

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from platoon_nodes import middleware  # noqa: E402


def relative_error(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.nanmax(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def spawn(out: Path, name: str, flags: list[str]) -> subprocess.Popen[str]:
    command = [sys.executable, str(ROOT / "scripts" / "spawn_platoon.py"), *flags, "--out", str(out), "--name", name, "--quiet"]
    # the launcher ends its run when the benchmark ends, however it ends (Ctrl-C reaches it too: the same process group)
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=die_with_parent)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--N", type=int, default=30)
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--targets", type=int, default=5, help="vehicles whose state and disturbance topics are flooded")
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    flags = ["--N", str(args.N), "--hp", "0.5", "--disturbance", "noise:vehicle=0,norm=2", "--duration", str(args.duration)]
    flags += ["--processes", str(args.processes)]
    rows = [
        "| run | wall time [s] | running steps/s | forged messages sent | rate [msg/s] | rejected (vehicles + recorder) |",
        "|---|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        simulate = [sys.executable, str(ROOT / "scripts" / "simulate.py"), *flags[:-2], "--out", tmp, "--name", "ref"]
        reference = subprocess.run(simulate, capture_output=True)
        assert reference.returncode == 0, reference.stderr
        ref = read_run(out / "ref")
        for name, flood in (("quiet", False), ("flooded", True)):
            started = time.monotonic()
            platoon = spawn(out, name, flags)
            forged: dict = {}
            if flood:
                topics = {"/platoon/leader/state": 1, "/diagnostics": 1}
                for i in range(1, args.targets + 1):
                    topics[f"/platoon/vehicle_{i}/state"] = 2 if i == 1 else 3
                    topics[f"/platoon/vehicle_{i}/disturbance"] = 1
                spec = out / "forger.json"
                spec.write_text(json.dumps({"namespace": "/platoon", "readers": topics, "budget": 1000, "flood": True, "seed": 1}))
                forger = subprocess.run(
                    [sys.executable, "-m", "tests.faults.forger", str(spec)],
                    cwd=ROOT,
                    capture_output=True,
                    text=True,
                    env=middleware.environment(os.environ),
                    stdin=subprocess.DEVNULL,
                    timeout=600,
                )
                forged = json.loads(forger.stdout.strip().splitlines()[-1])
            stdout, stderr = platoon.communicate(timeout=600)
            wall = time.monotonic() - started
            assert platoon.returncode == 0, stdout + stderr
            run = read_run(out / name)
            assert (run.counts == 1).all(), f"{name}: every step once"
            worst = max(relative_error(run.states[f], ref.states[f]) for f in ref.states)
            assert worst <= 1e-9, f"{name}: {worst:.2e} from the reference"
            rejected = sum(int(v["rejected"]) for v in run.diagnostics().values()) + int(run.metadata["custom_data"]["rejected_messages"])
            rate = next((line.split()[1] for line in stdout.splitlines() if line.startswith("running:")), "?")
            sent = sum(forged.get("sent", {}).values())
            per_second = f"{forged['per_second']:.0f}" if forged else "-"
            rows.append(f"| {name} | {wall:.1f} | {rate} | {sent} | {per_second} | {rejected} |")
    print(f"N = {args.N} over {args.processes} processes, {args.duration:g} s at dt = 0.05 s; {platform.node()}, {os.cpu_count()} cores")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
