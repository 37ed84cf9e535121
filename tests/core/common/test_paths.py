"""Run directories: claimed atomically, held while anything writes into them, removed only when nothing does."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from platoon_core.bag.writer import BagWriter
from platoon_core.common import paths
from platoon_core.common.errors import ParameterError
from platoon_core.common.paths import (
    being_written,
    claim_run_directory,
    release_run_directory,
    remove_run_directory,
    replaced_whole,
    write_bytes_atomic,
    write_text_atomic,
)


@contextmanager
def held_by_another_process(out: Path, name: str) -> Iterator[subprocess.Popen[str]]:
    """A process that claims out/name, as spawn_platoon.py or simulate.py do, and holds it until it is killed."""
    code = textwrap.dedent(
        f"""
        import sys, time
        from platoon_core.common.paths import claim_run_directory
        claim_run_directory({str(out)!r}, {name!r})
        print("claimed", flush=True)
        time.sleep(600)
        """
    )
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "claimed\n"
        yield holder
    finally:
        holder.kill()
        holder.wait()


def test_a_run_directory_is_claimed_by_one_run_only(tmp_path: Path) -> None:
    directory = claim_run_directory(tmp_path, "run")
    with pytest.raises(ParameterError, match="exists already") as refused:
        claim_run_directory(tmp_path, "run")
    assert refused.value.name == "name"
    release_run_directory(directory)
    assert not directory.exists(), "a claim let go before anything was written leaves nothing behind"


def test_a_directory_held_by_another_process_is_not_removed_until_that_process_ends(tmp_path: Path) -> None:
    with held_by_another_process(tmp_path, "run") as holder:
        (tmp_path / "run" / "partial.mcap").write_bytes(b"\x89MCAP0\r\n")
        assert being_written(tmp_path / "run")
        assert not remove_run_directory(tmp_path / "run")
        assert (tmp_path / "run" / "partial.mcap").exists()
        holder.send_signal(signal.SIGKILL)  # even a killed writer lets go: the kernel drops its lock
        holder.wait()
        assert not being_written(tmp_path / "run")
        assert remove_run_directory(tmp_path / "run") and not (tmp_path / "run").exists()


def test_a_bag_writer_holds_its_directory_until_it_is_closed(tmp_path: Path) -> None:
    bag = BagWriter(tmp_path / "bag")
    assert being_written(tmp_path / "bag") and not remove_run_directory(tmp_path / "bag")
    bag.close()
    assert not being_written(tmp_path / "bag")
    assert remove_run_directory(tmp_path / "bag")


def test_a_released_claim_is_no_longer_held_by_the_children_forked_while_it_was(tmp_path: Path) -> None:
    """spawn_platoon.py forks vehicle processes after it claims the run: they share the lock's open file."""
    directory = claim_run_directory(tmp_path, "run")
    (directory / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    child = os.fork()
    if child == 0:  # the fork: holds every descriptor of its parent, the claim's too, until it is killed
        time.sleep(600)
        os._exit(0)
    try:
        assert being_written(directory)
        release_run_directory(directory)
        assert not being_written(directory)
    finally:
        os.kill(child, signal.SIGKILL)
        os.waitpid(child, 0)


def test_removing_a_directory_that_is_gone_is_done(tmp_path: Path) -> None:
    assert remove_run_directory(tmp_path / "never-made")


@pytest.mark.parametrize("writer", ["text", "bytes"])
def test_a_file_written_whole_replaces_the_old_one_in_one_step_and_a_failed_write_leaves_it(tmp_path: Path, writer: str) -> None:
    target = tmp_path / "metrics.json"
    write = write_text_atomic if writer == "text" else lambda path, text: write_bytes_atomic(path, text.encode())
    write(target, "old")
    write(target, "new")
    assert target.read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["metrics.json"]
    with pytest.raises(ZeroDivisionError), replaced_whole(target) as temporary:
        temporary.write_text("half")
        raise ZeroDivisionError
    assert target.read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["metrics.json"], "no temporary file left"


def test_a_run_directory_that_gains_a_file_as_it_is_removed_is_looked_at_again(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    directory = tmp_path / "run"
    directory.mkdir()

    def interrupted_rmtree(path: Path) -> None:
        raise OSError(errno.ENOTEMPTY, "Directory not empty", str(path))

    monkeypatch.setattr(paths.shutil, "rmtree", interrupted_rmtree)
    assert remove_run_directory(directory) is False, "not removed: the caller looks again"
