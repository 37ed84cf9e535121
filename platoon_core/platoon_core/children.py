"""Child processes that end with their parent, whichever way the parent ends."""

from __future__ import annotations

import ctypes
import signal

#: prctl's option for the signal a process gets when its parent dies (linux/prctl.h).
PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """In a child (before exec, or a pool worker at its start): get SIGTERM when the parent dies, even by SIGKILL."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
