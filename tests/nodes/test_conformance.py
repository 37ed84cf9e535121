"""The conformance matrix: every scenario crosses the network and equals the reference.

Each lockstep case runs the distributed platoon (real processes, real DDS) with heterogeneous parameters and
compares every recorded state with ``simulate.py``'s sampled integrator to 1e-9 relative, for every leader kind,
every disturbance kind, one process per vehicle for the time-varying kinds, and the demo's N = 30. The runs are
150 steps long, so that disturbances known in advance cross more than one horizon (64 steps) and cover more
segments than a window. Every realtime case runs to completion with every step recorded once.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from platoon_core.bagread import RecordedRun, read_run
from platoon_core.contract import DISTURBANCE_HORIZON
from tests.helpers import HETEROGENEOUS, relative_error, run_script

TIMING = ["--dt", "0.02", "--duration", "3"]
STEPS = 150
assert STEPS > 2 * DISTURBANCE_HORIZON

#: The recorded run that "bag:" cases are driven by (a reference run: a moving leader, noise on every vehicle).
SOURCE = "bag:{source}"
MOVING = "sine:speed=1,amplitude=0.5,frequency=0.3"

#: (leader, disturbance): every leader kind with a non-trivial disturbance, every disturbance kind under a moving leader.
SCENARIOS = {
    "constant+pulse": ("constant:speed=2", "pulse:vehicle=2,force=1,start=0.2,width=0.5"),
    "step+impulse": ("step:speed=1,initial=0.5,time=0.5", "impulse:vehicle=4,impulse=0.5,time=0.3"),
    "ramp+step": ("ramp:accel=0.5,initial=1,start=0.5,end=1.5", "step:vehicle=3,force=-1,start=1"),
    "sine+sine-one": (MOVING, "sine:vehicle=2,amplitude=1,frequency=1"),
    "brake+sine-all": ("brake:speed=2,decel=2,time=0.5", "sine:vehicle=0,amplitude=0.5,frequency=2"),
    "bag+noise": (SOURCE, "noise:vehicle=0,norm=2"),
    "ramp+none": ("ramp:accel=1,initial=0,start=0,end=2", "none"),
    "sine+worst": (MOVING, "worst:tf=1.5"),
    "brake+gramian-worst": ("brake:speed=1,decel=1,time=1", "gramian-worst:tf=2"),
    "sine+bag": (MOVING, SOURCE),
}
#: Disturbances that change from step to step: these also run with one process per vehicle.
TIME_VARYING = ["sine+sine-one", "brake+sine-all", "bag+noise", "sine+worst", "brake+gramian-worst", "sine+bag"]


def heterogeneous(N: int) -> list[str]:
    """Parameters that differ from vehicle to vehicle (r decreasing along the string, as the paper assumes)."""
    i = np.arange(N)

    def listed(values: np.ndarray) -> str:
        return ",".join(f"{v:.4g}" for v in values)

    return [
        *("--N", str(N), "--hp", "0.4", "--hd", "0.1"),
        *("--r", listed(2.0 - i / N), "--a", listed(1.0 + 0.5 * np.sin(i))),
        *("--m", listed(1.0 + 0.5 * np.cos(i)), "--spacing", listed(5.0 + (i % 3))),
    ]


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A recorded run to drive "bag:" cases: a reference run of the same N, dt and length."""
    out = tmp_path_factory.mktemp("source")
    flags = [*HETEROGENEOUS, *TIMING, "--leader", MOVING, "--disturbance", "noise:vehicle=0,norm=1", "--seed", "3"]
    result = run_script("simulate.py", *flags, "--out", str(out), "--name", "src")
    assert result.returncode == 0, result.stderr
    return out / "src"


def network_and_reference(tmp_path: Path, flags: list[str], processes: str) -> tuple[RecordedRun, RecordedRun]:
    """The same run on the distributed platoon and on the reference simulator."""
    common = [*flags, *TIMING, "--seed", "11", "--out", str(tmp_path)]
    network = run_script("spawn_platoon.py", *common, "--processes", processes, "--name", "ros", "--quiet")
    assert network.returncode == 0, network.stdout + network.stderr
    reference = run_script("simulate.py", *common, "--name", "ref")
    assert reference.returncode == 0, reference.stderr
    return read_run(tmp_path / "ros"), read_run(tmp_path / "ref")


def assert_conforms(ros: RecordedRun, ref: RecordedRun) -> None:
    assert ros.status == "completed", ros.metadata
    assert ros.counts.shape[1] == STEPS + 1
    assert (ros.counts == 1).all(), "every step of every vehicle (and of the leader) exactly once"
    assert ros.metadata["custom_data"]["rejected_messages"] == "0"
    for name in ref.states:
        assert relative_error(ros.states[name], ref.states[name]) <= 1e-9, name


def scenario_flags(case: str, source: Path) -> list[str]:
    leader, disturbance = (text.format(source=source) for text in SCENARIOS[case])
    return ["--leader", leader, "--disturbance", disturbance]


@pytest.mark.parametrize("case", SCENARIOS)
def test_every_scenario_equals_the_reference_over_two_processes(tmp_path: Path, source: Path, case: str) -> None:
    assert_conforms(*network_and_reference(tmp_path, [*HETEROGENEOUS, *scenario_flags(case, source)], "2"))


@pytest.mark.parametrize("case", TIME_VARYING)
def test_time_varying_scenarios_equal_the_reference_with_a_process_per_vehicle(tmp_path: Path, source: Path, case: str) -> None:
    assert_conforms(*network_and_reference(tmp_path, [*HETEROGENEOUS, *scenario_flags(case, source)], "5"))


@pytest.mark.parametrize("disturbance", ["noise:vehicle=0,norm=3", "gramian-worst:tf=2"])
def test_the_demo_size_equals_the_reference(tmp_path: Path, disturbance: str) -> None:
    flags = [*heterogeneous(30), "--leader", MOVING, "--disturbance", disturbance]
    assert_conforms(*network_and_reference(tmp_path, flags, "2"))


@pytest.mark.parametrize("case", SCENARIOS)
def test_every_scenario_runs_in_realtime_with_every_step_recorded_once(tmp_path: Path, source: Path, case: str) -> None:
    flags = [*HETEROGENEOUS, *scenario_flags(case, source), *TIMING, "--mode", "realtime", "--duration", "1"]
    result = run_script("spawn_platoon.py", *flags, "--out", str(tmp_path), "--name", "rt", "--quiet")
    assert result.returncode == 0, result.stdout + result.stderr
    run = read_run(tmp_path / "rt")
    assert run.status == "completed"
    assert run.counts.shape[1] == 51
    assert (run.counts == 1).all(), "every step of every vehicle (and of the leader) exactly once"
    assert np.isfinite(run.states["position"]).all()
