"""Reading bags back: the bulk numpy decoder against rosbags' generic one, and what a bag must contain."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
from platoon_core.bagread import BagError, read_run, read_states_generic
from platoon_core.record import reference_run
from platoon_core.run import add_run_arguments, config_from_args


def recorded(tmp_path: Path, *flags: str) -> Path:
    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    config = config_from_args(parser.parse_args([*flags, "--out", str(tmp_path), "--name", "run"]))
    reference_run(config, tmp_path / "run")
    return tmp_path / "run"


def test_the_bulk_decoder_equals_the_rosbags_decoder(tmp_path: Path) -> None:
    bag = recorded(tmp_path, "--N", "6", "--hp", "0.3", "--r", "1,2,1,2,1,2", "--disturbance", "noise:norm=2", "--duration", "4")
    run = read_run(bag)
    states, counts = read_states_generic(bag, run.config)
    assert np.array_equal(counts, run.counts) and (counts == 1).all()
    for field, values in states.items():
        assert np.array_equal(values, run.states[field], equal_nan=True), field
    assert np.isfinite(run.states["disturbance"][1:, 1:]).all() and np.abs(run.states["disturbance"]).max() > 0


def test_a_directory_without_a_bag_is_named_as_such(tmp_path: Path) -> None:
    with pytest.raises(BagError, match=r"metadata\.yaml"):
        read_run(tmp_path)
    (tmp_path / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    with pytest.raises(BagError, match=r"no \.mcap file"):
        read_run(tmp_path)
