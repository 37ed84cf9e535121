"""Running the project's scripts as real processes from tests."""

from __future__ import annotations

import contextlib
import ctypes
import importlib
import io
import os
import resource
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from platoon_core.bag.writer import typestore
from platoon_core.graph.authentication import RunKey
from platoon_core.run.bagread import RecordedRun, read_run
from platoon_nodes import middleware
from platoon_nodes.process import DEFAULT_THREAD_PRIORITY, fifo_scheduling_refused
from tests.rosbag2_rules import rosbag2_violations
from tests.scenarios import HETEROGENEOUS

__all__ = ["HETEROGENEOUS"]  # most end-to-end tests take it from here

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"


#: prctl(2): drop a capability from the bounding set, so that a program the process executes never has it.
PR_CAPBSET_DROP, CAP_SYS_NICE = 24, 23


def without_realtime_permission() -> None:
    """In a child before exec: no CAP_SYS_NICE (root has it whatever its limits) and RLIMIT_RTPRIO 0."""
    ctypes.CDLL(None, use_errno=True).prctl(PR_CAPBSET_DROP, CAP_SYS_NICE, 0, 0, 0)  # fails harmlessly if not root
    resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))


#: Why this machine refuses SCHED_FIFO at the default priority (None: it grants it; CI runs as root).
FIFO_REFUSAL = fifo_scheduling_refused(DEFAULT_THREAD_PRIORITY)
#: How the vehicles' control loops run by default here.
DEFAULT_SCHEDULER = "SCHED_OTHER" if FIFO_REFUSAL else f"SCHED_FIFO {DEFAULT_THREAD_PRIORITY}"
#: Marks a test of SCHED_FIFO as it runs where the system grants it.
FIFO_PERMITTED = pytest.mark.skipif(
    FIFO_REFUSAL is not None, reason="SCHED_FIFO needs root, CAP_SYS_NICE or RLIMIT_RTPRIO >= 50 (CI runs as root)"
)


def run_script(name: str, *args: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    """Run scripts/<name> with the venv's interpreter; capture its output."""
    return subprocess.run([sys.executable, str(SCRIPTS / name), *args], capture_output=True, text=True, timeout=timeout)


#: The scripts whose ``main`` lives in a package module: they import it only when run, after their checks of the
#: machine (``spawn_platoon.py`` also times its own start).
SCRIPT_MAINS = {"spawn_platoon.py": "platoon_nodes.launch"}


def script_main(name: str) -> Callable[[list[str]], int]:
    """The ``main(argv)`` that ``scripts/<name>`` runs."""
    if str(SCRIPTS) not in sys.path:
        sys.path.insert(0, str(SCRIPTS))
    main: Callable[[list[str]], int] = importlib.import_module(SCRIPT_MAINS.get(name, name.removesuffix(".py"))).main
    return main


def script_here(name: str, *args: str) -> subprocess.CompletedProcess[str]:
    """``scripts/<name> ARGS`` in this process, as ``run_script`` gives it: the script's own ``main`` (its parser,
    its checks, its work), its exit status and what it wrote to stdout and stderr, without an interpreter's start
    and imports (about 1 s a case). An exception ``main`` lets out, the traceback a user would see, fails the test
    here. ``run_script`` tests the script as a process: one case of each script's refusals stays one."""
    out, err = io.StringIO(), io.StringIO()
    argv = sys.argv
    sys.argv = [str(SCRIPTS / name), *args]  # argparse names the program after it
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = script_main(name)(list(args))
            except SystemExit as exit:  # argparse's error, or a script's own sys.exit
                if isinstance(exit.code, str):
                    err.write(exit.code + "\n")  # as the interpreter prints it
                code = exit.code if isinstance(exit.code, int) else 0 if exit.code is None else 1
    finally:
        sys.argv = argv
    return subprocess.CompletedProcess([name, *args], code, out.getvalue(), err.getvalue())


def simulate_here(*args: str) -> int:
    """``simulate.py ARGS`` in this process (see ``script_here``), its output where the test's goes."""
    return script_main("simulate.py")(list(args))


def default_receive_buffer() -> int:
    """The kernel's default socket receive buffer (net.core.rmem_default) [bytes]."""
    return int(Path("/proc/sys/net/core/rmem_default").read_text())


def children_of(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    return [int(p) for p in out]


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def assert_readable_by_rosbags_and_mcap(directory: Path) -> int:
    """Every message decodes with rosbags and with the mcap library, and the bag keeps every rule of rosbag2 kilted."""
    assert rosbag2_violations(directory) == []
    with AnyReader([directory], default_typestore=typestore()) as reader:
        count = sum(1 for connection, _, raw in reader.messages() if reader.deserialize(raw, connection.msgtype) is not None)
    with open(next(directory.glob("*.mcap")), "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert sum(1 for _ in reader.iter_decoded_messages()) == count
    return count


def relative_error(a: np.ndarray, b: np.ndarray) -> float:
    scale = np.maximum(np.abs(b), 1e-300)
    return float(np.nanmax(np.abs(a - b) / scale))


def assert_equals_reference(bag: Path, *flags: str) -> RecordedRun:
    """The network's run in ``bag`` recorded every step once and equals simulate.py's run of the same ``flags``."""
    assert simulate_here(*flags, "--out", str(bag.parent), "--name", f"{bag.name}-reference") == 0
    run, ref = read_run(bag), read_run(bag.parent / f"{bag.name}-reference")
    assert (run.counts == 1).all(), "every step of every vehicle (and of the leader) exactly once"
    for name in run.states:
        assert relative_error(run.states[name], ref.states[name]) <= 1e-9, name
    return run


def start_spawn(out: Path, name: str, *flags: str) -> subprocess.Popen[str]:
    """spawn_platoon.py in the background, recording to out/name."""
    return subprocess.Popen(
        [sys.executable, str(SCRIPTS / "spawn_platoon.py"), *flags, "--out", str(out), "--name", name, "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def interrupt(
    spawn: subprocess.Popen[str], when_ready: Callable[[], object], how: signal.Signals = signal.SIGINT
) -> tuple[list[int], str, str]:
    """Ctrl-C (SIGINT), or ``how``, to a spawn_platoon.py once ``when_ready()`` returns; its children then, and its output."""
    try:
        when_ready()
        started = children_of(spawn.pid)
        spawn.send_signal(how)
        out, err = spawn.communicate(timeout=60)
    finally:
        if spawn.poll() is None:
            spawn.kill()
            spawn.wait()
    return started, out, err


@contextlib.contextmanager
def live_platoon(out: Path, *flags: str, name: str = "live") -> Iterator[subprocess.Popen[str]]:
    """A platoon running while the block runs; stopped with SIGINT (as Ctrl-C) afterwards, and checked to end so."""
    spawn = start_spawn(out, name, *flags)
    try:
        yield spawn
    finally:
        spawn.send_signal(signal.SIGINT)
        out, err = "", ""
        try:
            out, err = spawn.communicate(timeout=60)
        finally:
            if spawn.poll() is None:
                spawn.kill()
                spawn.wait()
    assert spawn.returncode == 130, f"Ctrl-C ends a run with 130, got {spawn.returncode}\n{out[-2000:]}\n{err[-2000:]}"


def wait_for_steps(directory: Path, minimum_messages: int, timeout: float = 60) -> None:
    """Wait until the bag's metadata reports some progress."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            info = yaml.safe_load((directory / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
            if info["message_count"] >= minimum_messages:
                return
        except (OSError, TypeError, KeyError):
            pass
        time.sleep(0.2)
    raise AssertionError("the run made no progress")


def assert_one_time_base(directory: Path) -> None:
    """Every message of the bag on the run's one clock, and in the lane frame.

    Lockstep (and reference): log time = header stamp = the simulated time the message stands for (a state or
    /clock at step * dt, a disturbance at its first step, the config at 0), the log times spanning the simulated
    duration, the poses at POSES_RATE_HZ of simulated time with the states' positions. Realtime: stamps and log
    times on the wall clock, a message logged after it was stamped.
    """
    from platoon_core.bag.file import BagContents, bag_file
    from platoon_core.graph.streams import pose_steps
    from platoon_core.run.bagread import read_run

    run = read_run(directory)
    config = run.config
    lockstep = config.mode == "lockstep"
    stamps: dict[str, list[tuple[int, int]]] = {}
    poses: list[tuple[int, Any]] = []
    for topic, msgtype, log_time, data in BagContents(bag_file(directory)).messages():
        message: Any = typestore().deserialize_cdr(data, msgtype)
        header = message.clock if msgtype == "rosgraph_msgs/msg/Clock" else message.header.stamp
        stamp = header.sec * 10**9 + header.nanosec
        stamps.setdefault(msgtype.rsplit("/", 1)[1], []).append((stamp, log_time))
        if msgtype != "rosgraph_msgs/msg/Clock":
            assert message.header.frame_id == "platoon", f"{topic}: frame_id {message.header.frame_id!r}"
        if hasattr(message, "step"):
            assert message.run_id == config.run_id, topic
            if lockstep:
                assert stamp == round(message.step * config.dt * 1e9), f"{topic} step {message.step}: stamped {stamp}"
        if msgtype.endswith("PoseArray"):
            poses.append((stamp, [p.position.x for p in message.poses]))
    pairs = [pair for values in stamps.values() for pair in values]
    if lockstep:
        assert all(stamp == log for stamp, log in pairs), [(kind, v[:3]) for kind, v in stamps.items()]
        logs = [log for _, log in pairs]
        assert min(logs) == 0 and max(logs) == round(config.num_steps * config.dt * 1e9), "the log spans the simulated run"
        assert stamps["PlatoonConfig"] == [(0, 0)]
        expected = pose_steps(config.dt, 0, config.num_steps)
        assert [stamp for stamp, _ in poses] == [round(k * config.dt * 1e9) for k in expected], "poses at 10 Hz of sim time"
        for (_, xs), k in zip(poses, expected):
            assert np.array_equal(xs, run.states["position"][:, k]), f"poses of step {k}"
    else:
        assert all(log >= stamp > 1e18 for kind, values in stamps.items() if kind != "PlatoonConfig" for stamp, log in values)
        assert max(log - stamp for stamp, log in pairs) < 5e9, "logged within seconds of being stamped"


def key_file(directory: Path, name: str = "run.key") -> str:
    """A new run key's file in ``directory``, as every host of one split run is given it (``--run-key``)."""
    path = directory / name
    RunKey.generate().write(path)
    return str(path)


def held_run(tmp_path: Path, flags: list[str], attacker: list[str], ready: Callable[[str], object]) -> tuple[RecordedRun, str]:
    """A run (run ID "victim", 5 vehicles) held at its start while ``attacker`` attacks it, then compared with the reference.

    Vehicles 1-4 and the recorder start first and wait for vehicle 5, so whatever the attacker (a command, in its
    own process on the domain) sends before its first line of output reaches them as live data to matched
    readers. ``ready`` checks that line; vehicle 5 starts after it. Asserts that both runs complete and that the
    run equals the reference to 1e-9 with every state recorded once; returns the recorded run and the
    launcher's output. The attacker is ended (its stdin closed) in every case.
    """
    shared = [*flags, "--run-id", "victim", "--run-key", key_file(tmp_path)]
    victim = start_spawn(tmp_path, "victim", *shared, "--vehicles", "1-4")
    attack = subprocess.Popen(
        attacker, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT, env=middleware.environment(os.environ)
    )
    try:
        assert attack.stdout is not None
        ready(attack.stdout.readline())
        last = run_script("spawn_platoon.py", *shared, "--vehicles", "5-5", "--no-supervisor", "--quiet")
        out, err = victim.communicate(timeout=120)
    finally:
        attack.communicate("", timeout=30)
        for process in (victim, attack):
            if process.poll() is None:
                process.kill()
                process.wait()
    assert last.returncode == 0, last.stdout + last.stderr
    assert victim.returncode == 0, out + err
    return assert_equals_reference(tmp_path / "victim", *flags), out


def start_sweep(*args: str) -> subprocess.Popen[str]:
    """sweep.py in a session of its own, as a shell starts a job: its process group is the terminal's Ctrl-C target."""
    command = [sys.executable, str(SCRIPTS / "sweep.py"), *args]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def descendants(pid: int) -> list[int]:
    """Every process below ``pid``: its children, theirs, and so on."""
    found, queue = [], [pid]
    while queue:
        children = children_of(queue.pop())
        found += children
        queue += children
    return found


def stop_and_wait(sweep: subprocess.Popen[str], how: str, within: float) -> tuple[str, str]:
    """Stop the sweep as a user would (SIGTERM to it, or Ctrl-C to its process group); it must end ``within`` s."""
    if how == "ctrl-c":
        os.killpg(sweep.pid, signal.SIGINT)
    else:
        sweep.send_signal(signal.SIGTERM)
    try:
        return sweep.communicate(timeout=within)
    finally:
        if sweep.poll() is None:
            os.killpg(sweep.pid, signal.SIGKILL)
            sweep.wait()


def assert_all_ended(pids: list[int]) -> None:
    """Every process has ended, at most a moment after the sweep (multiprocessing's resource tracker ends once its
    last client has)."""
    deadline = time.monotonic() + 5
    while (left := [pid for pid in pids if alive(pid)]) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not left, [cmdline(pid) for pid in left]


def wait_for(condition: Callable[[], object], timeout: float = 60) -> None:
    """Poll ``condition`` every 0.1 s until it holds; fail the test after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.1)


def assert_ends_on_signal(command: list[str], how: signal.Signals, ready: Callable[[subprocess.Popen[str]], object]) -> None:
    """``command``, once ``ready(process)`` returns (it waits for something), ends on ``how`` within 2 s: exit 130,
    no traceback."""
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready(process)
        asked = time.monotonic()
        process.send_signal(how)
        _, err = process.communicate(timeout=10)
        assert process.returncode == 130 and time.monotonic() - asked < 2 and "Traceback" not in err, err
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
