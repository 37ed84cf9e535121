"""Sensor noise: each radar's errors are Gaussian of the model's deviations, and the seed's, pair and step alone."""

from __future__ import annotations

import numpy as np
import pytest

from platoon_core.common.errors import ParameterError
from platoon_core.model.sensors import Gaussian, NoisePattern, parse_sensor_noise


def errors(model: Gaussian, seed: int = 1, reader: int = 2, sensed: int = 1, steps: int = 100_000) -> np.ndarray:
    pattern = NoisePattern(model, seed, reader, sensed)
    return np.array([pattern.errors(k) for k in range(steps)])


def test_a_radar_errs_with_zero_mean_and_the_model_s_deviations_independently_on_position_and_speed() -> None:
    drawn = errors(Gaussian(position=0.2, speed=0.05))
    assert np.allclose(drawn.mean(axis=0), 0.0, atol=0.003)
    assert np.allclose(drawn.std(axis=0), [0.2, 0.05], rtol=0.01)
    assert abs(np.corrcoef(drawn.T)[0, 1]) < 0.01
    assert abs(np.corrcoef(drawn[:-1, 0], drawn[1:, 0])[0, 1]) < 0.01, "afresh every step"


def test_the_errors_are_the_seed_s_the_pair_s_and_the_step_s() -> None:
    model = Gaussian(position=0.1, speed=0.1)
    first = errors(model, steps=3000)
    assert np.array_equal(first, errors(model, steps=3000))
    for other in ({"seed": 2}, {"reader": 3}, {"sensed": 3}):
        assert not np.array_equal(first, errors(model, **{"steps": 3000, **other}))  # type: ignore[arg-type]
    skipping = NoisePattern(model, 1, 2, 1)  # a realtime vehicle that misses periods
    assert [skipping.errors(k) for k in range(0, 3000, 11)] == first[::11].tolist()


def test_exact_radars_are_the_default_and_print_back() -> None:
    assert parse_sensor_noise("").exact and parse_sensor_noise("none").exact
    noisy = parse_sensor_noise("gauss:position=0.1")
    assert str(noisy.spec) == "gauss:position=0.1,speed=0.05" and parse_sensor_noise(str(noisy.spec)) == noisy


@pytest.mark.parametrize(
    ("text", "reason"), [("gauss:position=-1", "standard deviation"), ("radar", "unknown sensor model"), ("gauss:x=1", "unknown option")]
)
def test_a_bad_sensor_model_is_refused_naming_the_flag(text: str, reason: str) -> None:
    with pytest.raises(ParameterError, match=reason) as caught:
        parse_sensor_noise(text)
    assert caught.value.name == "sensor_noise"
