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

from platoon_core.graph.streams import DISTURBANCE_HORIZON
from platoon_core.model.laws import LAWS, parse_law
from platoon_core.model.links import LinkPlan
from platoon_core.model.topologies import parse_topology
from platoon_core.run.bagread import RecordedRun, read_run
from tests.helpers import ROOT, relative_error, run_script, simulate_here
from tests.scenarios import (
    HETEROGENEOUS,
    MANOEUVRED,
    MOVING,
    SCENARIOS,
    SOURCE_FLAGS,
    STEPS,
    TIME_VARYING,
    TIMING,
    heterogeneous,
    scenario_flags,
)

assert STEPS > 2 * DISTURBANCE_HORIZON


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A recorded run to drive "bag:" cases: a reference run of the same N, dt and length."""
    out = tmp_path_factory.mktemp("source")
    result = run_script("simulate.py", *SOURCE_FLAGS, "--out", str(out), "--name", "src")
    assert result.returncode == 0, result.stderr
    return out / "src"


def network_and_reference(tmp_path: Path, flags: list[str], processes: str) -> tuple[RecordedRun, RecordedRun]:
    """The same run on the distributed platoon and on the reference simulator."""
    common = [*flags, *TIMING, "--seed", "11", "--out", str(tmp_path)]
    network = run_script("spawn_platoon.py", *common, "--processes", processes, "--name", "ros", "--quiet")
    assert network.returncode == 0, network.stdout + network.stderr
    assert simulate_here(*common, "--name", "ref") == 0
    return read_run(tmp_path / "ros"), read_run(tmp_path / "ref")


def assert_conforms(ros: RecordedRun, ref: RecordedRun) -> None:
    assert ros.status == "completed", ros.metadata
    assert ros.counts.shape[1] == STEPS + 1
    assert (ros.counts == 1).all(), "every step of every vehicle (and of the leader) exactly once"
    assert ros.metadata["custom_data"]["rejected_messages"] == "0"
    for name in ref.states:
        assert relative_error(ros.states[name], ref.states[name]) <= 1e-9, name


def assert_limits_bind(run: RecordedRun) -> None:
    """A run whose vehicle model has actuator limits applied forces at them and none beyond them."""
    dynamics, m = run.config.dynamics, run.config.params.m[:, None]
    force = run.states["control_force"][1:, 1:]  # vehicles 1..N (rows), steps 1..K
    low, high = m * np.reshape(dynamics.accel_min, (-1, 1)), m * np.reshape(dynamics.accel_max, (-1, 1))
    assert (force >= low).all() and (force <= high).all() and ((force == low) | (force == high)).any()


@pytest.mark.parametrize("case", SCENARIOS)
def test_every_scenario_equals_the_reference_over_two_processes(tmp_path: Path, source: Path, case: str) -> None:
    assert_conforms(*network_and_reference(tmp_path, [*HETEROGENEOUS, *scenario_flags(case, source)], "2"))


@pytest.mark.parametrize("case", TIME_VARYING)
def test_time_varying_scenarios_equal_the_reference_with_a_process_per_vehicle(tmp_path: Path, source: Path, case: str) -> None:
    assert_conforms(*network_and_reference(tmp_path, [*HETEROGENEOUS, *scenario_flags(case, source)], "5"))


@pytest.mark.alone
@pytest.mark.parametrize("disturbance", ["noise:vehicle=0,norm=3", "gramian-worst:tf=2"])
def test_the_demo_size_equals_the_reference(tmp_path: Path, disturbance: str) -> None:
    flags = [*heterogeneous(30), "--leader", MOVING, "--disturbance", disturbance]
    assert_conforms(*network_and_reference(tmp_path, flags, "2"))


def assert_runs_in_realtime(tmp_path: Path, flags: list[str]) -> None:
    """One second of realtime mode: completed, every step of every vehicle (and of the leader) recorded once."""
    result = run_script(
        "spawn_platoon.py", *flags, *TIMING, "--mode", "realtime", "--duration", "1", "--out", str(tmp_path), "--name", "rt", "--quiet"
    )
    assert result.returncode == 0, result.stdout + result.stderr
    run = read_run(tmp_path / "rt")
    assert run.status == "completed"
    assert run.counts.shape[1] == 51
    assert (run.counts == 1).all(), "every step of every vehicle (and of the leader) exactly once"
    assert np.isfinite(run.states["position"]).all()


@pytest.mark.parametrize("case", SCENARIOS)
def test_every_scenario_runs_in_realtime_with_every_step_recorded_once(tmp_path: Path, source: Path, case: str) -> None:
    assert_runs_in_realtime(tmp_path, [*HETEROGENEOUS, *scenario_flags(case, source)])


#: Rajamani's ACC on a lag behind a braking leader: a law that reads only its predecessor, a model with a state more.
ACC_ON_LAG = ["--N", "10", "--law", "acc:h=1.2,lambda=0.5", "--dynamics", "lag:tau=0.5", "--leader", "brake:speed=2,decel=2,time=0.5"]


@pytest.fixture(scope="module")
def acc_reference(tmp_path_factory: pytest.TempPathFactory) -> RecordedRun:
    out = tmp_path_factory.mktemp("acc")
    result = run_script("simulate.py", *ACC_ON_LAG, *TIMING, "--disturbance", "noise:vehicle=0,norm=1", "--out", str(out), "--name", "ref")
    assert result.returncode == 0, result.stderr
    return read_run(out / "ref")


@pytest.mark.parametrize("processes", ["1", "2", "10"])
def test_another_law_on_another_vehicle_model_equals_the_reference_over_any_layout(
    tmp_path: Path, acc_reference: RecordedRun, processes: str
) -> None:
    flags = [*ACC_ON_LAG, *TIMING, "--disturbance", "noise:vehicle=0,norm=1", "--processes", processes]
    network = run_script("spawn_platoon.py", *flags, "--out", str(tmp_path), "--name", "ros", "--quiet")
    assert network.returncode == 0, network.stdout + network.stderr
    ros = read_run(tmp_path / "ros")
    assert str(ros.config.law.spec) == "acc:h=1.2,lambda=0.5" and str(ros.config.dynamics.spec) == "lag:tau=0.5"
    assert_conforms(ros, acc_reference)


#: The example topology file the package ships (N = 5).
EXAMPLE_GRAPH = ROOT / "platoon_nodes" / "config" / "topology.yaml"

#: Laws over the topologies that wire a vehicle to more than its neighbours: the leader's state reaches every vehicle
#: that reads it (plf, bdl), a vehicle reads two or three predecessors (tpf, r-pf), over one process a vehicle.
TOPOLOGY_CASES = {
    "linear-bdl": ["--law", "linear", "--topology", "bdl", "--disturbance", "pulse:vehicle=3,force=2,start=1,width=1"],
    "linear-tpf-lag": ["--law", "linear:kp=0.5,kv=1", "--topology", "tpf", "--dynamics", "lag:tau=[0.2,0.3,0.4,0.3,0.2]"],
    "linear-headway-r-pf": ["--law", "linear:h=1", "--topology", "r-pf:r=3", "--dynamics", "lag:tau=0.3", "--leader", MOVING],
    # actuator limits that bind (the leader brakes harder than the vehicles can)
    "path-plf": ["--law", "path", "--dynamics", "lag:tau=0.5,accel_min=-1.5,accel_max=1", "--leader", "brake:speed=2,decel=2,time=0.5"],
    "ploeg-pf": ["--law", "ploeg", "--dynamics", "lag:tau=0.1", "--topology", "pf", "--disturbance", "noise:vehicle=0,norm=1"],
    # a file of each vehicle's neighbours (a follower and the leader for some): the graph is recorded inline
    "linear-graph": ["--law", "linear:kp=0.8,kv=1.5", "--topology", str(EXAMPLE_GRAPH), "--disturbance", "step:vehicle=4,force=-1,start=1"],
}


#: Lockstep: a link some steps late, for laws that receive the predecessor's input, the leader's state or a second
#: predecessor's (realtime delays its link by --delay-ms instead); two of them lossy too, in bursts on every link
#: (with a fallback) and on the one link from a second predecessor.
DELAYED_LINK = {
    "ploeg-pf": [
        *("--delay-steps", "3", "--link", "ge:p=0.2,r=0.3,loss_good=0.05,loss_bad=0.9"),
        *("--fallback", "acc:h=0.5", "--fallback-after", "0.1"),  # 5 steps: two samples lost in a row
    ],
    "path-plf": ["--delay-steps", "1", "--sensor-noise", "gauss:position=0.05,speed=0.02"],  # and noisy radars
    "linear-tpf-lag": ["--delay-steps", "2", "--link", "iid:p=0.5,from=1,to=3"],
    "linear-graph": ["--delay-steps", "2"],
}


@pytest.mark.parametrize("case", sorted(TOPOLOGY_CASES))
def test_each_topology_equals_the_reference_with_a_process_per_vehicle(tmp_path: Path, case: str) -> None:
    flags = [*HETEROGENEOUS, *TOPOLOGY_CASES[case], *DELAYED_LINK.get(case, [])]
    ros, ref = network_and_reference(tmp_path, flags, "5")
    expected = parse_topology(flags[flags.index("--topology") + 1] if "--topology" in flags else "plf")  # PATH's own
    assert str(ros.config.topology.spec) == str(ref.config.topology.spec) == str(expected.spec)
    assert ros.config.delay_steps == ref.config.delay_steps == int(DELAYED_LINK.get(case, ["", "0"])[1])
    links = LinkPlan.parse(flags[flags.index("--link") + 1] if "--link" in flags else "none")
    assert ros.config.links == ref.config.links == links
    if "--fallback" in flags:  # the states say when a vehicle drove by its fallback, as the reference's do
        fallen = ros.states["law_in_use"][1:, 1:] == 1
        assert fallen.any() and not fallen.all()
    assert_conforms(ros, ref)
    if ros.config.dynamics.limited:
        assert_limits_bind(ros)


@pytest.mark.parametrize("case", sorted(TOPOLOGY_CASES))
def test_each_topology_runs_in_realtime_with_every_step_recorded_once(tmp_path: Path, case: str) -> None:
    assert_runs_in_realtime(tmp_path, [*HETEROGENEOUS, *TOPOLOGY_CASES[case], "--processes", "2"])


#: The laws and topologies no case above runs: over two processes each, lockstep and realtime.
OTHER_PAIRS = {
    "acc-pf": ["--law", "acc:h=1,lambda=0.8", "--leader", MOVING],
    "linear-pf": ["--law", "linear:kp=0.6,kv=1.2", "--topology", "pf", "--dynamics", "lag:tau=0.2"],
    "linear-bd": [
        *("--law", "linear", "--topology", "bd", "--disturbance", "pulse:vehicle=2,force=1,start=0.5,width=1"),
        *("--link", "iid:p=0.3"),  # the emulated link of realtime too
    ],
    "linear-plf": [
        *("--law", "linear:kp=0.5,kv=1", "--topology", "plf", "--leader", "emergency:speed=2,friction=0.2,time=0.5"),
        *("--dynamics", "double-integrator:accel_min=[-1,-1.5,-1,-1.5,-1],accel_max=0.4"),  # limits a vehicle, binding
    ],
}


def law_and_topology(flags: list[str]) -> tuple[str, str]:
    law = parse_law(flags[flags.index("--law") + 1])
    return law.kind, parse_topology(flags[flags.index("--topology") + 1]).kind if "--topology" in flags else law.topologies[0]


def test_the_cases_run_every_law_over_every_topology_it_admits() -> None:
    """On the network, lockstep and realtime: a law added, or a topology a law admits, needs a case here."""
    admitted = {(law.kind, kind) for law in LAWS.values() for kind in law.topologies}
    cases = [*TOPOLOGY_CASES.values(), *OTHER_PAIRS.values(), ["--law", "bidirectional"]]  # the scenarios' law
    assert {law_and_topology(flags) for flags in cases} == admitted


@pytest.mark.parametrize("case", sorted(OTHER_PAIRS))
def test_every_other_law_and_topology_equals_the_reference_and_runs_in_realtime(tmp_path: Path, case: str) -> None:
    ros, ref = network_and_reference(tmp_path, [*HETEROGENEOUS, *OTHER_PAIRS[case]], "2")
    assert (ros.config.law.kind, ros.config.topology.kind) == law_and_topology(OTHER_PAIRS[case])
    assert_conforms(ros, ref)
    if ros.config.dynamics.limited:
        assert_limits_bind(ros)
    assert_runs_in_realtime(tmp_path, [*HETEROGENEOUS, *OTHER_PAIRS[case], "--processes", "2"])


#: Vehicles whose brakes reach 4 m/s² behind a leader that stops from 25 m/s at the tyre limit: vehicle 1 reaches it.
COLLIDING = ["--N", "5", "--law", "acc", "--dynamics", "lag:tau=0.5,accel_min=-4", "--spacing", "3", "--leader", "emergency:time=0.5"]


def test_a_run_stopped_at_a_collision_stops_where_the_reference_does(tmp_path: Path) -> None:
    """--on-collision stop: the supervisor judges each complete step as the reference engine does; both end at the
    same step with the same message, every state up to it equal, and exit 8."""
    common = [*COLLIDING, "--dt", "0.02", "--duration", "10", "--on-collision", "stop", "--out", str(tmp_path)]
    network = run_script("spawn_platoon.py", *common, "--processes", "2", "--name", "ros", "--quiet")
    assert (network.returncode, simulate_here(*common, "--name", "ref")) == (8, 8), network.stdout + network.stderr
    ros, ref = read_run(tmp_path / "ros"), read_run(tmp_path / "ref")
    assert ros.status == ref.status == "collided"
    message = ref.metadata["custom_data"]["message"]
    assert message.startswith("vehicle 1 reached the leader") and ros.metadata["custom_data"]["message"] == message
    step = int(message.split(" at step ")[1].split()[0])
    assert 0 < step < ref.config.num_steps and (ref.counts[:, : step + 1] == 1).all() and not ref.counts[:, step + 1 :].any()
    assert (ros.counts[:, : step + 1] == 1).all(), "the network's bag holds every state up to the collision"
    for name in ref.states:
        assert relative_error(ros.states[name][:, : step + 1], ref.states[name][:, : step + 1]) <= 1e-9, name


#: The laws and links a change carries over: Ploeg's controller state on saturating brakes over bursts of loss with
#: a fallback; PATH's over links 3 steps late and lossy, with noisy radars; the paper's law.
MANOEUVRE_CASES = {
    "ploeg-bursts-fallback": [
        *("--law", "ploeg", "--dynamics", "lag:tau=0.3,accel_min=-1", "--link", "ge:p=0.2,r=0.3,loss_good=0,loss_bad=0.8"),
        *("--fallback", "acc", "--fallback-after", "0.2"),
    ],
    "path-late-lossy-noisy": [
        *("--law", "path", "--dynamics", "lag:tau=0.5", "--delay-steps", "3", "--link", "iid:p=0.3"),
        *("--sensor-noise", "gauss:position=0.1,speed=0.05"),
    ],
    "paper": [],
}


@pytest.mark.parametrize(("case", "processes"), [("ploeg-bursts-fallback", "2"), ("path-late-lossy-noisy", "7"), ("paper", "1")])
def test_every_manoeuvre_equals_the_reference_over_two_processes_and_a_process_per_vehicle(
    tmp_path: Path, case: str, processes: str
) -> None:
    """The vehicle nodes of a roster: one that enters publishes from the step it enters at, one that leaves up to the
    step it leaves at; each vehicle reads the platoon as it stands. Every state equals the reference's, recorded once
    from the step its vehicle enters to the step it leaves, and every vehicle's final report is in."""
    common = [*MANOEUVRED, *MANOEUVRE_CASES[case], "--seed", "11", "--out", str(tmp_path)]
    network = run_script("spawn_platoon.py", *common, "--processes", processes, "--name", "ros", "--quiet")
    assert network.returncode == 0, network.stdout + network.stderr
    assert simulate_here(*common, "--name", "ref") == 0
    ros, ref = read_run(tmp_path / "ros"), read_run(tmp_path / "ref")
    assert ros.status == "completed" and ros.config.roster == ref.config.roster and ros.config.vehicles == 7
    assert (ros.counts == ros.expected).all(), "every state once while its vehicle is in the platoon, none outside"
    assert ros.metadata["custom_data"]["rejected_messages"] == "0"
    for name in ref.states:
        assert relative_error(ros.states[name], ref.states[name]) <= 1e-9, name
    reports = ros.diagnostics()
    assert sorted(reports) == [f"/platoon/vehicle_{i}" for i in range(1, 8)]
    assert all(report["final"] == "True" for report in reports.values())
    assert reports["/platoon/vehicle_2"]["step"] == "30", "it left at step 30"
    if case == "ploeg-bursts-fallback":
        assert ref.trajectory().fallback is not None and ref.trajectory().fallback.any(), "the fallback was used"
