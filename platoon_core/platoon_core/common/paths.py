"""Where a run or a tool writes: checked, and claimed atomically, before any work starts.

A bad --out or --name, a figure path in a missing directory or a name longer than the file system allows are
refused with the argument named, instead of a traceback after minutes of work or an empty directory left behind.

A run directory is *held* while anything writes into it: a shared ``flock`` on the directory itself, taken by the
tool that claimed it and by the bag's writer, released when they finish or die. Whatever removes a run directory
(a sweep re-running a partial point) first takes it exclusively, so a run still being written is never removed,
by this process or any other on the same file system.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from platoon_core.common.errors import ParameterError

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


class DirectoryHold:
    """A shared claim on a directory for as long as this process writes into it (see the module's docstring)."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self._fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_SH)  # waits only while a remover empties it
            if os.fstat(self._fd).st_ino != os.stat(directory).st_ino:  # removed (and perhaps made anew) meanwhile
                raise FileNotFoundError(f"{directory} was removed as it was claimed")
        except BaseException:
            os.close(self._fd)
            raise

    def release(self) -> None:
        if self._fd >= 0:
            # LOCK_UN, not only close: a child forked meanwhile shares the descriptor, and must not keep the claim
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = -1


#: The run directories this process claimed, held until it releases them (or ends).
_claimed: dict[Path, DirectoryHold] = {}


def claim_run_directory(out: str | Path, name: str) -> Path:
    """Create out/name, atomically, and hold it: of two runs given the same --out and --name, exactly one gets it."""
    check_name(name)
    directory = check_output_directory("out", out) / name
    try:
        directory.mkdir()
        _claimed[directory] = DirectoryHold(directory)
    except FileExistsError as error:
        raise ParameterError("name", f"{directory} exists already; choose another --name or --out") from error
    except OSError as error:
        raise ParameterError("out", f"cannot create the run directory {directory}: {error.strerror or error}") from error
    return directory


def release_run_directory(directory: Path) -> None:
    """Let go of a claimed run directory, and remove it if nothing was written into it (stopped before its bag existed)."""
    if (hold := _claimed.pop(directory, None)) is not None:
        hold.release()
    with contextlib.suppress(OSError):  # rmdir fails, as it should, on a directory that holds a bag
        directory.rmdir()


def claimed_here(directory: Path) -> bool:
    """Whether this process claimed the run directory (:func:`claim_run_directory`) and holds it still."""
    return directory in _claimed


def being_written(directory: Path) -> bool:
    """Whether a process (this one included) holds the run directory: a run or a bag writer still at work in it."""
    try:
        fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # closing the only descriptor of this open file releases what it took
    return False


def remove_run_directory(directory: Path) -> bool:
    """Remove a run directory that nothing holds (True, also if it is gone); False, and nothing removed, while held."""
    try:
        fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY)
    except FileNotFoundError:
        return True
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        if os.fstat(fd).st_ino != os.stat(directory).st_ino:  # removed and made anew meanwhile: look again
            return False
        shutil.rmtree(directory)
        return True
    except FileNotFoundError:  # removed by another remover meanwhile
        return True
    except OSError as error:
        if error.errno == errno.ENOTEMPTY:  # a file made in it meanwhile (an analysis's metrics): look again
            return False
        raise
    finally:
        os.close(fd)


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


@contextlib.contextmanager
def replaced_whole(path: Path) -> Iterator[Path]:
    """A temporary file beside ``path`` to write, which then replaces ``path`` in one rename.

    A reader (another sweep's analysis, a resumed one) never sees half a file, and two writers at once leave one
    whole file, not a mix. If the block fails, ``path`` is as it was and no temporary file is left. The temporary
    name keeps the suffix, for writers that choose the format by it (matplotlib).
    """
    temporary = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield temporary
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError):
            temporary.unlink()
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``path`` whole or not at all (:func:`replaced_whole`)."""
    with replaced_whole(path) as temporary:
        temporary.write_text(text)


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write ``path`` whole or not at all (:func:`replaced_whole`)."""
    with replaced_whole(path) as temporary:
        temporary.write_bytes(data)
