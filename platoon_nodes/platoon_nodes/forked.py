"""Node processes forked from the launcher: one interpreter's imports, shared by every vehicle process.

A vehicle process started as a new interpreter spends about 0.9 s of CPU before its node exists (measured on this
2-core VM: 0.3 s to import rclpy, 0.6 s more for numpy, the messages and the vehicle module; the node and its DDS
participant 0.05 s). Over a discovery server, 30 such processes took 19 s to the first step and 100 kept both
cores busy for minutes. Forked from a launcher that has imported the vehicle module, but has started no thread and
no DDS participant (``rclpy.init`` runs in the child), a process costs only its node. Each child is still a process
of its own, with its own participant, session and PID; ``ps -o comm`` and ``top`` show its name ("vehicle 3-5"),
while its ``/proc`` command line and environment stay the launcher's.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import time
import traceback
from collections.abc import Callable, Mapping

#: prctl option that names the calling thread (what ps -o comm and top show; at most 15 bytes).
PR_SET_NAME = 15


class ForkedProcess:
    """A child running ``main(argv)`` in ``env``, with the part of Popen's interface the launcher uses."""

    def __init__(
        self, main: Callable[[list[str]], int], argv: list[str], env: Mapping[str, str], preexec_fn: Callable[[], None], name: str = ""
    ) -> None:
        self.args = argv
        self.returncode: int | None = None
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the child: never returns into the launcher's code
            code = 1
            try:
                code = _run_child(main, argv, env, preexec_fn, name)
            finally:
                os._exit(code)
        self.pid = pid

    def poll(self) -> int | None:
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while (code := self.poll()) is None:
            if deadline is not None and time.monotonic() >= deadline:
                raise subprocess.TimeoutExpired(self.args, timeout or 0.0)
            time.sleep(0.02)
        return code

    def send_signal(self, number: int) -> None:
        if self.poll() is None:
            os.kill(self.pid, number)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


def _run_child(main: Callable[[list[str]], int], argv: list[str], env: Mapping[str, str], preexec_fn: Callable[[], None], name: str) -> int:
    """The child's whole life: its own session and name, the launcher's signal handlers undone, ``main``'s exit code."""
    try:
        os.setsid()
        if name:
            ctypes.CDLL(None).prctl(PR_SET_NAME, name.encode()[:15])
        preexec_fn()
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, signal.SIG_DFL)
        os.environ.clear()
        os.environ.update(env)
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else 1
    except BaseException:
        traceback.print_exc()
        code = 1
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe: what was written is lost either way
            stream.flush()
    return code
