"""What every user script starts and ends with: the project's .venv, and a quiet end on a closed pipe."""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

ROOT = Path(__file__).resolve().parents[1]
VENV = ROOT / ".venv"


def ensure_venv() -> None:
    """Run the calling script with .venv's interpreter, or say how to create it."""
    if Path(sys.prefix).resolve() == VENV.resolve():
        return
    python = VENV / "bin" / "python"
    if not python.exists():
        sys.stderr.write(f"platoon is not set up yet: run `make setup` in {ROOT} (or `make demo`).\n")
        sys.exit(1)
    os.execv(str(python), [str(python), *sys.argv])


#: The exit status of a tool whose output pipe was closed: 128 + SIGPIPE, as a shell tool's.
BROKEN_PIPE = 141


#: The exit status of a tool stopped by Ctrl-C: 128 + SIGINT, as a shell reports it.
INTERRUPTED = 130


def warn_in_one_line(program: str) -> None:
    """Warnings as a command line tool gives them, ``program: warning: ...`` on one line of stderr, not as Python's
    ``warnings`` module formats them for a programmer (the source file, its line number and the line itself)."""

    def show(
        message: Warning | str, category: type[Warning], filename: str, lineno: int, file: Any = None, line: str | None = None
    ) -> None:
        print(f"{program}: warning: {message}", file=file if file is not None else sys.stderr)

    warnings.showwarning = show


def exit_with(main: Callable[[], int]) -> NoReturn:
    """``sys.exit(main())``, without a traceback when the reader of stdout has gone (``... | head``) or the user
    pressed Ctrl-C (a tool that has something to finish first catches KeyboardInterrupt itself); warnings on one line."""
    # here, not at the top: this module runs before ensure_venv has made platoon_core importable
    from platoon_core.common.children import terminate_as_interrupt

    warn_in_one_line(Path(sys.argv[0]).name)
    try:
        with terminate_as_interrupt():  # SIGTERM as Ctrl-C; a tool with handlers of its own installs them in main
            code = main()
        sys.stdout.flush()
    except KeyboardInterrupt:
        sys.stderr.write(f"{Path(sys.argv[0]).name}: interrupted\n")
        code = INTERRUPTED
    except BrokenPipeError:
        # as Python's signal documentation advises: stdout to devnull, so that the flush at exit does not fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = BROKEN_PIPE
    sys.exit(code)
