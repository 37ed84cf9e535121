"""Fuzzing the bags: a real bag cut at any byte or with any bytes flipped is read, named partial, or refused.

What must never happen: a traceback from a tool, or a damaged bag read back as if it were whole (wrong states,
or fewer of them, with nothing saying so).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.bag.file import BagError
from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.graph.streams import DEFAULT_WINDOW
from platoon_core.run.bagread import RecordedRun, read_run
from platoon_core.run.record import reference_run
from tests.helpers import SCRIPTS

sys.path.insert(0, str(SCRIPTS))
import analyze
import bag_info

from tests.fuzzing import budget


@pytest.fixture(scope="module")
def original(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RecordedRun]:
    """A real bag of several chunks (N = 8, 1200 steps, noise on every vehicle)."""
    out = tmp_path_factory.mktemp("fuzzed-bags")
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    args = parser.parse_args(["--N", "8", "--duration", "60", "--disturbance", "noise", "--out", str(out), "--name", "good"])
    reference_run(config_from_args(args, window=DEFAULT_WINDOW), out / "good")
    return out / "good", read_run(out / "good")


def mutated(original: Path, data: bytes, name: str) -> Path:
    copy = original.parent / name
    if copy.exists():
        shutil.rmtree(copy)
    shutil.copytree(original, copy)
    next(copy.glob("*.mcap")).write_bytes(data)
    return copy


def assert_said_or_whole(bag: Path, whole: RecordedRun) -> None:
    """read_run refuses the bag, or its states are the original's where it has them, and it says partial if any is missing."""
    try:
        run = read_run(bag)
    except BagError:
        return
    present = run.counts > 0
    for field in whole.states:
        assert np.array_equal(run.states[field][present], whole.states[field][present]), f"{field} changed unseen"
    if run.partial is None:
        assert np.array_equal(run.counts, whole.counts), "states missing, and the bag not said to be partial"
    for tool, argv in ((bag_info.main, [str(bag)]), (analyze.main, [str(bag), "--threshold", "0.01"])):
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            code = tool(argv)
        assert code in (0, 2, 3), f"{tool.__module__} exited {code}"
        assert (code == 3) == (run.partial is not None) or code == 2


@budget(40)
@given(cut=st.floats(0.0, 1.0))
def test_a_bag_cut_anywhere(original: tuple[Path, RecordedRun], cut: float) -> None:
    path, whole = original
    data = next(path.glob("*.mcap")).read_bytes()
    assert_said_or_whole(mutated(path, data[: int(cut * len(data))], "cut"), whole)


@budget(60)
@given(flips=st.lists(st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.integers(1, 255)), min_size=1, max_size=3))
def test_a_bag_with_bytes_flipped_anywhere(original: tuple[Path, RecordedRun], flips: list[tuple[float, int]]) -> None:
    path, whole = original
    data = bytearray(next(path.glob("*.mcap")).read_bytes())
    for where, mask in flips:
        data[int(where * len(data))] ^= mask
    assert_said_or_whole(mutated(path, bytes(data), "flipped"), whole)
