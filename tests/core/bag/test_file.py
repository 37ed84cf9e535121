"""A bag whose file ends early: still being recorded while its recorder holds the run directory, else cut short."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from platoon_core.bag.file import STILL_RECORDING, BagContents, BagError, bag_file, being_recorded
from platoon_core.bag.salvage import salvage
from platoon_core.bag.writer import BagWriter
from platoon_core.graph.qos import Qos
from tests.helpers import ROOT

#: Messages a test recorder writes, each a chunk of its own: they reach the file as they are written.
PAYLOADS = 40


def record(directory: Path) -> BagWriter:
    """A bag written as a recorder writes it, left open (its recorder still at work)."""
    bag = BagWriter(directory, chunk_size=512, compression=False)
    bag.add_topic("/noise", "std_msgs/msg/String", Qos())
    for i in range(PAYLOADS):
        bag.write("/noise", i + 1, os.urandom(600))
    bag._writer.flush()  # every chunk on disk: the writer thread is idle and the file stands still while a test reads it
    return bag


def write_bag_and_die(directory: Path) -> None:
    """A bag whose recorder ended without closing it, as a SIGKILL leaves it."""
    code = "import os, sys\nfrom tests.core.bag.test_file import record\nrecord(sys.argv[1])._stream.flush()\nos._exit(0)\n"
    subprocess.run([sys.executable, "-c", code, str(directory)], check=True, timeout=60, cwd=ROOT)


def test_a_bag_being_recorded_says_so_where_it_ends(tmp_path: Path) -> None:
    bag = record(tmp_path / "live")
    try:
        assert being_recorded(tmp_path / "live") is True
        contents = BagContents(bag_file(tmp_path / "live"))
        assert sum(1 for _ in contents.messages()) <= PAYLOADS
        assert contents.truncated is not None and contents.truncated.startswith(STILL_RECORDING)
        assert contents.damage() == contents.truncated, "nothing is damaged: the rest is still to be written"
    finally:
        bag.close()
    closed = BagContents(bag_file(tmp_path / "live"))
    assert sum(1 for _ in closed.messages()) == PAYLOADS and closed.truncated is None


def test_a_bag_whose_recorder_died_is_cut_short_not_being_recorded(tmp_path: Path) -> None:
    write_bag_and_die(tmp_path / "dead")
    assert being_recorded(tmp_path / "dead") is False
    contents = BagContents(bag_file(tmp_path / "dead"))
    list(contents.messages())
    assert contents.truncated is not None and STILL_RECORDING not in contents.truncated
    assert STILL_RECORDING not in (contents.damage() or "")


def test_a_bag_being_recorded_is_not_salvaged(tmp_path: Path) -> None:
    """Salvage replaces the file: a recorder still at work would write on into the file it replaced."""
    bag = record(tmp_path / "live")
    try:
        before = bag_file(tmp_path / "live").read_bytes()
        with pytest.raises(BagError, match=STILL_RECORDING):
            salvage(tmp_path / "live", "supervisor_lost", "killed")
        assert bag_file(tmp_path / "live").read_bytes() == before
    finally:
        bag.close()
    write_bag_and_die(tmp_path / "dead")
    assert 0 < salvage(tmp_path / "dead", "supervisor_lost", "killed") <= PAYLOADS
