"""Runs recorded before the law, the dynamics and the topology became plug-ins are reproduced bit for bit.

Each directory of ``tests/golden`` is a bag of the reference engine, committed: a step leader with a pulse, noise
(seeded) and the Gramian worst case, on heterogeneous strings. The configuration each records is run again from the
bag alone, so a change to how runs are described, decoded or simulated that moves any state by one bit fails here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from platoon_core.graph.cdr import LINK_FIELDS, STATE_FIELDS
from platoon_core.run.bagread import read_config, read_run
from platoon_core.run.record import reference_run
from tests.helpers import ROOT

GOLDEN = ROOT / "tests" / "golden"
RUNS = sorted(p.name for p in GOLDEN.iterdir() if (p / "metadata.yaml").exists())


def test_the_golden_runs_are_the_three_scenarios() -> None:
    assert RUNS == ["gramian-worst", "noise", "step-pulse"]


@pytest.mark.parametrize("name", RUNS)
def test_a_golden_run_is_reproduced_bit_for_bit_from_its_recorded_configuration(tmp_path: Path, name: str) -> None:
    golden = read_run(GOLDEN / name)
    config = read_config(GOLDEN / name)
    _, _, status, _ = reference_run(config, tmp_path / name)
    again = read_run(tmp_path / name)
    assert status == golden.status == "completed"
    assert again.config.to_message_fields().keys() == golden.config.to_message_fields().keys()
    assert str(again.config.leader) == str(golden.config.leader) and str(again.config.disturbance) == str(golden.config.disturbance)
    assert golden.states.keys() == again.states.keys()
    for field in STATE_FIELDS:
        assert np.array_equal(again.states[field], golden.states[field], equal_nan=True), field
    for field in LINK_FIELDS:  # recorded before states said what their links gave them; perfect links say 0
        assert np.isnan(golden.states[field]).all() and (again.states[field] == 0).all(), field
    assert (golden.counts == 1).all() and np.any(golden.states["disturbance"][1:] != 0), "every step, and a disturbance"
