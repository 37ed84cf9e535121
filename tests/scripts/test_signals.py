"""A tool ends on SIGINT and SIGTERM alike while it works: exit 130, "interrupted", no traceback (scripts/_venv.py)."""

from __future__ import annotations

import signal
import sys
import time

import pytest

from tests.helpers import SCRIPTS, assert_ends_on_signal


@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM])
def test_theory_ends_on_a_signal_in_the_middle_of_its_computation(how: signal.Signals) -> None:
    """The exact leader step of 300 vehicles takes minutes: the signal ends it within 2 s."""
    command = [sys.executable, str(SCRIPTS / "theory.py"), "step", "--hp", "0", "--N", "300", "--model", "continuous"]
    assert_ends_on_signal(command, how, lambda _: time.sleep(2))
