"""The scaling fits recover known growth laws from synthetic data, and say which model fits better."""

from __future__ import annotations

import numpy as np
import pytest

from platoon_core.study.scaling import best_fit, growth, predicted_region

N = np.array([5, 10, 20, 40, 80, 150], dtype=float)
NOISE = np.exp(np.random.default_rng(7).normal(0, 0.03, N.size))  # 3 % multiplicative noise


@pytest.mark.parametrize(("alpha", "label"), [(1.0, "linear"), (2.0, "quadratic"), (3.0, "cubic")])
def test_a_power_law_is_recovered_with_its_exponent(alpha: float, label: str) -> None:
    chosen, rejected = best_fit(N, 0.7 * N**alpha * NOISE)
    assert chosen.model == "power" and rejected.model == "exponential"
    assert chosen.exponent == pytest.approx(alpha, abs=0.05)
    assert growth(chosen) == label


def test_the_95_percent_interval_covers_the_true_exponent_about_95_percent_of_the_time() -> None:
    rng = np.random.default_rng(11)
    trials = 400
    covered = 0
    for _ in range(trials):
        chosen, _ = best_fit(N, 0.7 * N**2 * np.exp(rng.normal(0, 0.1, N.size)))
        covered += chosen.interval[0] <= 2.0 <= chosen.interval[1]
    assert 0.91 <= covered / trials <= 0.98


def test_an_exponential_is_recovered_with_its_rate() -> None:
    chosen, _ = best_fit(N, 2.0 * np.exp(0.17 * N) * NOISE)
    assert chosen.model == "exponential"
    assert chosen.interval[0] <= 0.17 <= chosen.interval[1]
    assert growth(chosen) == "exponential"


def test_a_fit_needs_three_usable_points() -> None:
    with pytest.raises(ValueError, match="at least three"):
        best_fit(N[:3], np.array([1.0, np.nan, -1.0]))


@pytest.mark.parametrize(
    ("hp", "hd", "region"), [(0.0, 0.0, "B"), (0.5, 0.0, "A"), (0.5, 0.2, "C"), (1.5, 1.2, "D"), (0.2, 0.5, "E"), (0.0, 0.1, "E")]
)
def test_the_paper_regions(hp: float, hd: float, region: str) -> None:
    assert predicted_region(hp, hd)[0] == region
