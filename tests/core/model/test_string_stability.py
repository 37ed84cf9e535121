"""String stability from predecessor to vehicle, against the published results it must reproduce."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.model.dynamics import parse_dynamics
from platoon_core.model.laws import parse_law
from platoon_core.model.string_stability import GRID, peak, smallest_headway, string_stable, string_transfer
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
