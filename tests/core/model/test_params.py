"""Parameters are checked with messages that name the parameter and its range."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from platoon_core.common.errors import ParameterError
from platoon_core.model.params import PlatoonParams, TheoryWarning


def test_scalars_broadcast_and_lists_are_kept() -> None:
    p = PlatoonParams.create(3, 0.5, 0.0, r=[3, 2, 1], a=2.0, m=1.5, spacing=[1, 2, 3])
    assert p.r.tolist() == [3, 2, 1]
    assert p.a.tolist() == [2, 2, 2]
    assert p.follower("r").tolist() == [2, 1, 0]
    assert p.initial_positions(10.0).tolist() == [9, 7, 4]


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"N": 0}, "N"),
        ({"N": 2.5}, "N"),
        ({"N": 3, "hp": math.nan}, "hp"),
        ({"N": 3, "hd": math.inf}, "hd"),
        ({"N": 3, "r": -1.0}, "r"),
        ({"N": 3, "a": [1, 0, 1]}, "a"),
        ({"N": 3, "m": [1, 1]}, "m"),
        ({"N": 3, "spacing": [1, math.nan, 1]}, "spacing"),
        ({"N": 3, "r": "fast"}, "r"),
    ],
)
def test_invalid_parameters_name_themselves(kwargs: dict, name: str) -> None:
    with pytest.raises(ParameterError) as error:
        PlatoonParams.create(**kwargs)
    assert error.value.name == name
    assert str(error.value).startswith(f"{name}:")


def test_yaml_with_unknown_key_is_rejected(tmp_path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("N: 3\nhp: 0.5\ngain: 2\n")
    with pytest.raises(ParameterError, match="gain: unknown parameter"):
        PlatoonParams.from_yaml(path)


def test_yaml_values_are_overridden_by_flags(tmp_path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("N: 3\nhp: 0.5\nr: [3, 2, 1]\n")
    p = PlatoonParams.from_yaml(path, hp=0.2)
    assert (p.N, p.hp, p.r.tolist()) == (3, 0.2, [3, 2, 1])


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [({"hp": 0.5, "r": [1, 2, 1]}, r"r_i >= r_\(i\+1\)"), ({"hp": 0.1, "hd": 0.3}, "region E"), ({"hp": 2, "hd": 1.0}, "region D")],
)
def test_assumptions_of_the_paper_warn(kwargs: dict, fragment: str) -> None:
    with pytest.warns(TheoryWarning, match=fragment):
        PlatoonParams.create(3, **kwargs)


def test_paper_setups_do_not_warn() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        PlatoonParams.create(10, 0.5, 0.2, r=np.linspace(2, 1, 10))
