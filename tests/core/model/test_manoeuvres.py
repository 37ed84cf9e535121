"""Manoeuvres: who is in the platoon at each step, and a run whose platoon changes, in the reference engine."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.common.errors import ParameterError
from platoon_core.graph.streams import DEFAULT_WINDOW
from platoon_core.model.manoeuvres import MANOEUVRES, Entry, parse_manoeuvre, parse_roster
from platoon_core.run.bagread import read_run
from platoon_core.run.record import reference_run, sampled_run
from platoon_core.study.runs import recorded_metrics
from tests.fuzzing import budget, manoeuvre_texts, well_formed_manoeuvres
from tests.helpers import assert_readable_by_rosbags_and_mcap
from tests.protocol_platoon import config_of
from tests.scenarios import EVERY_KIND, manoeuvre_flags

#: A run of four vehicles 5 m apart that every kind changes: dt 0.1 s, 60 steps.
RUN = ["--N", "4", "--hp", "0.5", "--spacing", "5", "--dt", "0.1", "--duration", "6"]


@pytest.mark.parametrize("text", EVERY_KIND)
def test_every_kind_is_written_back_as_it_was_given(text: str) -> None:
    manoeuvre = parse_manoeuvre(text)
    assert str(manoeuvre.spec) == text
    assert parse_manoeuvre(str(manoeuvre.spec)) == manoeuvre
    assert set(MANOEUVRES) == {"cut-in", "leave", "join"}


def test_vehicles_that_enter_are_numbered_on_in_time_order_and_modelled_on_their_neighbour() -> None:
    roster = parse_roster(["join:at=4,gap=8", "cut-in:at=2,ahead-of=3,gap=2.5", "join:at=5,gap=1"], 4, 0.1, 60)
    assert [(s.first, s.end, s.order) for s in roster.stages] == [
        (0, 20, (1, 2, 3, 4)),
        (20, 40, (1, 2, 5, 3, 4)),
        (40, 50, (1, 2, 5, 3, 4, 6)),
        (50, 60, (1, 2, 5, 3, 4, 6, 7)),
    ]
    assert roster.stages[1].entry == Entry(5, 3, 2.5) and roster.stages[2].entry == Entry(6, 4, -8.0)
    assert roster.model == (1, 2, 3, 4, 3, 4, 4), "a vehicle joining behind one that joined is modelled on that one's model"
    assert str(roster) == "cut-in:at=2,ahead-of=3,gap=2.5;join:at=4,gap=8;join:at=5,gap=1"


def test_a_vehicle_is_recorded_from_the_step_it_enters_to_the_step_it_leaves() -> None:
    roster = parse_roster(EVERY_KIND, 4, 0.1, 60)
    recorded = roster.recorded()
    assert recorded.shape == (61, 6)
    assert recorded[:31, 1].all() and not recorded[31:, 1].any(), "vehicle 2 leaves at step 30: its state there is its last"
    assert not recorded[:20, 4].any() and recorded[20:, 4].all(), "the cut-in's vehicle 5 enters at step 20"
    assert not recorded[:40, 5].any() and recorded[40:, 5].all()
    assert recorded[:, [0, 2, 3]].all()


@pytest.mark.parametrize(
    ("texts", "said"),
    [
        (["leave:at=2,vehicle=7"], "vehicle=7: no such vehicle in the platoon at t = 2 s"),
        (["leave:at=2,vehicle=2", "cut-in:at=3,ahead-of=2,gap=1"], "ahead-of=2: no such vehicle in the platoon at t = 3 s"),
        (["leave:at=2,vehicle=1.5"], "vehicle=1.5: no such vehicle"),
        (["leave:at=2"], "give vehicle=I"),
        (["join:at=6,gap=1"], "at must fall within the run, between 0.1 and 5.9 s"),
        (["join:at=0,gap=1"], "at must be > 0 s"),
        (["join:gap=1"], "at must be > 0 s, got none"),
        (["join:at=1,gap=0"], "gap must be > 0 m"),
        (["cut-in:at=1,ahead-of=2"], "gap must be > 0 m, got none"),
        (["join:at=1,gap=1", "leave:at=1.04,vehicle=2"], "overlap: both fall on step 10"),
        (["leave:at=1,vehicle=1", "leave:at=2,vehicle=2", "leave:at=3,vehicle=3", "leave:at=4,vehicle=4"], "a platoon keeps one"),
        (["overtake:at=1"], "unknown manoeuvre 'overtake'; choose one of cut-in, leave, join"),
        (["join:at=1,gap=1,speed=3"], "join: unknown option 'speed=3'"),
    ],
)
def test_a_manoeuvre_that_does_not_fit_the_run_is_named(texts: list[str], said: str) -> None:
    with pytest.raises(ParameterError, match="manoeuvre") as refused:
        parse_roster(texts, 4, 0.1, 60)
    assert said in str(refused.value)


@budget(300)
@given(st.one_of(st.lists(well_formed_manoeuvres, max_size=4), st.lists(manoeuvre_texts, max_size=4)))
def test_any_manoeuvre_text_is_a_roster_or_an_error_naming_the_flag(texts: list[str]) -> None:
    try:
        roster = parse_roster(texts, 4, 0.1, 60)
    except ParameterError as error:
        assert error.name == "manoeuvre"
    else:
        assert roster.recorded().any(axis=1).all(), "a platoon keeps a vehicle at every step"
        assert parse_roster(str(roster), 4, 0.1, 60) == roster, "what a run records plans the same roster"


@pytest.mark.parametrize(
    ("flags", "said"),
    [
        (["--disturbance", "worst:tf=1"], "--disturbance worst is computed from the string's state"),
        (
            ["--law", "linear", "--topology", "graph:1=[0],2=[1],3=[2],4=[3]"],
            "--topology graph (or FILE.yaml) names the neighbours of fixed vehicles",
        ),
    ],
)
def test_what_a_change_of_the_platoon_cannot_carry_over_is_refused_naming_the_flag(flags: list[str], said: str) -> None:
    with pytest.raises(ParameterError, match="manoeuvre") as refused:
        config_of(*RUN, *flags, "--manoeuvre", "leave:at=3,vehicle=2")
    assert said in str(refused.value)


FALLBACK = ["--fallback", "acc", "--fallback-after", "0.15"]
#: Laws that read only vehicles ahead (and the leader): a vehicle that leaves or joins at the back changes nothing
#: ahead of it. Each reads what a vehicle publishes with its state (PATH the accelerations, over the lag's state;
#: Ploeg's the predecessor's input, from a controller state of its own, with brakes the sine reaches).
AHEAD_ONLY = [
    ["--law", "acc", "--spacing", "5"],
    ["--law", "linear", "--topology", "tpf"],
    ["--law", "path", "--dynamics", "lag:tau=0.4"],
    ["--law", "ploeg", "--dynamics", "lag:tau=0.4,accel_min=-0.4", "--spacing", "5"],  # its controller state carried
    # links that lose samples in bursts, noisy radars and a fallback: each link's pattern is its two vehicles'
    [*("--law", "path", "--dynamics", "lag:tau=0.4", "--link", "ge:p=0.2,r=0.3", "--sensor-noise", "gauss:position=0.05"), *FALLBACK],
    ["--law", "ploeg", "--dynamics", "lag:tau=0.4", "--spacing", "5", "--link", "iid:p=0.4", *FALLBACK],
    ["--law", "path", "--dynamics", "lag:tau=0.4", "--delay-steps", "3", "--link", "iid:p=0.2", *FALLBACK],  # samples in flight
]


@pytest.mark.parametrize("flags", AHEAD_ONLY, ids=lambda flags: "-".join(flags[1::2]))
@pytest.mark.parametrize("change", ["join:at=2.5,gap=6", "leave:at=2.5,vehicle=4"])
def test_a_change_at_the_back_leaves_every_vehicle_ahead_as_the_run_without_it(flags: list[str], change: str) -> None:
    """Bit for bit: a stage picks up the leader, the disturbances, the vehicle model's state and what each vehicle
    published exactly where the stage before left them."""
    common = [*RUN, *flags, "--leader", "sine:speed=1,amplitude=0.5,frequency=0.3", "--disturbance", "sine:vehicle=0,amplitude=0.3"]
    plain, changed = sampled_run(config_of(*common)), sampled_run(config_of(*common, "--manoeuvre", change))
    ahead = slice(0, 3)
    for name in ("position", "velocity"):
        assert np.array_equal(getattr(changed, name)[:, ahead], getattr(plain, name)[:, ahead]), name
    for name in ("force", "disturbance", "spacing_error"):
        assert np.array_equal(getattr(changed, name)[:, ahead], getattr(plain, name)[:, ahead]), name
    for name in ("acceleration", "link_age", "fallback"):
        if getattr(plain, name) is not None:
            assert np.array_equal(getattr(changed, name)[:, ahead], getattr(plain, name)[:, ahead]), name
    if plain.fallback is not None:
        assert plain.fallback[:, ahead].any(), "the fallback was used ahead"


def test_a_link_a_cut_in_makes_delivers_its_first_sample_and_the_links_it_keeps_go_on() -> None:
    """Over links that lose nearly every sample, vehicle 3's link from the vehicle that cut in ahead of it is new at
    step 20: its first sample is delivered (age 0); the others keep their ages."""
    flags = [*RUN, "--law", "path", "--dynamics", "lag:tau=0.4", "--link", "iid:p=0.95", "--seed", "3"]
    plain = sampled_run(config_of(*flags))
    run = sampled_run(config_of(*flags, "--manoeuvre", "cut-in:at=2,ahead-of=3,gap=2.5"))
    assert run.link_age is not None and plain.link_age is not None
    assert np.array_equal(run.link_age[:, :2], plain.link_age[:, :2]), "vehicles 1 and 2 read as before"
    leader_link = plain.link_age[20, 2]  # vehicle 3 reads the leader and its predecessor over plf
    assert leader_link > 0 and run.link_age[19, 2] == plain.link_age[19, 2]
    # its new link is fresh, so its oldest sample is the leader's, kept (with seed 3, the older of its two before too)
    assert run.link_age[20, 2] == leader_link
    assert run.link_age[20, 4] == 0 and run.link_age[21:, 4].max() > 0, "the new vehicle's links start fresh, then lose"


def test_over_a_delayed_link_a_new_link_is_heard_from_its_writer_s_state_at_the_change_until_it_has_older_ones() -> None:
    """Vehicle 3 reads vehicle 1 once vehicle 2 has left at step 30, over links 3 steps late: the first sample of that
    new link is vehicle 1's state at step 30 (age 0), held while the samples in flight catch up (ages 1, 2, 3), and
    from then on 3 steps late, as every link; vehicle 4's link from vehicle 3 goes on 3 steps late throughout."""
    flags = ["--law", "ploeg", "--dynamics", "lag:tau=0.4", "--delay-steps", "3", "--manoeuvre", "leave:at=3,vehicle=2"]
    run = sampled_run(config_of(*RUN, *flags))
    assert run.link_age is not None
    ages = np.rint(run.link_age / 0.1).astype(int)
    assert ages[30:36, 2].tolist() == [0, 1, 2, 3, 3, 3]
    assert ages[3:, 3].tolist() == [3] * (ages.shape[0] - 3)


def test_a_cut_in_makes_its_follower_s_spacing_error_jump_and_a_leave_retargets_the_follower() -> None:
    config = config_of(*RUN, *manoeuvre_flags(["cut-in:at=2,ahead-of=3,gap=2.5", "leave:at=4,vehicle=2"]))
    run = sampled_run(config)
    x, e = run.position, run.spacing_error
    assert x[20, 4] == x[20, 2] + 2.5 and run.velocity[20, 4] == run.velocity[20, 2], "enters 2.5 m ahead, at its speed"
    assert e[20, 2] == pytest.approx(2.5 - 5.0), "vehicle 3 now reads the new vehicle: its Delta jumps to gap - spacing"
    assert e[19, 2] == pytest.approx(x[19, 1] - x[19, 2] - 5.0)
    assert e[40, 4] == pytest.approx(x[40, 0] - x[40, 4] - 5.0), "after vehicle 2 leaves, vehicle 5 reads vehicle 1"
    assert np.isnan(x[:20, 4]).all() and np.isnan(x[41:, 1]).all() and not np.isnan(x[40, 1])
    assert np.isnan(run.force[40:, 1]).all() and np.isfinite(run.force[:40, 1]).all()
    assert run.roster is not None and (np.isfinite(x) == run.present()).all()


def test_a_manoeuvred_run_s_bag_holds_each_vehicle_while_it_is_in_the_platoon(tmp_path: Path) -> None:
    config = config_of(
        *RUN, *manoeuvre_flags(EVERY_KIND), "--link", "iid:p=0.3", "--law", "path", "--fallback", "acc", window=DEFAULT_WINDOW
    )
    trajectory, _, status, _ = reference_run(config, tmp_path / "run")
    assert status == "completed"
    assert_readable_by_rosbags_and_mcap(tmp_path / "run")
    run = read_run(tmp_path / "run")
    assert run.config.roster == config.roster and run.partial is None
    assert (run.counts == run.expected).all(), "one state per vehicle and step while it is in the platoon, none outside"
    recorded = run.trajectory()
    for name in ("position", "velocity", "force", "spacing_error"):
        assert np.array_equal(getattr(recorded, name), getattr(trajectory, name), equal_nan=True), name
    assert config.roster is not None
    inside = config.roster.members()
    assert recorded.link_age is not None and trajectory.link_age is not None and trajectory.fallback is not None
    assert np.array_equal(recorded.link_age[inside], trajectory.link_age[inside]) and trajectory.link_age[inside].max() > 0
    assert recorded.fallback is not None and np.array_equal(recorded.fallback[inside], trajectory.fallback[inside])
    metrics = recorded_metrics(tmp_path / "run")
    assert metrics["manoeuvres"] == str(config.roster) and metrics["h_max"] is None
    assert metrics["min_gap"] == pytest.approx(2.5, rel=0.2), "the cut-in's gap, the closest any vehicle came"
    assert len(metrics["propagation"]["spacing_error_l2"]) == 6
