"""Control laws as plug-ins: parsed and printed as the scenarios are, one kernel for a vehicle and for the string."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.common.errors import ParameterError
from platoon_core.model.control import LocalGains, control_forces
from platoon_core.model.dynamics import Lag, parse_dynamics
from platoon_core.model.laws import LAWS, Acc, Bidirectional, Law, Linear, NeighbourState, PathCacc, StringState, parse_law, received, sees
from platoon_core.model.links import LinkPlan, StringLink
from platoon_core.model.params import PlatoonParams
from platoon_core.model.topologies import TOPOLOGIES, BidirectionalTopology, PredecessorFollowing, parse_topology
from platoon_core.run.simulate import simulate_sampled
from platoon_core.scenarios import parse_disturbance, parse_leader
from platoon_core.study.validation import spacing_error_norms
from tests.fuzzing import budget

FINITE = st.floats(-1e3, 1e3, allow_nan=False)


def test_the_registry_holds_each_law_with_the_topologies_it_runs_on() -> None:
    assert set(LAWS) == {"bidirectional", "acc", "linear", "path", "ploeg"}
    assert Bidirectional.topologies == ("bd",) and Acc.topologies == ("pf",) and PathCacc.topologies == ("plf",)
    assert set(Linear.topologies) == set(TOPOLOGIES), "the linear law runs on any topology"
    assert Bidirectional().default_topology() == BidirectionalTopology() and Acc().default_topology() == PredecessorFollowing()


@pytest.mark.parametrize(("law", "topology"), [(Bidirectional(), "pf"), (Acc(), "bd"), (PathCacc(), "pf")])
def test_a_law_refuses_a_topology_it_does_not_run_on_naming_both_flags(law: Law, topology: str) -> None:
    with pytest.raises(ParameterError) as refused:
        law.check_topology(parse_topology(topology))
    assert refused.value.name == "topology" and f"--law {law.kind} runs on --topology" in refused.value.reason


@pytest.mark.parametrize(
    ("text", "canonical"),
    [("acc", "acc:h=1.2,lambda=0.5"), ("acc:lambda=2, h=0.8", "acc:h=0.8,lambda=2"), ("bidirectional", "bidirectional")],
)
def test_a_law_prints_canonically_and_parses_back_to_itself(text: str, canonical: str) -> None:
    law = parse_law(text)
    assert str(law.spec) == canonical and parse_law(canonical) == law


@pytest.mark.parametrize(
    ("text", "said"),
    [
        ("pid", "unknown law 'pid'; choose one of bidirectional, acc, linear, path, ploeg"),
        ("acc:h=0", "acc: h must be > 0 s"),
        ("acc:lambda=-1", "acc: lambda must be > 0"),
        ("acc:tau=1", "acc: unknown option 'tau=1'; options are h, lambda"),
        ("bag:runs/x", "unknown law 'bag'"),
        ("linear:kp=0", "linear: kp must be > 0"),
        ("linear:h=-1", "linear: h must be >= 0 s"),
        ("path:xi=0.5", "path: xi must be >= 1"),
        ("path:c1=2", "path: c1 must be in [0, 1]"),
    ],
)
def test_a_bad_law_is_refused_naming_the_flag(text: str, said: str) -> None:
    with pytest.raises(ParameterError) as refused:
        parse_law(text)
    assert refused.value.name == "law" and said in refused.value.reason


#: Each law on each kind of topology it runs on (and options that change its arithmetic).
LAWS_ON_TOPOLOGIES = [
    ("bidirectional", "bd"),
    ("acc:h=0.3,lambda=2", "pf"),
    ("acc:h=2.5,lambda=0.1", "pf"),
    *(("linear", kind) for kind in ("pf", "bd", "plf", "bdl", "tpf", "r-pf:r=3")),
    ("linear:kp=0.5,kv=0", "bdl"),
    ("linear:h=0.5", "pf"),
    ("linear:h=0.8,kp=2", "r-pf:r=2"),
    ("path", "plf"),
    ("path:c1=0.2,xi=1.5,wn=0.5", "plf"),
    ("ploeg", "pf"),
    ("ploeg:h=0.3,kp=1,kd=0.2", "pf"),
]


@budget(300)
@given(
    st.integers(1, 12).flatmap(
        lambda n: st.lists(st.tuples(*(st.lists(FINITE, min_size=n, max_size=n) for _ in range(3))), min_size=3, max_size=3)
    ),
    st.lists(st.tuples(FINITE, FINITE, FINITE), min_size=3, max_size=3),
    st.sampled_from(LAWS_ON_TOPOLOGIES),
    st.integers(0, 2),
)
def test_every_law_s_vehicle_form_is_its_string_form_bit_for_bit(
    steps: list[tuple[list[float], list[float], list[float]]],
    leaders: list[tuple[float, float, float]],
    law_on: tuple[str, str],
    delay: int,
) -> None:
    """What each vehicle node computes from its neighbours' states is what the reference engine computes for it, step
    after step (a law's controller state included); each neighbour's state carries the control force it applied. With
    a link ``delay`` steps late, a vehicle receives the states of step k - delay and senses those next to it now."""
    N, dt = len(steps[0][0]), 0.05
    params = PlatoonParams.create(N, hp=0.4, hd=0.1, r=np.linspace(2, 1, N), m=np.linspace(0.8, 1.6, N), spacing=np.linspace(1, 3, N))
    law, topology = parse_law(law_on[0]), parse_topology(law_on[1])
    law.check_topology(topology)
    string = law.string_form(params, topology, dt)
    vehicles = []
    for i in range(1, N + 1):
        neighbours = topology.neighbours(i, N)
        vehicles.append((neighbours, law.vehicle_form(LocalGains.of_vehicle(params, i, neighbours), i, neighbours, dt)))
    forces = np.zeros(N + 1)  # what each published as its control force, the leader's 0
    link = StringLink(LinkPlan(), 0, topology.table(N), delay)
    motions: list[np.ndarray] = []
    for (position, velocity, acceleration), leader in zip(steps, leaders, strict=True):
        now = StringState(leader, np.array(position), np.array(velocity), np.array(acceleration), forces[1:].copy())
        motions.append(np.stack((np.r_[leader[0], position], np.r_[leader[1], velocity], np.r_[leader[2], acceleration], forces), axis=1))
        then = max(len(motions) - 1 - delay, 0)
        u, e = string(link.hear(now))
        for i, (neighbours, vehicle) in enumerate(vehicles, start=1):
            states_read = [
                received(NeighbourState(0, *map(float, motions[-1][j])), NeighbourState(0, *map(float, motions[then][j])), sees(i, j))
                for j in neighbours
            ]
            assert vehicle(*map(float, motions[-1][i, :3]), states_read) == (u[i - 1], e[i - 1])
        forces[1:] = u


def test_the_paper_s_law_through_the_registry_is_control_forces() -> None:
    params = PlatoonParams.create(4, hp=0.5, hd=0.1)
    x, v = np.array([-1.0, -2.5, -3.0, -4.2]), np.array([1.0, 0.9, 1.2, 1.1])
    through = Bidirectional().string_control(params, BidirectionalTopology(), StringState((0.3, 1.0, 0.0), x, v, np.zeros(4), np.zeros(4)))
    direct = control_forces(params, 0.3, 1.0, x, v)
    assert all(np.array_equal(a, b) for a, b in zip(through, direct, strict=True))


def test_acc_starts_at_its_equilibrium_gaps_and_stays_there_behind_a_constant_leader() -> None:
    params = PlatoonParams.create(5, spacing=4.0)
    run = simulate_sampled(
        params, parse_leader("constant:speed=20"), parse_disturbance("none", params, 0.05, 200), 0.05, 200, law=parse_law("acc:h=1.2")
    )
    gaps = np.diff(np.concatenate((run.leader[:, :1], run.position), axis=1), axis=1) * -1
    assert np.allclose(gaps, 4.0 + 1.2 * 20, atol=1e-9) and np.allclose(run.spacing_error, 0, atol=1e-9)


@pytest.mark.parametrize(("h", "stable"), [(1.2, True), (0.8, False)])
def test_acc_on_a_lag_of_half_a_second_is_string_stable_exactly_when_h_is_at_least_twice_tau(h: float, stable: bool) -> None:
    """Rajamani's condition h >= 2 tau, on the reference engine: N = 20 behind a braking leader, the L2 norm of
    each vehicle's spacing error falls along the string for h = 1.2 and grows for h = 0.8 (tau = 0.5)."""
    norms = spacing_error_norms(f"acc:h={h},lambda=0.5", "lag:tau=0.5", "pf", dt=0.05, steps=4000)
    ratios = norms[1:] / norms[:-1]
    assert norms[0] > 0.1
    assert (ratios < 1).all() if stable else (ratios > 1).all(), ratios


def test_a_run_of_another_law_records_it_and_is_reproduced_from_its_bag(tmp_path: Path) -> None:
    import argparse

    from platoon_core.cli.run_flags import add_run_arguments, config_from_args
    from platoon_core.run.bagread import read_config, read_run
    from platoon_core.run.record import reference_run

    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    flags = ["--N", "4", "--law", "acc:h=1.5", "--dynamics", "lag:tau=0.3", "--leader", "brake", "--duration", "10"]
    config = config_from_args(parser.parse_args([*flags, "--out", str(tmp_path), "--name", "acc"]))
    trajectory, _, status, _ = reference_run(config, tmp_path / "acc")
    recorded = read_config(tmp_path / "acc")
    assert status == "completed" and str(recorded.law.spec) == "acc:h=1.5,lambda=0.5" and recorded.dynamics == Lag(tau=0.3)
    run = read_run(tmp_path / "acc")
    assert trajectory.acceleration is not None
    # the states as read are (N + 1, K + 1), the leader first
    assert np.array_equal(run.states["acceleration"][1:].T, trajectory.acceleration), "the lag's acceleration state, recorded"
    assert np.array_equal(run.states["spacing_error"][1:, 1:].T, trajectory.spacing_error), "the law's own spacing error"
    again, _, _, _ = reference_run(recorded, tmp_path / "again")
    assert np.array_equal(again.position, trajectory.position)


@pytest.mark.parametrize(
    ("flags", "name", "said"),
    [
        (
            ["--law", "linear:h=0.5", "--topology", "bd", "--dynamics", "lag"],
            "topology",
            "--law linear: a time headway h > 0 needs a predecessor-type --topology (pf, r-pf), not bd",
        ),
        (
            ["--law", "linear:h=0.5", "--topology", "pf"],
            "dynamics",
            "--law linear: a time headway h > 0 reads the vehicle's acceleration, a state of --dynamics lag, not of double-integrator",
        ),
    ],
)
def test_a_headway_off_a_predecessor_topology_or_without_an_acceleration_state_is_refused_naming_the_flags(
    flags: list[str], name: str, said: str
) -> None:
    import argparse

    from platoon_core.cli.run_flags import add_run_arguments, config_from_args

    parser = argparse.ArgumentParser()
    add_run_arguments(parser)
    with pytest.raises(ParameterError) as refused:
        config_from_args(parser.parse_args(["--N", "4", "--duration", "1", *flags]))
    assert refused.value.name == name and said in refused.value.reason


@pytest.mark.parametrize(("law", "topology"), [("linear", "bdl"), ("linear:h=0.6", "r-pf:r=2"), ("path", "plf"), ("ploeg", "pf")])
def test_each_law_starts_at_its_equilibrium_and_stays_there_behind_a_constant_leader(law: str, topology: str) -> None:
    params = PlatoonParams.create(6, spacing=np.linspace(4, 6, 6))
    chosen = parse_law(law)
    run = simulate_sampled(
        params,
        parse_leader("constant:speed=15"),
        parse_disturbance("none", params, 0.05, 200),
        0.05,
        200,
        law=chosen,
        dynamics=parse_dynamics("lag:tau=0.4"),
        topology=parse_topology(topology),
    )
    assert np.allclose(run.spacing_error, 0, atol=1e-9) and np.allclose(run.force, 0, atol=1e-9)
    assert np.allclose(run.position[-1] - run.position[0], 15 * 10, atol=1e-9)


@pytest.mark.parametrize("law", ["ploeg", "ploeg:h=0.3", "ploeg:h=1,kp=0.5,kd=1"])
def test_ploeg_s_cacc_attenuates_the_spacing_error_along_the_string(law: str) -> None:
    """Without a communication delay its string transfer is 1 / (h s + 1) (Ploeg et al. 2011): below 1 at every
    frequency, for any headway, so each vehicle's error norm is below its predecessor's (N = 20, tau = 0.1 s)."""
    norms = spacing_error_norms(law, "lag:tau=0.1", "pf")
    assert norms[0] > 0.01 and (norms[1:] < norms[:-1]).all()


@pytest.mark.parametrize("law", ["linear", "linear:kp=4,kv=1", "linear:kp=0.2,kv=3"])
def test_a_predecessor_following_pd_law_with_constant_spacing_amplifies_the_spacing_error(law: str) -> None:
    """Seiler, Pant & Hedrick (2004): on a double integrator, predecessor following with constant spacing is string
    unstable for every gain; each vehicle's error norm exceeds its predecessor's (N = 20)."""
    norms = spacing_error_norms(law, "double-integrator", "pf")
    assert (norms[1:] > norms[:-1]).all()
