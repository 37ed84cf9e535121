"""Where a run or a tool writes: checked, and claimed atomically, before any work starts.

A bad --out or --name, a figure path in a missing directory or a name longer than the file system allows are
refused with the argument named, instead of a traceback after minutes of work or an empty directory left behind.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from platoon_core.params import ParameterError

#: The bag's MCAP file is NAME_0.mcap: a name leaves room for that suffix within the file system's 255 bytes.
MCAP_SUFFIX = "_0.mcap"
NAME_MAX = 255 - len(MCAP_SUFFIX)


def check_name(name: str) -> None:
    """A run name is one plain directory name that leaves room for its MCAP file's name."""
    if "/" in name or "\0" in name or name in ("", ".", ".."):
        raise ParameterError("name", f"must be a plain directory name, got {name!r}")
    if (size := len(os.fsencode(name))) > NAME_MAX:
        raise ParameterError("name", f"must be at most {NAME_MAX} bytes (the bag's file is NAME{MCAP_SUFFIX}), got {size}")


def check_output_directory(argument: str, directory: str | Path) -> Path:
    """A directory that exists or can be made, and can be written to; made here."""
    path = Path(directory)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError as error:
        raise ParameterError(argument, f"{path} is a file, not a directory") from error
    except OSError as error:
        raise ParameterError(argument, f"cannot create the directory {path}: {error.strerror or error}") from error
    if not os.access(path, os.W_OK | os.X_OK):
        raise ParameterError(argument, f"cannot write into {path}")
    return path


def claim_run_directory(out: str | Path, name: str) -> Path:
    """Create out/name, atomically: of two runs given the same --out and --name, exactly one gets it."""
    check_name(name)
    directory = check_output_directory("out", out) / name
    try:
        directory.mkdir()
    except FileExistsError as error:
        raise ParameterError("name", f"{directory} exists already; choose another --name or --out") from error
    except OSError as error:
        raise ParameterError("out", f"cannot create the run directory {directory}: {error.strerror or error}") from error
    return directory


def release_run_directory(directory: Path) -> None:
    """Remove a claimed run directory if nothing was written into it (the run stopped before its bag existed)."""
    with contextlib.suppress(OSError):  # rmdir fails, as it should, on a directory that holds a bag
        directory.rmdir()


def check_output_file(argument: str, path: str | Path) -> Path:
    """A file that can be written: its directory exists and is writable, and it is not a directory."""
    file = Path(path)
    parent = file.parent if str(file.parent) else Path(".")
    if file.is_dir():
        raise ParameterError(argument, f"{file} is a directory; give a file name")
    if not parent.is_dir():
        raise ParameterError(argument, f"the directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ParameterError(argument, f"cannot write into {parent}")
    return file
