"""A run driven by the leader and the disturbances another run recorded reproduces it, for every leader kind;
a recording that lacks a step the run needs is refused, naming the flag and the step."""

from __future__ import annotations

import argparse
import uuid
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from mcap.reader import make_reader

from platoon_core.bag.writer import BagWriter
from platoon_core.cli.run_flags import add_run_arguments, config_from_args
from platoon_core.common.errors import ParameterError
from platoon_core.graph.cdr import StateCodec
from platoon_core.graph.contract import STATE_TYPE
from platoon_core.graph.qos import Qos
from platoon_core.graph.streams import DEFAULT_WINDOW
from platoon_core.run.bagread import read_run
from platoon_core.run.record import reference_run
from platoon_core.scenarios import LEADER_KINDS
from tests.fuzzing import budget
from tests.helpers import HETEROGENEOUS, run_script

#: Each leader kind with options that move it within the run (a step and a brake at t = 0 included).
LEADERS = [
    "constant:speed=2",
    "step:speed=1",
    "step:speed=2,initial=1,time=0.5",
    "ramp:accel=1,initial=0.5,start=0,end=1",
    "sine:speed=1,amplitude=1,frequency=0.5",
    "brake:speed=2,decel=1,time=0",
    "emergency:speed=2,friction=0.3,time=0.5",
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


def without_states(source: Path, copy: Path, missing: set[tuple[int, int]]) -> Path:
    """A copy of the bag at ``source`` lacking the states of ``missing``: (vehicle, step) pairs."""
    run_id = read_run(source).config.run_id
    codec = StateCodec(run_id)
    writer = BagWriter(copy)
    topics: set[str] = set()
    with open(next(source.glob("*.mcap")), "rb") as stream:
        for schema, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            if channel.topic not in topics:
                writer.add_topic(channel.topic, schema.name if schema else "", Qos())
                topics.add(channel.topic)
            if schema is not None and schema.name == STATE_TYPE and codec.belongs(message.data):
                index, step, _, _ = codec.decode(message.data)
                if (index, step) in missing:
                    continue
            writer.write(channel.topic, message.log_time, message.data)
    writer.close()
    return copy


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A recorded run of 5 vehicles over 20 steps: a moving leader, noise on every vehicle."""
    return run(
        tmp_path_factory.mktemp("recorded"), "src", "--duration", "1", "--leader", "sine:speed=1,amplitude=1", "--disturbance", "noise"
    )


def first_needed(missing: set[tuple[int, int]], needed: set[tuple[int, int]]) -> tuple[int, int] | None:
    """The first (by step, then vehicle) of the states a run needs that the recording lacks."""
    return min(missing & needed, key=lambda state: state[::-1], default=None)


@budget(40)
@given(
    missing=st.sets(st.tuples(st.integers(0, 5), st.integers(0, 20)), min_size=1, max_size=4),
    steps=st.integers(1, 20),
)
def test_a_recording_with_holes_drives_only_runs_within_its_whole_prefix(recorded: Path, missing: set[tuple[int, int]], steps: int) -> None:
    """The leader needs its steps 0..K and vehicle 1's step 0 (the initial speed), the disturbances every
    vehicle's steps 1..K; a run needing a state the recording lacks is refused, naming the flag and that step."""
    holes = without_states(recorded, recorded.parent / f"holes-{uuid.uuid4().hex}", missing)
    needs = {
        "leader": {(0, k) for k in range(steps + 1)} | {(1, 0)},
        "disturbance": {(i, k) for i in range(1, 6) for k in range(1, steps + 1)},
    }
    for flag, needed in needs.items():
        parser = argparse.ArgumentParser()
        add_run_arguments(parser)
        args = parser.parse_args([*HETEROGENEOUS, "--duration", f"{steps * 0.05:.2f}", f"--{flag}", f"bag:{holes}"])
        lacking = first_needed(missing, needed)
        if lacking is None:
            config_from_args(args, window=DEFAULT_WINDOW)  # checked as runnable
            continue
        with pytest.raises(ParameterError) as refused:
            config_from_args(args, window=DEFAULT_WINDOW)
        vehicle, step = lacking
        assert refused.value.name == flag
        assert f"step {step} of {'the leader (vehicle 0)' if vehicle == 0 else f'vehicle {vehicle}'} is missing" in refused.value.reason


def test_a_run_within_the_whole_prefix_of_a_recording_with_holes_reproduces_that_prefix(recorded: Path, tmp_path: Path) -> None:
    holes = without_states(recorded, tmp_path / "holes", {(0, 9), (2, 12)})
    copy = run(tmp_path, "b", "--leader", f"bag:{holes}", "--disturbance", f"bag:{holes}", "--duration", "0.4")
    a, b = read_run(recorded), read_run(copy)
    for field in a.states:
        assert np.isfinite(b.states[field]).all(), field
        np.testing.assert_allclose(b.states[field], a.states[field][:, :9], rtol=1e-9, atol=1e-12, err_msg=field)


def test_a_run_past_a_hole_in_its_recorded_inputs_is_refused_by_the_tools(recorded: Path, tmp_path: Path) -> None:
    holes = without_states(recorded, tmp_path / "holes", {(0, 5)})
    result = run_script(
        "simulate.py", *HETEROGENEOUS, "--duration", "0.95", "--leader", f"bag:{holes}", "--out", str(tmp_path), "--name", "x"
    )
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert "argument --leader: bag: step 5 of the leader (vehicle 0) is missing" in result.stderr
    assert "--duration is at most 0.2 s" in result.stderr
    assert not (tmp_path / "x").exists()
