"""A run driven by the leader and the disturbances another run recorded reproduces it, for every leader kind."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from platoon_core.bagread import read_run
from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.contract import DEFAULT_WINDOW
from platoon_core.record import reference_run
from platoon_core.scenarios import LEADER_KINDS
from tests.helpers import HETEROGENEOUS

#: Each leader kind with options that move it within the run (a step and a brake at t = 0 included).
LEADERS = [
    "constant:speed=2",
    "step:speed=1",
    "step:speed=2,initial=1,time=0.5",
    "ramp:accel=1,initial=0.5,start=0,end=1",
    "sine:speed=1,amplitude=1,frequency=0.5",
    "brake:speed=2,decel=1,time=0",
]
assert {text.partition(":")[0] for text in LEADERS} == set(LEADER_KINDS)


def run(out: Path, name: str, *flags: str) -> Path:
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    args = parser.parse_args([*HETEROGENEOUS, "--duration", "2", *flags, "--out", str(out), "--name", name])
    reference_run(config_from_args(args, window=DEFAULT_WINDOW), out / name)
    return out / name


@pytest.mark.parametrize("leader", LEADERS)
def test_a_run_driven_by_a_recorded_run_reproduces_it(tmp_path: Path, leader: str) -> None:
    source = run(tmp_path, "a", "--leader", leader, "--disturbance", "worst:tf=1")
    copy = run(tmp_path, "b", "--leader", f"bag:{source}", "--disturbance", f"bag:{source}")
    a, b = read_run(source), read_run(copy)
    for field in a.states:
        np.testing.assert_allclose(b.states[field], a.states[field], rtol=1e-9, atol=1e-12, err_msg=field)
