"""String stability from predecessor to vehicle, against the published results it must reproduce."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.common.errors import ParameterError
from platoon_core.model.combination import combine
from platoon_core.model.dynamics import parse_dynamics
from platoon_core.model.laws import parse_law
from platoon_core.model.params import PlatoonParams
from platoon_core.model.string_stability import (
    GRID,
    head_to_tail,
    head_to_tail_transfer,
    peak,
    smallest_headway,
    string_stable,
    string_transfer,
)
from platoon_core.model.topologies import parse_topology
from platoon_core.run.simulate import simulate_sampled
from platoon_core.scenarios import parse_disturbance, parse_leader
from platoon_core.study.validation import spacing_error_norms
from tests.fuzzing import budget


@pytest.mark.parametrize("tau", [0.1, 0.5, 1.0])
def test_rajamani_s_acc_is_string_stable_exactly_from_twice_the_actuator_lag(tau: float) -> None:
    assert smallest_headway(parse_law("acc:lambda=0.5"), parse_dynamics(f"lag:tau={tau}")) == pytest.approx(2 * tau, abs=2e-6)


@pytest.mark.parametrize(("law", "tau"), [("ploeg", 0.1), ("ploeg:h=0.3,kp=1,kd=2", 0.5)])
def test_ploeg_s_cacc_without_a_delay_is_one_over_h_s_plus_one(law: str, tau: float) -> None:
    chosen = parse_law(law)
    transfer = string_transfer(chosen, parse_dynamics(f"lag:tau={tau}"))
    omega = np.logspace(-2, 2, 50)
    assert np.allclose(transfer(omega), 1 / (1j * omega * chosen.h + 1), rtol=1e-10)  # type: ignore[attr-defined]
    assert string_stable(transfer)


def test_ploeg_s_smallest_headway_grows_with_the_delay_and_without_the_feed_forward_is_far_larger() -> None:
    """Ploeg et al. (2011): with a communication delay the smallest string-stable h grows with it; the same gains as
    a PD on e_i, nothing fed forward, need a far larger h (tau = 0.1 s)."""
    lag = parse_dynamics("lag:tau=0.1")
    delays = [0.0, 0.05, 0.1, 0.2]
    headways = [smallest_headway(parse_law("ploeg"), lag, delay) for delay in delays]
    assert headways[0] < 1e-5 and all(a < b for a, b in itertools.pairwise(headways))
    assert smallest_headway(parse_law("linear:kp=0.2,kv=0.7"), lag, 0.1) > 3 * headways[2]


@budget(60)
@given(st.floats(0.05, 20), st.floats(0.05, 20))
def test_predecessor_following_with_constant_spacing_is_string_unstable_for_every_gain(kp: float, kv: float) -> None:
    """Seiler, Pant & Hedrick (2004): on a double integrator, Gamma = (kv s + kp) / (s^2 + kv s + kp) peaks above 1."""
    transfer = string_transfer(parse_law(f"linear:kp={kp},kv={kv}"), parse_dynamics("double-integrator"))
    assert not string_stable(transfer) and peak(transfer).gain > 1


@pytest.mark.parametrize(
    ("law", "dynamics", "delay"),
    [("acc:h=0.8", "lag:tau=0.5", 0.0), ("linear:kp=2,kv=0.5", "double-integrator", 0.0), ("ploeg", "lag:tau=0.1", 0.1)],
)
def test_the_peak_is_the_largest_gain_at_every_frequency(law: str, dynamics: str, delay: float) -> None:
    """Exact (rational) or searched (a delay), the peak is no less than the gain anywhere on a fine grid, and is
    the gain at its own frequency."""
    transfer = string_transfer(parse_law(law), parse_dynamics(dynamics), delay)
    top = peak(transfer)
    assert top.gain >= np.abs(transfer(GRID)).max() - 1e-12
    assert abs(transfer(np.array([top.frequency]))[0]) == pytest.approx(top.gain, rel=1e-9)


@pytest.mark.parametrize(("law", "dynamics"), [("acc:h=0.8", "lag:tau=0.5"), ("acc:h=1.2", "lag:tau=0.5"), ("ploeg", "lag:tau=0.1")])
def test_a_run_s_spacing_error_grows_along_the_string_by_no_more_than_the_peak(law: str, dynamics: str) -> None:
    """The L2 gain from one vehicle's spacing error to the next is at most the peak of Gamma: the reference
    engine's run of 20 vehicles behind a braking leader (dt = 0.01 s) stays within it, and grows only where the
    peak is above 1."""
    norms = spacing_error_norms(law, dynamics, "pf", steps=8000)
    ratios = norms[1:] / norms[:-1]
    gain = peak(string_transfer(parse_law(law), parse_dynamics(dynamics))).gain
    assert ratios.max() <= gain * 1.01
    assert (ratios.max() > 1) == (gain > 1 + 1e-9)


@pytest.mark.parametrize(
    ("law", "dynamics", "N"), [("acc:h=0.5", "lag:tau=0.5", 6), ("linear", "double-integrator", 8), ("ploeg", "lag:tau=0.2", 5)]
)
def test_head_to_tail_over_pf_is_gamma_to_the_length(law: str, dynamics: str, N: int) -> None:
    """Over pf the last vehicle's position is Gamma^N of the leader's, its spacing error Gamma^(N-1) of the first's."""
    chosen, model = parse_law(law), parse_dynamics(dynamics)
    gamma = string_transfer(chosen, model)
    params = PlatoonParams.create(N)
    if not chosen.time_invariant:
        with pytest.raises(ParameterError, match="controller state of its own"):
            head_to_tail(params, chosen, model, parse_topology("pf"))
        return
    position = head_to_tail_transfer(params, chosen, model, parse_topology("pf"))
    spacing = head_to_tail_transfer(params, chosen, model, parse_topology("pf"), spacing=True)
    for w in (0.01, 0.3, 1.0, 4.0):
        one = complex(gamma(np.array([w]))[0])
        assert position(w) == pytest.approx(one**N, rel=1e-9) and spacing(w) == pytest.approx(one ** (N - 1), rel=1e-9)
    assert head_to_tail(params, chosen, model, parse_topology("pf")).gain == pytest.approx(peak(gamma).gain ** N, rel=1e-6)


@pytest.mark.parametrize(
    ("law", "dynamics", "topology", "delay_steps"),
    [
        ("linear", "double-integrator", "bd", 0),
        ("linear:kp=0.5,kv=1", "lag:tau=0.2", "tpf", 10),  # the second predecessor's state comes over the link
        ("path", "lag:tau=0.5", "plf", 10),  # the leader's speed and acceleration, the predecessor's acceleration
        ("linear", "lag:tau=0.3", "graph:1=[0],2=[1,3],3=[2,0],4=[3,0]", 5),
    ],
)
def test_a_run_s_steady_sine_amplitudes_are_the_head_to_tail_gains(law: str, dynamics: str, topology: str, delay_steps: int) -> None:
    """A leader whose speed swings at w: in the steady state the last vehicle's speed swings by |T_N0(j w)| times as
    much, and its spacing error by |e_N / e_1| times the first's; a delay of K steps is theta = K dt of the theory."""
    dt, N, w = 0.01, 4 if topology.startswith("graph") else 6, 0.6
    c = combine(law, dynamics, topology, N)
    params = PlatoonParams.create(N)
    leader = parse_leader(f"sine:speed=1,amplitude=0.5,frequency={w / (2 * np.pi)!r}")
    steps = 30_000
    none = parse_disturbance("none", params, dt, steps)
    run = simulate_sampled(params, leader, none, dt, steps, law=c.law, dynamics=c.dynamics, topology=c.topology, delay_steps=delay_steps)
    settled = slice(steps // 2, None)
    swing = lambda series: (series[settled].max() - series[settled].min()) / 2  # noqa: E731
    expected = head_to_tail_transfer(params, *c, delay=delay_steps * dt)
    assert swing(run.velocity[:, -1]) / 0.5 == pytest.approx(abs(expected(w)), rel=0.02)
    ratio = swing(run.spacing_error[:, -1]) / swing(run.spacing_error[:, 0])
    spacing = head_to_tail_transfer(params, *c, delay=delay_steps * dt, spacing=True)
    assert ratio == pytest.approx(abs(spacing(w)), rel=0.03, abs=1e-6)
