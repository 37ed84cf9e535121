"""The supervisor's protocol, and whole platoons of the core's state machines, with no DDS in between.

A :class:`~tests.protocol_platoon.ProtocolPlatoon` runs the scheduler and every vehicle's stepper in one process,
with a FIFO queue per (writer, reader) and a random choice of which delivers next. For every scenario of the
conformance matrix and for any delivery order, it must equal the reference simulator to the last bit and never
leave more unread samples on a topic than the stream contract's history bound.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.common.run_rules import collision_message
from platoon_core.graph.authentication import RunKey
from platoon_core.graph.cdr import DisturbanceCodec, StateCodec
from platoon_core.graph.streams import MARGIN
from platoon_core.protocol.input_scheduler import Channel, InputScheduler, StallClock, stall_diagnosis
from platoon_core.run.config import RunConfig
from platoon_core.run.record import reference_run, sampled_run
from platoon_core.run.simulate import DIVERGENCE_LIMIT
from tests.fuzzing import budget
from tests.protocol_platoon import ProtocolPlatoon, Reader, config_of
from tests.scenarios import HETEROGENEOUS, MANOEUVRED, SCENARIOS, SOURCE_FLAGS, TIMING, heterogeneous, scenario_flags

#: Every reader of a five-vehicle platoon: the recorder, and each vehicle's inputs.
READERS: list[Reader] = [
    (0, "state"),
    *[(i, j) for i in range(1, 6) for j in (i - 1, "disturbance")],
    *[(i, i + 1) for i in range(1, 5)],
]

KEY = RunKey.generate()


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The recorded run "bag:" cases are driven by (as in the conformance matrix)."""
    directory = tmp_path_factory.mktemp("source") / "src"
    reference_run(config_of(*SOURCE_FLAGS), directory)
    return directory


_configs: dict[str, RunConfig] = {}


def scenario(case: str, source: Path, *flags: str) -> RunConfig:
    """The matrix's run of ``case`` (built once: a gramian worst case takes a while)."""
    key = f"{case} {' '.join(flags)}"
    if key not in _configs:
        _configs[key] = config_of(*HETEROGENEOUS, *TIMING, *scenario_flags(case, source), "--seed", "11", *flags)
    return _configs[key]


def assert_equals_reference(platoon: ProtocolPlatoon) -> None:
    c = platoon.config
    reference = sampled_run(c)
    position, velocity = platoon.states()
    assert platoon.rejections == []
    assert platoon.scheduler.completed
    assert np.array_equal(position, reference.position)
    assert np.array_equal(velocity, reference.velocity)


def assert_within_the_contract(platoon: ProtocolPlatoon) -> None:
    """The exact bounds the contract derives its depths from (without their margin) hold."""
    contract = platoon.config.contract
    assert platoon.most_waiting["state"] <= contract.state_depth - MARGIN
    assert platoon.most_waiting["disturbance"] <= contract.disturbance_depth - MARGIN


@pytest.mark.parametrize("case", SCENARIOS)
@budget(4)
@given(seed=st.integers(0, 2**32 - 1), starved=st.sets(st.sampled_from(READERS), max_size=3))
def test_every_scenario_equals_the_reference_in_any_delivery_order(source: Path, case: str, seed: int, starved: set[Reader]) -> None:
    platoon = ProtocolPlatoon(scenario(case, source), seed, frozenset(starved))
    platoon.run()
    assert_equals_reference(platoon)
    assert_within_the_contract(platoon)


#: Laws, vehicle models and topologies beyond the paper's, each over the whole matrix.
MODELS = [
    ("acc:h=1.2,lambda=0.5", "lag:tau=0.5", "pf"),
    ("acc:h=0.8,lambda=1", "double-integrator", "pf"),
    ("bidirectional", "lag:tau=0.3", "bd"),
    ("bidirectional", "lag:tau=[0.3,0.5,0.2,0.4,0.6]", "bd"),  # a time constant a vehicle
    ("linear", "double-integrator", "bdl"),  # every vehicle reads the leader
    ("linear:kp=0.5,kv=1", "lag:tau=0.2", "tpf"),
    ("linear:h=1", "lag:tau=0.3", "r-pf:r=3"),
    ("path", "lag:tau=0.5", "plf"),
    ("ploeg", "lag:tau=0.1", "pf"),  # a controller state of its own, and the predecessor's input fed forward
    # actuator limits, which bind in most scenarios: the same ones, and one a vehicle
    ("ploeg", "lag:tau=0.1,accel_min=-1,accel_max=0.5", "pf"),
    ("acc:h=0.8,lambda=1", "double-integrator:accel_min=[-0.5,-1,-0.5,-1,-0.5],accel_max=0.3", "pf"),
]


@pytest.mark.parametrize(("law", "dynamics", "topology"), MODELS)
@pytest.mark.parametrize("case", [case for case in SCENARIOS if "gramian" not in case])  # the paper's model's worst case
def test_every_law_model_and_topology_equals_the_reference_on_every_scenario(
    source: Path, case: str, law: str, dynamics: str, topology: str
) -> None:
    config = scenario(case, source, "--law", law, "--dynamics", dynamics, "--topology", topology)
    platoon = ProtocolPlatoon(config, seed=13, starved=frozenset({(5, "disturbance")}))  # the last vehicle, the furthest behind
    platoon.run()
    assert_equals_reference(platoon)
    assert_within_the_contract(platoon)


@pytest.mark.parametrize(("law", "topology"), [("linear", "bdl"), ("path", "plf"), ("linear:kp=0.5,kv=1", "tpf")])
def test_forged_leader_samples_reaching_every_vehicle_that_reads_the_leader_move_nothing(source: Path, law: str, topology: str) -> None:
    """Where every vehicle reads the leader, one believed forgery would move them all at once: each vehicle and the
    recorder is sent, ahead of every genuine message, this run's leader state of every step, 100 m ahead, in the run's
    layout with another key's tag, and genuine leader states of every step sent again after the run's."""
    config = scenario("ramp+none", source, "--law", law, "--dynamics", "lag:tau=0.3", "--topology", topology)
    platoon = ProtocolPlatoon(config, seed=7)
    forger, genuine = StateCodec(config.run_id, RunKey.generate()), StateCodec(config.run_id, platoon.key)
    readers = platoon.readers[0]
    assert len(readers) >= (config.params.N if topology != "tpf" else 2), "the leader's state reaches these vehicles"
    for reader in readers:
        platoon.queues["s0", reader].extend(
            forger.encode(0, 0, k, (100.0 + k, 1.0, 0.0, 0.0, 0.0, 0.0)) for k in range(config.num_steps + 1)
        )
    platoon.run()
    injected = len(readers) * (config.num_steps + 1)
    assert len(platoon.rejections) == injected and all("without the run key's tag" in why for why in platoon.rejections)
    platoon.rejections.clear()
    assert_equals_reference(platoon)
    leader = [genuine.encode(0, 0, k, (*config.leader.state(k * config.dt), 0.0, 0.0, 0.0)) for k in range(3)]
    for reader in readers:  # after the run: genuine, but old
        for data in leader:
            platoon._deliver("s0", reader, data)
    assert len(platoon.rejections) == 3 * len(readers) and all("duplicate, stale" in why for why in platoon.rejections)


@pytest.mark.parametrize("seed", [3, 17])
def test_a_run_stopped_at_a_collision_stops_at_the_reference_s_step_in_any_delivery_order(seed: int) -> None:
    """--on-collision stop: the scheduler judges each complete step as the reference does, ends at the same step with
    the same message, and lets nothing more out; every state up to that step equals the reference's."""
    flags = ("--law", "acc", "--dynamics", "lag:tau=0.5,accel_min=-4", "--spacing", "3", "--leader", "emergency:time=0.5")
    config = config_of("--N", "5", *flags, "--dt", "0.02", "--duration", "10", "--on-collision", "stop")
    reference = sampled_run(config)
    assert reference.collided_at is not None and reference.collided_at[1] == 1
    platoon = ProtocolPlatoon(config, seed=seed)
    platoon.run()
    step = reference.collided_at[0]
    assert platoon.scheduler.collided == collision_message(step, 1, config.dt) and not platoon.scheduler.completed
    assert platoon.scheduler.next_input <= step + config.window + 1, "no leader state long after the collision"
    position, velocity = platoon.states()
    assert np.array_equal(position[: step + 1], reference.position) and np.array_equal(velocity[: step + 1], reference.velocity)
    again = sampled_run(dataclasses.replace(config, on_collision="continue"))
    gaps = np.concatenate((again.leader[:, :1], again.position[:, :-1]), axis=1) - again.position
    assert int(np.flatnonzero((gaps <= 0).any(axis=1))[0]) == step, "the first step at which a gap reached 0"


def test_each_vehicle_watches_its_gap_to_the_one_ahead_as_the_analysis_computes_it() -> None:
    """The live figures a vehicle reports in /diagnostics: its smallest gap and time to collision, and the step its gap
    first reached 0, from the states it reads, equal to the recorded run's (every step but the last, which no law reads)."""
    flags = ("--law", "acc", "--dynamics", "lag:tau=0.5,accel_min=-4", "--spacing", "3", "--leader", "emergency:time=0.5")
    config = config_of("--N", "5", *flags, "--dt", "0.02", "--duration", "10")
    platoon = ProtocolPlatoon(config, seed=5)
    platoon.run()
    reference = sampled_run(config)
    gaps = np.concatenate((reference.leader[:-1, :1], reference.position[:-1, :-1]), axis=1) - reference.position[:-1]
    closing = reference.velocity[:-1] - np.concatenate((reference.leader[:-1, 1:2], reference.velocity[:-1, :-1]), axis=1)
    for i, vehicle in enumerate(platoon.vehicles):
        watch = vehicle.safety
        assert watch is not None and watch.min_gap == gaps[:, i].min()
        closing_in = (closing[:, i] > 0) & (gaps[:, i] > 0)
        expected = (gaps[closing_in, i] / closing[closing_in, i]).min() if closing_in.any() else math.inf
        assert watch.min_time_to_collision == expected
        reached = np.flatnonzero(gaps[:, i] <= 0)
        assert watch.collided_at == (int(reached[0]) if reached.size else None)
        assert set(watch.values()) == {"min_gap_m", "min_time_to_collision_s", "first_collision_step"}
    assert platoon.vehicles[0].safety is not None and platoon.vehicles[0].safety.collided_at is not None
    paper = ProtocolPlatoon(config_of("--N", "3", "--hp", "0.5", "--duration", "1"), seed=5)
    paper.run()
    assert all(vehicle.safety is None for vehicle in paper.vehicles), "the paper's formation, all at one place: no gap"


#: A communication delay over laws that receive the predecessor's input, its acceleration, the leader's state or a
#: second predecessor's, and over the paper's law, which receives nothing (the delay must change nothing there).
DELAYED = [*MODELS[-5:], MODELS[2]]


@pytest.mark.parametrize("delay", ["1", "4"])
@pytest.mark.parametrize(("law", "dynamics", "topology"), DELAYED)
@pytest.mark.parametrize("case", ["ramp+step", "emergency+sine-all"])
def test_a_delayed_link_equals_the_reference_for_every_law_that_receives(
    source: Path, case: str, law: str, dynamics: str, topology: str, delay: str
) -> None:
    """With ``--delay-steps K`` each vehicle's law receives what its neighbours published K steps before (and
    senses its predecessor's and follower's gap and speed now), in the network's order as in the reference's."""
    config = scenario(case, source, "--law", law, "--dynamics", dynamics, "--topology", topology, "--delay-steps", delay)
    assert config.delay_steps == int(delay)
    platoon = ProtocolPlatoon(config, seed=17, starved=frozenset({(5, "disturbance"), (0, "state")}))
    platoon.run()
    assert_equals_reference(platoon)
    assert_within_the_contract(platoon)


#: The laws that read only what a vehicle senses (its predecessor's and follower's gap and speed).
SENSING_ONLY = ("acc", "bidirectional")

#: Burst loss on every link, and every sample from vehicle 2 to vehicle 3 lost half the time.
LOSSY = ["--link", "ge:p=0.2,r=0.3,loss_good=0.05,loss_bad=0.9", "--link", "iid:p=0.5,from=2,to=3"]


@pytest.mark.parametrize("delay", ["0", "3"])
@pytest.mark.parametrize(("law", "dynamics", "topology"), DELAYED)
def test_a_lossy_link_equals_the_reference_for_every_law_that_receives(
    source: Path, law: str, dynamics: str, topology: str, delay: str
) -> None:
    """Over links that lose samples (``--link``), each vehicle's law reads the last sample each link delivered, in
    the network as in the reference: the loss pattern is the seed's, link by link and step by step."""
    flags = ["--law", law, "--dynamics", dynamics, "--topology", topology, "--delay-steps", delay]
    config = scenario("ramp+step", source, *flags, *LOSSY)
    assert str(config.links) == "ge:p=0.2,r=0.3,loss_good=0.05,loss_bad=0.9;iid:p=0.5,from=2,to=3"
    platoon = ProtocolPlatoon(config, seed=23, starved=frozenset({(5, "disturbance"), (0, "state")}))
    platoon.run()
    assert_equals_reference(platoon)
    assert_within_the_contract(platoon)
    assert all(vehicle.link_age >= int(delay) * config.dt for vehicle in platoon.vehicles)
    perfect, lossy = sampled_run(scenario("ramp+step", source, *flags)).force, sampled_run(config).force
    if law.partition(":")[0] in SENSING_ONLY:  # a lost sample changes nothing in what it reads
        assert np.array_equal(lossy, perfect)
    else:
        assert not np.array_equal(lossy, perfect), "the losses change what the law reads"


@pytest.mark.parametrize(("law", "dynamics", "topology"), [*MODELS[:3], *MODELS[4:9]])
def test_noisy_radars_equal_the_reference_for_every_law(source: Path, law: str, dynamics: str, topology: str) -> None:
    """With ``--sensor-noise``, what each vehicle senses of the vehicles next to it carries its radar's own errors,
    the same in the network as in the reference, step by step."""
    flags = ["--law", law, "--dynamics", dynamics, "--topology", topology]
    config = scenario("ramp+step", source, *flags, "--sensor-noise", "gauss:position=0.05,speed=0.02", "--link", "iid:p=0.3")
    platoon = ProtocolPlatoon(config, seed=31, starved=frozenset({(0, "state"), (2, "disturbance")}))
    platoon.run()
    assert_equals_reference(platoon)
    exact = sampled_run(scenario("ramp+step", source, *flags, "--link", "iid:p=0.3"))
    assert not np.array_equal(sampled_run(config).force, exact.force), "the errors move the inputs"


#: Bursts of loss long enough that vehicles fall back, and short enough that they come back.
BURSTS = ["--link", "ge:p=0.01,r=0.03,loss_good=0,loss_bad=1", "--fallback", "acc:h=0.5", "--fallback-after", "0.35"]


@pytest.mark.parametrize(
    ("law", "dynamics", "topology"),
    [("ploeg", "lag:tau=0.1", "pf"), ("path", "lag:tau=0.5", "plf"), ("linear:kp=0.5,kv=1", "lag:tau=0.2", "tpf")],
)
def test_a_vehicle_falls_back_while_its_samples_are_old_and_returns_as_the_reference_does(
    source: Path, law: str, dynamics: str, topology: str
) -> None:
    """With ``--fallback``, a vehicle whose oldest sample is more than ``--fallback-after`` old drives by the fallback
    law, and by its own again once fresh samples come: in the network at the reference's steps, to the bit."""
    config = scenario("ramp+step", source, "--law", law, "--dynamics", dynamics, "--topology", topology, "--duration", "20", *BURSTS)
    assert config.fallback is not None
    limit = config.fallback.limit(config.dt)
    assert limit == int(0.35 / config.dt)
    platoon = ProtocolPlatoon(config, seed=29, starved=frozenset({(0, "state"), (3, "disturbance")}))
    platoon.run()
    assert_equals_reference(platoon)
    reference = sampled_run(config)
    assert reference.fallback is not None and reference.link_age is not None
    assert np.array_equal(reference.fallback, reference.link_age > (limit + 0.5) * config.dt), "fallen exactly while too old"
    switches = np.abs(np.diff(reference.fallback.astype(int), axis=0, prepend=0)).sum(axis=0)
    watches = [vehicle.links for vehicle in platoon.vehicles]
    assert [watch.switches for watch in watches if watch is not None] == switches.tolist()
    assert [watch.fallback_steps for watch in watches if watch is not None] == reference.fallback.sum(axis=0).tolist()
    assert [watch.max_age for watch in watches if watch is not None] == reference.link_age.max(axis=0).tolist()
    assert (switches >= 2).any(), "some vehicle falls back and returns"
    assert [vehicle.fallen for vehicle in platoon.vehicles] == reference.fallback[-1].tolist()
    without = sampled_run(
        scenario("ramp+step", source, "--law", law, "--dynamics", dynamics, "--topology", topology, "--duration", "20", *BURSTS[:2])
    )
    assert not np.array_equal(without.force, reference.force), "the fallback drives"


@pytest.mark.parametrize("window", ["1", "3", "200"])
@pytest.mark.parametrize("case", ["emergency+sine-all", "sine+worst"])
def test_any_window_keeps_the_backlog_within_the_history(source: Path, case: str, window: str) -> None:
    """A window longer than the run (200 > 150 steps), or a horizon longer than the window, loses nothing."""
    config = scenario(case, source)
    config = dataclasses.replace(config, window=int(window))
    platoon = ProtocolPlatoon(config, seed=7, starved=frozenset({(0, "state"), (5, "disturbance")}))
    platoon.run()
    assert_equals_reference(platoon)
    assert_within_the_contract(platoon)


def test_the_demo_size_equals_the_reference() -> None:
    config = config_of(*heterogeneous(30), *TIMING, "--disturbance", "noise:vehicle=0,norm=3", "--seed", "2")
    platoon = ProtocolPlatoon(config, seed=3, starved=frozenset({(0, "state"), (17, 18)}))
    platoon.run()
    assert_equals_reference(platoon)
    assert_within_the_contract(platoon)


# ---------------------------------------------------------------------------------------------------- manoeuvres

#: How the links may err over a change: each carries what it holds, a new one delivers its first sample.
LINKS = {
    "perfect": [],
    "bursts-fallback": ["--link", "ge:p=0.2,r=0.3,loss_good=0,loss_bad=0.8", "--fallback", "acc", "--fallback-after", "0.2"],
    "noisy-radars": ["--sensor-noise", "gauss:position=0.1,speed=0.05"],
    "late-lossy": ["--delay-steps", "3", "--link", "iid:p=0.3"],
}


def assert_equals_reference_with_nan(platoon: ProtocolPlatoon) -> RunConfig:
    """Bit for bit as the reference, NaN where and only where a vehicle is not in the platoon; every state taken."""
    c = platoon.config
    reference = sampled_run(c)
    assert reference.diverged_at is None and reference.roster is not None
    position, velocity = platoon.states()
    assert platoon.rejections == [] and platoon.scheduler.completed
    assert np.array_equal(np.isfinite(position), reference.roster.recorded())
    assert np.array_equal(position, reference.position, equal_nan=True)
    assert np.array_equal(velocity, reference.velocity, equal_nan=True)
    return c


#: The models of the matrix; at dt = 0.1 s, linear:h=1 over r-pf:r=3 is unstable as a sampled loop, changed or not.
MANOEUVRED_MODELS = [("linear:h=1,kp=0.2,kv=0.7", *model[1:]) if model[2] == "r-pf:r=3" else model for model in MODELS]


@pytest.mark.parametrize("links", LINKS.values(), ids=list(LINKS))
@pytest.mark.parametrize(("law", "dynamics", "topology"), MANOEUVRED_MODELS)
def test_every_manoeuvre_equals_the_reference_for_every_law_model_topology_and_link(
    law: str, dynamics: str, topology: str, links: list[str]
) -> None:
    """A cut-in, a leave and a join: each vehicle's stepper follows its own stages (its place, whom it reads, its
    gains), carries its law's controller state and its links over each change, and enters beside its neighbour."""
    config = config_of(*MANOEUVRED, "--law", law, "--dynamics", dynamics, "--topology", topology, *links)
    platoon = ProtocolPlatoon(config, seed=7)
    platoon.run()
    assert_equals_reference_with_nan(platoon)
    assert_within_the_contract(platoon)


@budget(4)
@given(seed=st.integers(0, 2**32 - 1), starved=st.sets(st.sampled_from(READERS), max_size=3))
def test_every_manoeuvre_equals_the_reference_in_any_delivery_order(seed: int, starved: set[Reader]) -> None:
    config = config_of(*MANOEUVRED, *LINKS["late-lossy"], "--law", "ploeg", "--dynamics", "lag:tau=0.3")
    platoon = ProtocolPlatoon(config, seed, frozenset(starved))
    platoon.run()
    assert_equals_reference_with_nan(platoon)
    assert_within_the_contract(platoon)


def test_a_collision_with_the_vehicle_that_cut_in_is_judged_in_the_platoon_as_it_stands() -> None:
    """--on-collision stop: vehicle 5, which cut in ahead of vehicle 3, reaches vehicle 2, now ahead of it; the run
    stops at the reference's step with the reference's message."""
    config = config_of(
        *("--N", "4", "--spacing", "5", "--a", "3,3,0.05,1", "--r", "3,3,0.1,1", "--dt", "0.1", "--duration", "6"),
        *("--leader", "emergency:speed=20,friction=0.9,time=2.5", "--on-collision", "stop"),
        *("--manoeuvre", "cut-in:at=2,ahead-of=3,gap=1"),
    )
    reference = sampled_run(config)
    assert reference.collided_at is not None
    step, vehicle = reference.collided_at
    assert vehicle == 5
    platoon = ProtocolPlatoon(config, seed=5)
    platoon.run()
    assert platoon.scheduler.collided == collision_message(step, 5, config.dt, 2) and not platoon.scheduler.completed
    position, _ = platoon.states()
    assert np.array_equal(position[: step + 1], reference.position, equal_nan=True)


def test_disturbances_go_out_in_the_blocks_the_reference_writer_cuts(source: Path) -> None:
    config = scenario("emergency+sine-all", source)
    platoon = ProtocolPlatoon(config, seed=5)
    platoon.run()
    codec = DisturbanceCodec(config.run_id)
    segments = [codec.decode(m.data) for m in platoon.sent if m.channel is Channel.DISTURBANCE]
    assert sorted({first for _, first, _, _ in segments}) == list(range(config.num_steps)), "a sine changes every step"
    assert [first for first, _ in config.disturbance_blocks()] == [0, 64, 128]
    # each block's segments are sent before the leader's state of the block's first step, and none earlier
    order = [(m.channel, m.stamp_ns) for m in platoon.sent if m.channel in (Channel.LEADER, Channel.DISTURBANCE)]
    for first, end in config.disturbance_blocks():
        stamp = round(first * config.dt * 1e9)
        leader_at = order.index((Channel.LEADER, stamp))
        last_stamp = round((end - 1) * config.dt * 1e9)
        assert order.index((Channel.DISTURBANCE, last_stamp)) < leader_at
        assert all(s < stamp for channel, s in order[:leader_at] if channel is Channel.LEADER)


# ---------------------------------------------------------------------------------------------------- receive


@pytest.fixture
def scheduler() -> InputScheduler:
    return InputScheduler(config_of("--N", "3", "--duration", "1", "--dt", "0.1"), KEY, wall_ns=lambda: 123)


def state(
    scheduler: InputScheduler, index: int, step: int, position: float = 0.0, velocity: float = 0.0, run: str = "", key: RunKey | None = None
) -> bytes:
    codec = StateCodec(run or scheduler.config.run_id, key or KEY)
    return codec.encode(0, index, step, (position, velocity, 0.0, 0.0, 0.0, 0.0))


def test_the_next_state_of_a_vehicle_is_logged_at_its_step(scheduler: InputScheduler) -> None:
    receipt = scheduler.receive(2, state(scheduler, 2, 0))
    assert (receipt.rejection, receipt.stamp_ns) == (None, 0)
    scheduler.accept(receipt)
    assert scheduler.receive(2, state(scheduler, 2, 1)).stamp_ns == 100_000_000


@pytest.mark.parametrize(
    ("sender", "step", "position", "run", "reason"),
    [
        (1, 0, 0.0, "another-run", "not a state of run"),
        (3, 0, 0.0, "", "claiming vehicle 3 step 0"),
        (2, 0, math.nan, "", "claiming vehicle 2 step 0 (position nan"),
        (2, 1, 0.0, "", "step 1 of vehicle 2 after step -1 (a duplicate, a replay or out of order)"),
        (2, 11, 0.0, "", "step 11 of vehicle 2 after step -1"),
    ],
)
def test_states_a_lockstep_run_must_not_use_are_rejected(
    scheduler: InputScheduler, sender: int, step: int, position: float, run: str, reason: str
) -> None:
    receipt = scheduler.receive(2, state(scheduler, sender, step, position, run=run))
    assert receipt.rejection is not None and reason in receipt.rejection
    assert receipt.stamp_ns is None or step == 0, "only this vehicle's next step is logged at its step's time"


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_state_in_the_run_s_layout_without_the_run_key_s_tag_or_replayed_is_refused(mode: str) -> None:
    scheduler = InputScheduler(config_of("--N", "3", "--duration", "1", "--dt", "0.1", "--mode", mode), KEY, wall_ns=lambda: 123)
    forged = scheduler.receive(1, state(scheduler, 1, 0, key=RunKey.generate()))
    assert (
        forged.rejection
        == f"a state of run {scheduler.config.run_id!r} without the run key's tag (forged, or from a host with another --run-key)"
    )
    assert forged.state is None, "nothing of a forgery is read"
    for step in (0, 1, 2):
        assert scheduler.receive(1, state(scheduler, 1, step)).rejection is None
        scheduler.accept(scheduler.receive(1, state(scheduler, 1, step)))
    replayed = scheduler.receive(1, state(scheduler, 1, 1))
    assert replayed.rejection == "step 1 of vehicle 1 after step 2 (a duplicate, a replay or out of order)"


def test_a_duplicate_is_rejected_and_logged_when_it_came(scheduler: InputScheduler) -> None:
    scheduler.accept(scheduler.receive(1, state(scheduler, 1, 0)))
    receipt = scheduler.receive(1, state(scheduler, 1, 0))
    assert receipt.rejection is not None and "duplicate" in receipt.rejection
    assert receipt.stamp_ns is None


def test_a_state_far_from_the_leader_ends_the_run_as_diverged(scheduler: InputScheduler) -> None:
    assert scheduler.accept(scheduler.receive(1, state(scheduler, 1, 0, position=2 * DIVERGENCE_LIMIT))) == []
    assert scheduler.diverged is not None and "vehicle 1 at step 0" in scheduler.diverged


def test_nothing_goes_out_before_start_and_the_window_limits_the_leader(scheduler: InputScheduler) -> None:
    before_start = [m.channel for i in (1, 2, 3) for m in scheduler.accept(scheduler.receive(i, state(scheduler, i, 0)))]
    assert before_start == [Channel.POSES], "step 0 complete: its poses, and no input yet"
    assert scheduler.all_reported_start and not scheduler.inputs_started
    sent = scheduler.start()
    leader_steps = [StateCodec(scheduler.config.run_id).decode(m.data)[1] for m in sent if m.channel is Channel.LEADER]
    assert leader_steps == list(range(0, scheduler.config.window + 1)), "step 0 complete: the leader may reach 0 + window"
    # no disturbance: one block of zero force over the whole run (10 steps < the horizon), one segment a vehicle
    assert [(m.channel, m.vehicle) for m in sent[:3]] == [(Channel.DISTURBANCE, i) for i in (1, 2, 3)]
    assert Channel.DISTURBANCE not in [m.channel for m in sent[3:]]
    assert sum(m.channel is Channel.CLOCK for m in sent) == len(leader_steps)


def test_realtime_catches_up_the_steps_a_late_tick_missed_and_sends_a_disturbance_only_when_it_changes() -> None:
    config = config_of("--N", "2", "--duration", "1", "--dt", "0.1", "--mode", "realtime", "--disturbance", "step:vehicle=1,start=0.3")
    scheduler = InputScheduler(config, KEY, wall_ns=lambda: 5)
    scheduler.start()
    first = scheduler.realtime_due(100.0)
    assert [m.channel for m in first] == [Channel.DISTURBANCE, Channel.DISTURBANCE, Channel.CLOCK, Channel.LEADER]
    late = scheduler.realtime_due(100.45)  # steps 1..4: the disturbance changes at step 3 only
    assert [m.channel for m in late].count(Channel.LEADER) == 4
    codec = DisturbanceCodec(config.run_id)
    changed = [codec.decode(m.data) for m in late if m.channel is Channel.DISTURBANCE]
    assert changed == [(1, 3, 3, 1.0), (2, 3, 3, 0.0)], "one change, at step 3: the new forces of every vehicle"
    assert all(m.stamp_ns == 5 for m in late), "realtime messages carry the wall clock"
    rest = scheduler.realtime_due(1000.0)  # steps 5..10, and no more: the leader stops at the last step
    assert [m.channel for m in rest] == [Channel.CLOCK, Channel.LEADER] * 6


# ---------------------------------------------------------------------------------------------------- stalls


def test_a_stalled_vehicle_is_named_with_what_it_waits_for() -> None:
    message = stall_diagnosis(np.array([7, 4, 5]), 10.0, (99.0, {"waiting_for": "/platoon/vehicle_2/disturbance step 4"}), 90.0, 100.0)
    assert message == "vehicle 2 is stalled: no step after 4 for 10 s; it is waiting for /platoon/vehicle_2/disturbance step 4"


@pytest.mark.parametrize(
    ("report", "tail"),
    [
        (None, ""),  # it never reported
        ((89.0, {"waiting_for": "x"}), ", nor a report for 11 s"),  # its last report is from before the platoon stopped
        ((96.0, {"step": "4"}), ", nor a report for 4 s"),  # recent, but from a vehicle that no longer says it waits
    ],
)
def test_a_silent_vehicle_is_named_as_not_alive(report: tuple[float, dict[str, str]] | None, tail: str) -> None:
    assert stall_diagnosis(np.array([7, 4, 5]), 10.0, report, 90.0, 100.0) == f"vehicle 2 is not alive: no step after 4 for 10 s{tail}"


def test_start_up_lasts_until_the_inputs_go_out_not_until_the_first_states() -> None:
    clock = StallClock(startup=100.0, liveness=10.0, last_advance=0.0)
    assert clock.expired(False, 0, now=50.0) is None  # every step 0 is in at 50 s; the supervisor is still matching
    assert clock.expired(False, 0, now=140.0) is None, "the liveness limit must not end a run that is still starting"
    assert clock.expired(False, 0, now=150.5) == 100.0  # start-up's limit since the step 0s
    clock = StallClock(startup=100.0, liveness=10.0, last_advance=0.0)
    assert clock.expired(False, -1, now=100.5) == 100.0  # no vehicle's first state at all


def test_the_liveness_clock_starts_with_the_inputs_and_each_step_restarts_it() -> None:
    clock = StallClock(startup=100.0, liveness=10.0, last_advance=0.0)
    clock.expired(False, 0, now=60.0)
    assert clock.expired(True, 0, now=90.0) is None  # the inputs went out at 90 s: 30 s after the step 0s is no stall
    assert clock.expired(True, 0, now=99.0) is None
    assert clock.expired(True, 1, now=100.5) is None
    assert clock.expired(True, 1, now=110.0) is None
    assert clock.expired(True, 1, now=110.6) == 10.0
    assert clock.last_advance == 100.5


def test_the_scheduler_builds_the_disturbance_s_table_before_the_run() -> None:
    """The gramian worst case is built when the supervisor starts, not at the first block mid-run (where it would
    stop the callbacks, and the watchdog's clock, for as long as it takes); reading its config alone builds nothing."""
    recorded = RunConfig.from_message_fields(config_of("--N", "4", "--disturbance", "gramian-worst", "--duration", "2").to_message_fields())
    assert "table" not in vars(recorded.disturbance)
    InputScheduler(recorded, KEY)
    assert vars(recorded.disturbance)["table"].shape == (recorded.num_steps, 4)
