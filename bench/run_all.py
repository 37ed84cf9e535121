#!/usr/bin/env python3
"""Benchmarks of the core and of the distributed platoon; prints a Markdown table.

    make bench        (or: .venv/bin/python bench/run_all.py [--quick])

Each figure is measured against its baseline in the same run on the same machine. A run that fails, hangs or is
ended (the teardown alarm, a signal) is reported in its row and, with its stderr, under "Failures"; the rest of
the benchmark goes on, and the exit status is 1 only after every row is printed.
"""

from __future__ import annotations

import argparse
import heapq
import itertools
import json
import math
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.common.children import die_with_parent, end_session
from platoon_core.model.control import control_forces, hold_step
from platoon_core.model.matrices import position_coupling, velocity_coupling
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.theory import sigma_min, sigma_min_dense
from platoon_core.protocol.periods import next_deadline
from platoon_core.run.record import reference_run
from platoon_core.run.simulate import simulate_sampled
from platoon_core.scenarios import parse_disturbance, parse_leader
from platoon_nodes.process import DEFAULT_THREAD_PRIORITY

ROOT = Path(__file__).resolve().parents[1]


class BenchError(Exception):
    """A measured command that did not complete: what it was, how it ended, the end of its stderr."""


#: Every failure of this invocation, in order, printed at the end (and the reason for exit status 1).
FAILURES: list[str] = []


def run_command(
    command: list[str], timeout: float, env: dict[str, str] | None = None, sample: Any = None, every: float = 0.5
) -> tuple[str, str]:
    """Run ``command`` in its own process group to completion: (stdout, stderr), or BenchError.

    A run past ``timeout`` seconds is ended with its whole group (by PID), so no vehicle outlives it; ``sample``
    is called every ``every`` seconds with the PID while it runs (memory sampling).
    """
    # a session of its own (ended whole), and gone with this process however it ends (even by SIGKILL)
    proc = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, start_new_session=True, preexec_fn=die_with_parent
    )
    deadline = time.monotonic() + timeout
    try:
        while sample is not None and proc.poll() is None and time.monotonic() < deadline:
            sample(proc.pid)
            time.sleep(every)
        stdout, stderr = proc.communicate(timeout=max(deadline - time.monotonic(), 0.1))
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
        raise BenchError(f"{Path(command[1]).name} ran past {timeout:.0f} s and was killed; stderr: {tail(stderr)}") from None
    except BaseException:  # Ctrl-C or SIGTERM of the benchmark: the command's whole session ends with it
        end_session(proc, grace=5.0)
        raise
    if proc.returncode != 0:
        how = f"was ended by signal {-proc.returncode}" if proc.returncode < 0 else f"exited {proc.returncode}"
        said = f"; stdout: {tail(stdout, 3)}" if stdout.strip() else ""  # the launcher says how a run ended on stdout
        raise BenchError(f"{Path(command[1]).name} {how}; stderr: {tail(stderr)}{said}")
    return stdout, stderr


def tail(text: str, lines: int = 5) -> str:
    return " | ".join(text.strip().splitlines()[-lines:]) or "(empty)"


def attempt(what: str, function: Any, *args: Any) -> Any:
    """``function(*args)``, or None after recording its BenchError under ``what`` (the row then says failed)."""
    try:
        return function(*args)
    except BenchError as failure:
        FAILURES.append(f"{what}: {failure}")
        print(f"FAILED {FAILURES[-1]}", file=sys.stderr, flush=True)
        return None


def median_or_failed(values: list[float | None], digits: int = 0) -> tuple[float, str]:
    """The median of the runs that completed, and its cell (``failed`` if none did, ``(k failed)`` after it if some did)."""
    done = [v for v in values if v is not None]
    if not done:
        return float("nan"), "failed"
    median = float(np.median(done))
    return median, f"{median:.{digits}f}" + (f" ({len(values) - len(done)} failed)" if len(done) < len(values) else "")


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
    x: FloatArray = p.initial_positions()
    v: FloatArray = np.zeros(p.N)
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


#: Reading one bag back, each in a fresh process (so that its peak memory is its own): what analyze.py does,
#: and the mcap library's two ways of iterating the same file's messages.
READERS = {
    "read_run (platoon_core.bag.mcapscan, numpy)": "from platoon_core.run.bagread import read_run; n = int(read_run(bag).counts.sum())",
    "analyze.py on the bag, end to end (metrics.json, table)": (
        f"import sys; sys.path.insert(0, {str(ROOT / 'scripts')!r}); import analyze\n"
        "n = analyze.main([str(bag)]); assert n == 0, n; n = int((bag / 'metrics.json').exists())"
    ),
    "replay's stream (playback.playlist().messages(), log-time order, bounded memory)": (
        "from platoon_core.bag.playback import playlist; n = sum(1 for _ in playlist(bag).messages())"
    ),
    "mcap StreamReader, records in file order": (
        "from mcap.stream_reader import StreamReader; from mcap.records import Message\n"
        "with open(mcap_file, 'rb') as f: n = sum(isinstance(r, Message) for r in StreamReader(f).records)"
    ),
    "mcap make_reader().iter_messages(), log-time order": (
        "from mcap.reader import make_reader\nwith open(mcap_file, 'rb') as f: n = sum(1 for _ in make_reader(f).iter_messages())"
    ),
}


def timed_reader(code: str, bag: Path) -> tuple[float, int, float]:
    """(seconds, messages or states, peak RSS [MB]) of ``code`` run on ``bag`` in a fresh interpreter."""
    script = (
        "import json, time\nfrom pathlib import Path\n"
        f"bag = Path({str(bag)!r}); mcap_file = next(bag.glob('*.mcap'))\nstart = time.perf_counter()\n{code}\n"
        # VmHWM, not ru_maxrss: Linux carries ru_maxrss over exec, from the (large) benchmark process that forked this one
        "peak = next(int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM'))\n"
        "print(json.dumps([time.perf_counter() - start, n, peak / 1024]))"
    )
    stdout, _ = run_command([sys.executable, "-c", script], timeout=1800)
    seconds, count, peak = json.loads(stdout.splitlines()[-1])  # after what the code printed itself
    return seconds, count, peak


def bench_data_path(N: int, duration: float, repeats: int) -> list[str]:
    """Reading a large reference bag, against the mcap library on the same file, interleaved repeats (medians)."""
    with tempfile.TemporaryDirectory() as out:
        parser = argparse.ArgumentParser()
        add_run_arguments(parser)
        config = config_from_args(parser.parse_args(["--N", str(N), "--hp", "0.5", "--duration", str(duration), "--name", "d"]))
        write_time, _ = timed(reference_run, config, Path(out) / "d")
        bag = Path(out) / "d"
        size = next(bag.glob("*.mcap")).stat().st_size
        times: dict[str, list[float]] = {name: [] for name in READERS}
        figures: dict[str, tuple[int, float]] = {}
        for _ in range(repeats):
            for name, code in READERS.items():
                seconds, count, peak = timed_reader(code, bag)
                times[name].append(seconds)
                figures[name] = (count, max(peak, figures.get(name, (0, 0.0))[1]))
        writing = bench_writers(bag, repeats)
    ours = float(np.median(times[next(iter(READERS))]))
    rows = [
        f"Bag: N = {N}, {config.num_steps} steps ({size / 1e6:.0f} MB of MCAP, written by the reference engine in {write_time:.1f} s).",
        "",
        "| reader | median time [s] | items | peak RSS [MB] | vs read_run |",
        "|---|---|---|---|---|",
    ]
    for name in READERS:
        median = float(np.median(times[name]))
        count, peak = figures[name]
        items = f"{count:,}" if count > 1 else "(states of the report)"
        rows.append(f"| {name} | {median:.2f} | {items} | {peak:.0f} | {median / ours:.1f}x |")
    return [*rows, "", *writing]


def bench_sweep_jobs(grid: list[str]) -> list[str]:
    """The same reference grid by sweep.py, one point at a time and on every core (wall time of the command)."""
    cores = os.cpu_count() or 1
    rows = ["| sweep.py, reference engine | wall time [s] | speed-up |", "|---|---|---|"]
    base = 0.0
    for jobs in (1, cores):
        with tempfile.TemporaryDirectory() as out:
            command = [sys.executable, str(ROOT / "scripts" / "sweep.py"), "--out", out, *grid, "--jobs", str(jobs), "--no-analysis"]
            seconds, _ = timed(run_command, command, 3600)
        base = base or seconds
        rows.append(f"| `--jobs {jobs}` ({' '.join(grid)}) | {seconds:.1f} | {base / seconds:.2f}x |")
    return rows


def bench_writers(bag: Path, repeats: int) -> list[str]:
    """Writing the bag's messages again: the mcap library's Writer, and ours one at a time and in bulk (medians)."""
    from mcap.writer import CompressionType, Writer

    from platoon_core.bag.file import BagContents, bag_file
    from platoon_core.bag.mcapwrite import McapWriter
    from platoon_core.bag.writer import CHUNK_SIZE

    messages = [(topic, log_time, data) for topic, _, log_time, data in BagContents(bag_file(bag)).messages()]
    topics = sorted({topic for topic, _, _ in messages})
    sizes, counts = np.unique([len(data) for _, _, data in messages], return_counts=True)
    size = int(sizes[np.argmax(counts)])  # the states' size: most of the messages
    fixed = [(topic, log_time, data) for topic, log_time, data in messages if len(data) == size]

    def library(path: Path) -> None:
        with open(path, "wb") as stream:
            writer = Writer(stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
            writer.start(profile="ros2", library="bench")
            schema = writer.register_schema("x", "ros2msg", b"")
            channels = {topic: writer.register_channel(topic, "cdr", schema, {}) for topic in topics}
            for sequence, (topic, log_time, data) in enumerate(messages):
                writer.add_message(channels[topic], log_time, data, log_time, sequence)
            writer.finish()

    def one_at_a_time(path: Path) -> None:
        with open(path, "wb") as stream:
            writer = McapWriter(stream, chunk_size=CHUNK_SIZE)
            schema = writer.register_schema("x", "ros2msg", b"")
            channels = {topic: writer.register_channel(topic, "cdr", schema, {}) for topic in topics}
            for sequence, (topic, log_time, data) in enumerate(messages):
                writer.add_message(channels[topic], log_time, data, log_time, sequence)
            writer.finish()

    ids = {topic: n for n, topic in enumerate(topics)}
    channel_ids = np.array([ids[topic] for topic, _, _ in fixed])
    log_times = np.array([log_time for _, log_time, _ in fixed], dtype=np.uint64)
    rows = np.frombuffer(b"".join(data for _, _, data in fixed), dtype=np.uint8).reshape(len(fixed), size)

    def in_bulk(path: Path) -> None:
        with open(path, "wb") as stream:
            writer = McapWriter(stream, chunk_size=CHUNK_SIZE)
            schema = writer.register_schema("x", "ros2msg", b"")
            for topic in topics:
                writer.register_channel(topic, "cdr", schema, {})
            writer.add_rows(channel_ids, log_times, rows)
            writer.finish()

    writers = {
        "mcap library Writer.add_message": (library, len(messages)),
        "McapWriter.add_message (the recorder's path)": (one_at_a_time, len(messages)),
        f"McapWriter.add_rows (the reference engine's path; the {len(fixed):,} {size}-byte states)": (in_bulk, len(fixed)),
    }
    times: dict[str, list[float]] = {name: [] for name in writers}
    with tempfile.TemporaryDirectory() as out:
        for _ in range(repeats):
            for name, (write, _) in writers.items():
                seconds, _ = timed(write, Path(out) / "w.mcap")
                times[name].append(seconds)
    base = float(np.median(times["mcap library Writer.add_message"])) / len(messages)
    table = ["| writer | messages | median time [s] | µs/message | vs the mcap library |", "|---|---|---|---|---|"]
    for name, (_, count) in writers.items():
        per = float(np.median(times[name])) / count
        table.append(f"| {name} | {count:,} | {float(np.median(times[name])):.2f} | {per * 1e6:.2f} | {base / per:.1f}x faster |")
    return table


def bench_hot_path(steps: int) -> list[str]:
    """The nodes' Python work per message without DDS (bench/hot_path.py), against the bare pattern's."""
    stdout, _ = run_command([sys.executable, str(ROOT / "bench" / "hot_path.py"), "--steps", str(steps)], timeout=600)
    us = json.loads(stdout)
    return [
        "| Python work on the lockstep path (bench/hot_path.py) | µs |",
        "|---|---|",
        f"| a vehicle-step of VehicleStepper (two states in, the law, one state out) | {us['vehicle_us']:.2f} |",
        f"| a state at the supervisor (InputScheduler, the bag, the inputs it lets out) | {us['supervisor_us']:.2f} |",
        f"| the bare pattern's vehicle-step (two states decoded, one encoded) | {us['floor_us']:.2f} |",
    ]


def ros_env(N: int) -> dict[str, str]:
    """A domain of its own per size, within 0-100: above that, a participant's ports (7400 + 250 x domain + ...)
    reach Linux's ephemeral range (32768 and up), which the ROS 2 docs say to avoid (100 processes on domain 150
    took 124 s to their first step, on 86 64-81 s)."""
    return {**os.environ, "ROS_DOMAIN_ID": str(60 + N % 40), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (from /proc's parent links)."""
    parents: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = [], [pid]
    while todo:
        children = parents.get(todo.pop(), [])
        found += children
        todo += children
    return found


def pss_kib(pid: int) -> tuple[str, int]:
    """(command line and name, proportional set size in KiB): shared pages split among the processes sharing them.

    A forked vehicle process (platoon_nodes.forked) keeps the launcher's command line; its name says what it is.
    """
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        cmdline += " name=" + Path(f"/proc/{pid}/comm").read_text().strip()
        rollup = Path(f"/proc/{pid}/smaps_rollup").read_text()
    except OSError:
        return "", 0
    match = re.search(r"^Pss:\s+(\d+) kB", rollup, re.M)
    return cmdline, int(match.group(1)) if match else 0


def run_platoon(N: int, processes: int, duration: float, *extra: str) -> dict[str, float]:
    """One spawn_platoon.py run: running rate, start-up, peak memory of the vehicle and supervisor processes."""
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, str(ROOT / "scripts/spawn_platoon.py"), "--N", str(N), "--hp", "0.5", "--duration", str(duration)]
        command += ["--processes", str(processes), "--out", out, "--name", "b", "--quiet", *extra]
        peaks = {"vehicle": 0, "supervisor": 0}

        def sample(pid: int) -> None:
            sampled = [pss_kib(child) for child in descendants(pid)]
            for role in peaks:
                peaks[role] = max(peaks[role], sum(k for c, k in sampled if f"platoon_nodes.{role}" in c or f"name={role} " in c))

        # the run's own limits stop it long before this; it is here for a run that hangs in a way they miss
        # reading smaps_rollup takes each process's memory lock: 100 processes twice a second slowed their start-up
        every = max(0.5, processes / 20)
        stdout, _ = run_command(command, timeout=600 + 20 * duration, env=ros_env(N), sample=sample, every=every)
        vehicle_kib, supervisor_kib = peaks["vehicle"], peaks["supervisor"]

    def figure(pattern: str) -> float:
        match = re.search(pattern, stdout)
        return float(match.group(1)) if match else float("nan")

    return {
        "running": figure(r"running:\s+([\d.]+) steps/s"),
        "startup": figure(r"start-up:\s+([\d.]+) s"),
        "vehicle_mib": vehicle_kib / 1024,
        "supervisor_mib": supervisor_kib / 1024,
        "missed": figure(r"realtime: (\d+) of"),
        "periods": figure(r"of (\d+) control periods"),
        "held": figure(r"missed, (\d+) held"),
        "interval": figure(r"max period ([\d.]+) ms"),
        "age": figure(r"max neighbour age ([\d.]+) ms"),
    }


def run_bare(N: int, processes: int, steps: int) -> float:
    command = [sys.executable, str(ROOT / "bench/bare_rclpy.py"), "--N", str(N), "--processes", str(processes), "--steps", str(steps)]
    stdout, _ = run_command(command, timeout=900, env=ros_env(N))
    return float(json.loads(stdout.strip().splitlines()[-1])["steps_per_s"])


def bench_middleware(layouts: list[tuple[int, int]], duration: float, repeats: int) -> list[str]:
    """The platoon's lockstep rate against the bare rclpy limit, interleaved, median of ``repeats``."""
    rows = [
        "| N | vehicle processes | bare rclpy steps/s | platoon steps/s | platoon / bare | vehicle-steps/s | faster than real time |",
        "|---|---|---|---|---|---|---|",
    ]
    for N, processes in layouts:
        bare: list[float | None] = []
        ours: list[float | None] = []
        for repeat in range(repeats):
            bare.append(attempt(f"bare N={N} over {processes}, repeat {repeat + 1}", run_bare, N, processes, int(duration / 0.05)))
            platoon = attempt(f"platoon N={N} over {processes}, repeat {repeat + 1}", run_platoon, N, processes, duration)
            ours.append(None if platoon is None else platoon["running"])
        (b, bare_cell), (o, our_cell) = median_or_failed(bare), median_or_failed(ours)
        rows.append(f"| {N} | {processes} | {bare_cell} | {our_cell} | {o / b:.0%} | {o * N:.0f} | {o * 0.05:.1f}x |")
        print(rows[-1], file=sys.stderr, flush=True)
    return rows


#: Start-up layouts: (N, vehicle processes, --discovery).
STARTUP_LAYOUTS = [(30, 1, "ros"), (30, 2, "ros"), (30, 30, "ros"), (30, 30, "server"), (100, 100, "server")]


def bench_startup_memory(layouts: list[tuple[int, int, str]], duration: float) -> list[str]:
    rows = [
        "| N | vehicle processes | discovery | start-up to first step [s] | vehicle processes PSS [MiB] | per process [MiB] "
        "| supervisor PSS [MiB] |",
        "|---|---|---|---|---|---|---|",
    ]
    for N, processes, discovery in layouts:
        r = attempt(f"start-up N={N} over {processes} ({discovery})", run_platoon, N, processes, duration, "--discovery", discovery)
        if r is None:
            rows.append(f"| {N} | {processes} | {discovery} | failed | | | |")
            continue
        memory = f"{r['vehicle_mib']:.0f} | {r['vehicle_mib'] / processes:.1f} | {r['supervisor_mib']:.0f}"
        rows.append(f"| {N} | {processes} | {discovery} | {r['startup']:.1f} | {memory} |")
        print(rows[-1], file=sys.stderr, flush=True)
    return rows


def sleep_loop_misses(rate_hz: float, duration: float, timers: int = 1) -> tuple[int, int, float]:
    """The machine's own timer jitter: one Python thread sleeping to ``timers`` fixed-rate schedules.

    As a vehicle process's control loop (one thread for its vehicles; here the schedules' phases spread over a period), and
    counted as a vehicle counts its control periods: an interval between two calls of one schedule that rounds
    to two periods or more is a missed period, and a late schedule skips the periods it missed (as rcl's timers do).
    (periods, missed, longest interval [ms]), over every schedule.
    """
    period = 1 / rate_hz
    start = time.monotonic()
    due = [(start + period * (1 + j / timers), j) for j in range(timers)]
    heapq.heapify(due)
    last: list[float | None] = [None] * timers
    intervals: list[float] = []
    while True:
        deadline, j = heapq.heappop(due)
        time.sleep(max(deadline - time.monotonic(), 0.0))
        now = time.monotonic()
        if now - start >= duration:
            break
        previous, last[j] = last[j], now
        if previous is not None:
            intervals.append(now - previous)
        heapq.heappush(due, (next_deadline(deadline, now, period), j))  # late: on to the next period still ahead
    spans = np.array(intervals)
    periods = np.maximum(np.round(spans / period), 1)
    return int(periods.sum()), int((periods - 1).sum()), float(spans.max() * 1e3)


#: The vehicles' scheduling in the realtime rows: SCHED_FIFO at the launcher's default priority, and the default scheduler.
SCHEDULERS: dict[str, tuple[str, ...]] = {
    f" (SCHED_FIFO {DEFAULT_THREAD_PRIORITY})": (),
    " (default scheduler)": ("--thread-priority", "0"),
}


def bench_realtime(N: int, layouts: list[int], rate_hz: float, duration: float, repeats: int) -> list[str]:
    """Missed control periods of the platoon against sleep loops on the same machine, interleaved, ``repeats`` each.

    Misses come in bursts (the VM's hiccups: one run of 24000 periods had 54, the next 3), so a row gives the median
    share of periods missed and every run's.
    """
    runs: dict[str, list[dict[str, float] | None]] = {}
    names = {timers: f"(baseline: a Python sleep loop, {timers} schedule{'s' if timers > 1 else ''})" for timers in (1, N)}
    for repeat in range(repeats):
        for timers, name in names.items():
            periods, missed, longest = sleep_loop_misses(rate_hz, duration, timers)
            runs.setdefault(name, []).append({"periods": periods, "missed": missed, "interval": longest, "held": math.nan, "age": math.nan})
        for processes, (scheduler, flags) in itertools.product(layouts, SCHEDULERS.items()):
            what = f"realtime N={N} over {processes}{scheduler}, repeat {repeat + 1}"
            r = attempt(what, run_platoon, N, processes, duration, "--mode", "realtime", "--dt", str(1 / rate_hz), *flags)
            runs.setdefault(f"N = {N}, {processes} vehicle process{'es' if processes > 1 else ''}{scheduler}", []).append(r)
            if r is not None:
                print(f"{what}: {r['missed']:.0f} of {r['periods']:.0f} periods missed", file=sys.stderr, flush=True)
    rows = [
        "| run | rate | control periods (a run) | missed: median | missed: each run | held | longest control period [ms] "
        "| max neighbour age [ms] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, results in runs.items():
        done = [r for r in results if r is not None]
        if not done:
            rows.append(f"| {name} | {rate_hz:.0f} Hz | failed | | | | | |")
            continue
        shares = [r["missed"] / r["periods"] for r in done]
        each = ", ".join(f"{r['missed']:.0f}" for r in done) + (f" ({len(results) - len(done)} failed)" if len(done) < len(results) else "")
        held = "" if math.isnan(done[0]["held"]) else f"{sum(r['held'] for r in done):.0f}"
        age = max(r["age"] for r in done)
        rows.append(
            f"| {name} | {rate_hz:.0f} Hz | {done[0]['periods']:.0f} | {float(np.median(shares)):.3%} | {each} | {held} |"
            f" {max(r['interval'] for r in done):.1f} | {'' if math.isnan(age) else f'{age:.1f}'} |"
        )
    return rows


SECTIONS = ("core", "data", "middleware", "startup", "realtime")
LAYOUTS = "10x1,10x2,10x10,30x1,30x2,30x30,100x1,100x2,100x4"


def parse_layouts(text: str) -> list[tuple[int, int]]:
    """'100x1,100x4' -> [(100, 1), (100, 4)]: N vehicles over P vehicle processes."""
    layouts = []
    for item in text.split(","):
        n, _, processes = item.partition("x")
        layouts.append((int(n), int(processes)))
    return layouts


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="1 repeat of 20 s of sim time instead of 3 of 60 s")
    parser.add_argument("--sections", default=",".join(SECTIONS), help=f"comma list of {', '.join(SECTIONS)} (default: all)")
    parser.add_argument("--layouts", type=parse_layouts, default=parse_layouts(LAYOUTS), help=f"NxP list (default {LAYOUTS})")
    args = parser.parse_args()
    sections = set(args.sections.split(","))
    if unknown := sections - set(SECTIONS):
        parser.error(f"argument --sections: unknown {', '.join(sorted(unknown))}; choose from {', '.join(SECTIONS)}")
    duration = 20.0 if args.quick else 60.0
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}\n")
    if "core" in sections:
        print("\n".join(bench_sigma_min([1000, 3000, 10000, 100000], 3000 if args.quick else 4000)))
        print()
        print("| what | time | per step |\n|---|---|---|")
        print("\n".join(bench_reference(10000, 1000 if args.quick else 10000, 20)))
        print()
        print("\n".join(attempt("hot path", bench_hot_path, 4000 if args.quick else 40000) or ["hot path: failed"]))
        print()
    if "data" in sections:
        print(
            "\n".join(
                attempt("data path", bench_data_path, 100, 300.0 if args.quick else 750.0, 1 if args.quick else 3) or ["data path: failed"]
            )
        )
        print()
        grid = ["--N", "20,40,80,160", "--hp", "0,0.5", "--duration", "200" if args.quick else "600"]
        print("\n".join(attempt("sweep --jobs", bench_sweep_jobs, grid) or ["sweep --jobs: failed"]))
        print()
    if "middleware" in sections:
        print("\n".join(bench_middleware(args.layouts, duration, 1 if args.quick else 3)))
        print()
    if "startup" in sections:
        print("\n".join(bench_startup_memory(STARTUP_LAYOUTS, duration)))
        print()
    if "realtime" in sections:
        print("\n".join(bench_realtime(30, [1, 2], 20.0, duration, 1 if args.quick else 3)))
    if FAILURES:
        print("\n## Failures\n")
        print("\n".join(f"- {failure}" for failure in FAILURES))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
