"""The closed loop of any time-invariant law, model and topology, read off the law's own vehicle form."""

from __future__ import annotations

import numpy as np
import pytest

from platoon_core.common.errors import ParameterError
from platoon_core.model import theory
from platoon_core.model.dynamics import parse_dynamics
from platoon_core.model.laws import parse_law
from platoon_core.model.params import PlatoonParams
from platoon_core.model.string_model import closed_loop, stability_margin
from platoon_core.model.topologies import parse_topology
from platoon_core.study.scaling import fit_power


def margins(law: str, dynamics: str, topology: str, Ns: list[int]) -> np.ndarray:
    return np.array(
        [stability_margin(PlatoonParams.create(N), parse_law(law), parse_dynamics(dynamics), parse_topology(topology)) for N in Ns]
    )


@pytest.mark.parametrize(("hp", "hd", "N"), [(0.0, 0.0, 5), (0.5, 0.1, 8), (0.3, 0.3, 12)])
def test_the_paper_s_law_has_the_paper_s_closed_loop(hp: float, hd: float, N: int) -> None:
    """Read off the vehicle form, the paper's law on the double integrator is the matrix of its theory."""
    params = PlatoonParams.create(N, hp=hp, hd=hd, r=np.linspace(2, 1, N), a=np.linspace(1.5, 1, N), m=np.linspace(1, 2, N), warn=False)
    margin = stability_margin(params, parse_law("bidirectional"), parse_dynamics("double-integrator"), parse_topology("bd"))
    assert margin == pytest.approx(-theory.spectral_abscissa(params), rel=1e-9, abs=1e-12)


def test_the_margin_of_a_bidirectional_string_decays_as_one_over_n_squared_and_the_leader_s_state_keeps_it() -> None:
    """Zheng et al. (2016): linear feedback on bd loses its margin as O(1/N^2); on plf and bdl, where every vehicle
    reads the leader, it stays bounded away from 0."""
    Ns = [10, 20, 40, 80]
    fit = fit_power(np.array(Ns, dtype=float), margins("linear", "double-integrator", "bd", Ns))
    assert fit.exponent == pytest.approx(-2, abs=0.15)
    for topology in ("plf", "bdl"):
        kept = margins("linear", "double-integrator", topology, Ns)
        assert kept.min() > 0.5 * kept.max() > 0


def test_predecessor_following_keeps_its_margin_whatever_the_length() -> None:
    """A pf string is a cascade: its modes are each vehicle's, so the margin does not depend on N."""
    kept = margins("acc:h=1.2,lambda=0.5", "lag:tau=0.5", "pf", [3, 30, 300])
    assert kept.max() - kept.min() < 1e-9 and kept.min() > 0


@pytest.mark.parametrize(
    ("law", "dynamics", "topology", "name", "said"),
    [
        ("ploeg", "lag", "pf", "law", "ploeg keeps a controller state of its own"),
        (
            "path",
            "double-integrator",
            "plf",
            "dynamics",
            "--law path reads the acceleration of a vehicle, not a state of --dynamics double-integrator",
        ),
    ],
)
def test_a_law_without_a_linear_model_on_this_vehicle_model_is_refused_naming_the_flag(
    law: str, dynamics: str, topology: str, name: str, said: str
) -> None:
    with pytest.raises(ParameterError) as refused:
        closed_loop(PlatoonParams.create(4), parse_law(law), parse_dynamics(dynamics), parse_topology(topology))
    assert refused.value.name == name and said in refused.value.reason
