"""How a tool's processes start and end: pools forked at once, children with their parent, whichever way it ends;
a tool on SIGTERM as on Ctrl-C."""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any

#: prctl's option for the signal a process gets when its parent dies (linux/prctl.h).
PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """In a child (before exec, or a pool worker at its start): get SIGTERM when the parent dies, even by SIGKILL."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def end_session(process: subprocess.Popen[Any], grace: float) -> None:
    """End a child started in a session of its own (``start_new_session``) and everything it started: SIGTERM to the
    session, SIGKILL after ``grace`` seconds."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGTERM)
    try:
        process.wait(timeout=grace)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()


def forked_pool(jobs: int, initializer: Callable[[], None] | None = None) -> ProcessPoolExecutor:
    """A pool of ``jobs`` worker processes, all forked now: call it while this process has one thread (a fork with
    another thread holding a lock could leave the child stuck on it). A forked worker has every module its parent
    imported, where a spawned one spends 0.7 s importing them (BENCHMARKS.md)."""
    pool = ProcessPoolExecutor(jobs, mp_context=get_context("fork"), initializer=initializer)
    pool.submit(int).result()  # a fork pool starts every worker with its first task
    return pool


@contextlib.contextmanager
def stop_signals_to(handler: Callable[[int, Any], None]) -> Iterator[None]:
    """SIGINT and SIGTERM handled by ``handler`` here, the handlers before back after."""
    previous = {number: signal.signal(number, handler) for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for number, before in previous.items():
            signal.signal(number, before)


@contextlib.contextmanager
def interrupt_at_checks() -> Iterator[Callable[[], None]]:
    """SIGINT and SIGTERM are noted, and the check this yields raises KeyboardInterrupt once one came (the handlers
    before are back after).

    For work that checks between its parts (a reference run: every step, every chunk of its bag): the stop then never
    lands inside a lock that a writer's thread shares: a KeyboardInterrupt raised between a lock's acquire and the
    block that releases it leaves it held, and the bag's close would wait on it for good.
    """
    came: list[int] = []

    def note(signum: int, _frame: object) -> None:
        came.append(signum)

    def check() -> None:
        if came:
            raise KeyboardInterrupt

    with stop_signals_to(note):
        yield check


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """SIGINT and SIGTERM alike raise KeyboardInterrupt here, the handlers before are back after.

    A service manager or a shell's ``kill`` stops a tool with SIGTERM; ending it as Ctrl-C does lets it finish what
    it writes (a bag says ``interrupted``) and exit 130, instead of dying in the middle of a file.
    """

    def stop(_signum: int, _frame: object) -> None:
        raise KeyboardInterrupt

    with stop_signals_to(stop):
        yield
