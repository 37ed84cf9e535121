"""Imperfect links: the models' statistics, a pattern that is the seed's alone, and what each vehicle holds."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.common.errors import ParameterError
from platoon_core.model.laws import StringState
from platoon_core.model.links import GilbertElliott, Independent, LinkPlan, LossPattern, StringLink, mean_loss, parse_rule
from platoon_core.model.params import PlatoonParams
from platoon_core.model.topologies import parse_topology
from platoon_core.run.config import RunConfig
from tests.fuzzing import budget

SAMPLES = 200_000


def losses(model: Independent | GilbertElliott, seed: int = 1, writer: int = 0, reader: int = 1, count: int = SAMPLES) -> np.ndarray:
    pattern = LossPattern(model, seed, writer, reader)
    return np.array([pattern.lost(n) for n in range(1, count + 1)])


def bursts(lost: np.ndarray) -> np.ndarray:
    """The lengths of the runs of consecutive losses."""
    edges = np.diff(np.concatenate(([0], lost.astype(int), [0])))
    return np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)


@pytest.mark.parametrize("p", [0.0, 0.05, 0.5, 1.0])
def test_independent_loss_loses_its_share_without_bursts(p: float) -> None:
    lost = losses(Independent(p=p))
    assert lost.mean() == pytest.approx(p, abs=0.005)
    if 0 < p < 1:  # runs of independent losses: geometric, mean 1 / (1 - p)
        assert bursts(lost).mean() == pytest.approx(1 / (1 - p), rel=0.03)


@pytest.mark.parametrize(("p", "r"), [(0.01, 0.2), (0.05, 0.5), (0.2, 0.05)])
def test_gilbert_elliott_loses_in_bursts_of_mean_length_one_over_r(p: float, r: float) -> None:
    """With a bad state that loses everything and a good one that loses nothing, the losses are the bad state's
    sojourns: geometric with mean 1/r, and a long-run share p / (p + r)."""
    model = GilbertElliott(p=p, r=r, loss_good=0.0, loss_bad=1.0)
    lost = losses(model)
    assert lost.mean() == pytest.approx(mean_loss(model), rel=0.08) and mean_loss(model) == pytest.approx(p / (p + r))
    assert bursts(lost).mean() == pytest.approx(1 / r, rel=0.08)


def test_gilbert_elliott_with_lossy_states_mixes_their_losses() -> None:
    model = GilbertElliott(p=0.1, r=0.3, loss_good=0.1, loss_bad=0.7)
    assert losses(model).mean() == pytest.approx(mean_loss(model), abs=0.01)
    assert mean_loss(model) == pytest.approx(0.25 * 0.7 + 0.75 * 0.1)


def test_a_pattern_is_a_function_of_the_seed_the_link_and_the_sample() -> None:
    model = GilbertElliott(p=0.1, r=0.3, loss_good=0.1, loss_bad=0.7)
    first = losses(model, seed=7, writer=2, reader=3, count=5000)
    assert np.array_equal(first, losses(model, seed=7, writer=2, reader=3, count=5000))
    for other in ({"seed": 8}, {"writer": 4}, {"reader": 1}):
        assert not np.array_equal(first, losses(model, **{"seed": 7, "writer": 2, "reader": 3, "count": 5000, **other}))
    skipping = LossPattern(model, 7, 2, 3)  # a realtime reader sees some samples only: the others' are as always
    asked = list(range(1, 5001, 7))
    assert [skipping.lost(n) for n in asked] == [bool(first[n - 1]) for n in asked]


def test_the_last_rule_that_names_a_link_is_its_model() -> None:
    plan = LinkPlan.parse(["ge:p=0.1", "iid:p=0.5,from=0", "none:from=0,to=2"])
    assert plan.model(1, 2) == GilbertElliott(p=0.1)
    assert plan.model(0, 3) == Independent(p=0.5)
    assert plan.model(0, 2) is None
    assert str(plan) == "ge:p=0.1,r=0.2,loss_good=0,loss_bad=1;iid:p=0.5,from=0;none:from=0,to=2"
    assert LinkPlan.parse(str(plan)) == plan
    assert LinkPlan.parse("none").perfect and str(LinkPlan.parse("none")) == "none" == str(LinkPlan())
    # a rule for every link replaces those before it
    assert LinkPlan.parse(["iid:p=0.5,from=0", "ge:p=0.1", "iid:p=0.2,to=2"]) == LinkPlan.parse(["ge:p=0.1", "iid:p=0.2,to=2"])
    assert LinkPlan.parse(["ge:p=0.1", "iid:p=0.5,to=2", "none"]).model(1, 2) is None


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("iid:p=1.5", "p must be a probability in [0, 1]"),
        ("ge:r=-0.1", "r must be a probability"),
        ("ge:loss_bad=2", "loss_bad must be a probability"),
        ("gauss:p=0.1", "unknown link model 'gauss'"),
        ("iid:q=0.1", "unknown option"),
        ("iid:p=0.1,from=one", "from= takes a vehicle's index"),
        ("iid:p=0.1,to=-1", "to= takes a vehicle's index"),
        ("iid:p=0.1,to=²", "to= takes a vehicle's index"),  # a digit to str.isdigit, not to int()
    ],
)
def test_a_bad_rule_is_refused_naming_link(text: str, reason: str) -> None:
    with pytest.raises(ParameterError, match=re.escape(reason)) as caught:
        parse_rule(text)
    assert caught.value.name == "link"


@pytest.mark.parametrize(("rule", "topology"), [("iid:p=0.1,to=6", "pf"), ("iid:p=0.1,from=0,to=3", "pf"), ("iid:p=0.1,from=6", "bd")])
def test_a_rule_that_names_no_link_of_the_run_is_refused(rule: str, topology: str) -> None:
    with pytest.raises(ParameterError, match="names no link of this run") as caught:
        RunConfig.create(PlatoonParams.create(5), law="linear", topology=topology, link=rule)
    assert caught.value.name == "link"


@budget(60)
@given(
    delay=st.integers(0, 3),
    topology=st.sampled_from(["pf", "bd", "bdl", "tpf", "plf"]),
    p=st.floats(0, 1),
    r=st.floats(0, 1),
    seed=st.integers(0, 2**32 - 1),
)
def test_each_vehicle_holds_the_last_sample_each_link_delivered(delay: int, topology: str, p: float, r: float, seed: int) -> None:
    """The reference engine's links, against their definition link by link: at step k the sample of step
    max(k - K, 0) is offered; unless its pattern loses it the vehicle now holds it; what it senses is this step's."""
    N, steps = 5, 40
    wiring = parse_topology(topology)
    table = wiring.table(N)
    plan = LinkPlan.parse([f"ge:p={p!r},r={r!r},loss_good=0.2,loss_bad=0.8", "iid:p=0.5,to=2"])
    link = StringLink(plan, seed, table, delay)
    generator = np.random.default_rng(seed)
    motions = generator.normal(size=(steps, 4, N + 1))  # x, v, a, force of [leader, 1..N] at each step
    motions[:, 3, 0] = 0.0  # the leader publishes no control force
    held = {(i, j): 0 for i in range(1, N + 1) for j in wiring.neighbours(i, N)}
    expected_patterns = {(i, j): LossPattern(model, seed, j, i) for (i, j) in held if (model := plan.model(j, i)) is not None}
    for k in range(steps):
        x, v, a, f = motions[k]
        heard = link.hear(StringState(tuple(motions[k, :3, 0]), x[1:], v[1:], a[1:], f[1:])).heard
        assert heard is not None
        offered = max(k - delay, 0)
        for (i, j), sample in held.items():
            pattern = expected_patterns.get((i, j))
            if offered == 0 or pattern is None or not pattern.lost(offered):
                sample = held[i, j] = offered
            slot = wiring.neighbours(i, N).index(j)
            sensed = abs(i - j) == 1
            now, then = motions[k, :, j], motions[sample, :, j]
            assert heard.position[i - 1, slot] == (now if sensed else then)[0]
            assert heard.velocity[i - 1, slot] == (now if sensed else then)[1]
            assert (heard.acceleration[i - 1, slot], heard.force[i - 1, slot]) == (then[2], then[3])
        ages = [max(k - held[i, j] for j in wiring.neighbours(i, N)) for i in range(1, N + 1)]
        assert link.ages().tolist() == ages
