"""One vehicle's protocol, message by message: what it accepts, when it steps, what it publishes, and its periods."""

from __future__ import annotations

import functools
import math
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.common.errors import ParameterError
from platoon_core.graph.authentication import RunKey
from platoon_core.graph.cdr import DisturbanceCodec, StateCodec
from platoon_core.model.control import hold_step, local_control_force
from platoon_core.model.laws import NeighbourState
from platoon_core.model.links import LinkPlan, LossPattern
from platoon_core.protocol.vehicle_stepper import DISTURBANCE, STATE, VEHICLE_PARAMETERS, Input, VehicleSettings, VehicleStepper
from tests.fuzzing import budget

RUN = "run-1"
KEY = RunKey.generate()
STATES, DISTURBANCES = StateCodec(RUN, KEY), DisturbanceCodec(RUN, KEY)


class Clock:
    """A monotonic clock the test moves by hand."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def settings(index: int = 2, **values: Any) -> VehicleSettings:
    parameters = {**VEHICLE_PARAMETERS, "num_vehicles": 3, "run_id": RUN, "num_steps": 20, "dt": 0.1, "window": 4, **values}
    return VehicleSettings.from_parameters(index, parameters)


def stepper(index: int = 2, clock: Clock | None = None, **values: Any) -> tuple[VehicleStepper, list[str]]:
    rejected: list[str] = []
    return VehicleStepper(settings(index, **values), KEY, rejected.append, monotonic=clock or Clock(), wall_ns=lambda: 42), rejected


def state(index: int, step: int, position: float = 0.0, velocity: float = 0.0, run: str = RUN, key: RunKey | None = KEY) -> bytes:
    return StateCodec(run, key).encode(0, index, step, (position, velocity, 0.0, 0.0, 0.0, 0.0))


def disturbance(index: int, first: int, last: int, force: float = 0.0) -> bytes:
    return DISTURBANCES.encode(0, index, first, last, force)


def steps(out: list[tuple[int, bytes]]) -> list[int]:
    return [step for step, _ in out]


# ---------------------------------------------------------------------------------------------------- lockstep


def test_a_step_is_computed_once_its_three_inputs_are_here_and_follows_the_law() -> None:
    vehicle, rejected = stepper(2, r=1.5, a=0.5, m=2.0, hp=0.3, hd=0.1, r_follower=1.0, a_follower=1.0, initial_position=-5.0)
    assert steps(vehicle.start()) == [0]
    assert vehicle.missing() == [Input(STATE, 1), Input(STATE, 3), Input(DISTURBANCE, 2)]
    assert vehicle.on_neighbour(0, state(1, 0, position=1.0, velocity=2.0)) == []
    assert vehicle.on_neighbour(1, state(3, 0, position=-9.0, velocity=0.5)) == []
    assert vehicle.missing() == [Input(DISTURBANCE, 2)]
    out = vehicle.on_disturbance(disturbance(2, 0, 9, force=0.25))
    assert steps(out) == [1] and rejected == []
    force, spacing_error = local_control_force(
        vehicle.settings.gains, -5.0, 0.0, 0.0, [NeighbourState(0, 1.0, 2.0, 0.0, 0.0), NeighbourState(0, -9.0, 0.5, 0.0, 0.0)]
    )
    position, velocity = hold_step(-5.0, 0.0, (force + 0.25) / 2.0, 0.1)
    index, step, x, v = STATES.decode(out[0][1])
    assert (index, step, x, v) == (2, 1, position, velocity)
    assert vehicle.held == (force, 0.25, spacing_error)


def test_the_last_vehicle_needs_no_follower_and_inputs_before_start_wait_for_it() -> None:
    vehicle, _ = stepper(3)
    assert vehicle.on_neighbour(0, state(2, 0)) == [] and vehicle.on_disturbance(disturbance(3, 0, 19)) == []
    assert steps(vehicle.start()) == [0, 1], "its initial state, then the step its inputs already allow"


def test_a_segment_covers_its_steps_and_the_stepper_runs_as_far_as_its_inputs_go() -> None:
    vehicle, _ = stepper(3)
    vehicle.start()
    vehicle.on_disturbance(disturbance(3, 0, 2))
    for k in range(4):
        vehicle.on_neighbour(0, state(2, k))
    assert vehicle.step == 3 and vehicle.missing() == [Input(DISTURBANCE, 3)]
    assert steps(vehicle.on_disturbance(disturbance(3, 3, 19))) == [4]


@pytest.mark.parametrize(
    ("message", "reason"),
    [
        (state(1, 0, run="another"), "not of run"),
        (state(3, 0), "claiming vehicle 3"),
        (state(1, 0, position=math.inf), "claiming vehicle 1 step 0 (position inf"),
        (state(1, 8), "step 8 from vehicle 1 at step 0 (duplicate, stale or too far ahead)"),  # lead: window 4 + N 3
        (b"\x00" * 7, "7-byte state"),
        (state(1, 0, key=None), "state of run 'run-1' without the run key's tag"),
        (state(1, 0, key=RunKey.generate()), "without the run key's tag (forged, or from a host with another --run-key)"),
    ],
)
def test_a_predecessor_state_a_lockstep_run_must_not_use_is_rejected(message: bytes, reason: str) -> None:
    vehicle, rejected = stepper(2)
    vehicle.start()
    assert vehicle.on_neighbour(0, message) == []
    assert len(rejected) == 1 and reason in rejected[0]
    assert vehicle.inputs[0] == {}


def test_a_duplicate_and_a_stale_state_are_rejected() -> None:
    vehicle, rejected = stepper(3)
    vehicle.start()
    vehicle.on_disturbance(disturbance(3, 0, 19))
    vehicle.on_neighbour(0, state(2, 1))
    vehicle.on_neighbour(0, state(2, 1))  # duplicate, buffered
    vehicle.on_neighbour(0, state(2, 0))  # steps 0 and 1
    vehicle.on_neighbour(0, state(2, 0))  # stale
    assert vehicle.step == 2
    assert [reason.split(" (")[1] for reason in rejected] == ["duplicate, stale or too far ahead)"] * 2


@pytest.mark.parametrize(
    ("segment", "reason"),
    [
        ((2, 1, 5), "segments are contiguous, starting at step 0"),  # a gap
        ((2, 0, 20), "ending before step 20"),  # past the run
        ((3, 0, 5), "for vehicle 3"),  # another vehicle's
        ((2, 5, 4), "steps 5..4"),  # empty
    ],
)
def test_a_disturbance_segment_that_does_not_continue_the_last_is_rejected(segment: tuple[int, int, int], reason: str) -> None:
    vehicle, rejected = stepper(2)
    assert vehicle.on_disturbance(disturbance(*segment)) == []
    assert len(rejected) == 1 and reason in rejected[0]
    assert vehicle.disturbance_next == 0


def test_a_non_finite_force_is_rejected() -> None:
    vehicle, rejected = stepper(2)
    vehicle.on_disturbance(disturbance(2, 0, 3, force=math.nan))
    assert len(rejected) == 1 and vehicle.disturbance_next == 0


def test_the_final_state_is_the_last_and_nothing_comes_after_it() -> None:
    vehicle, _ = stepper(3, num_steps=3)
    vehicle.start()
    vehicle.on_disturbance(disturbance(3, 0, 2))
    out = [step for k in range(5) for step in steps(vehicle.on_neighbour(0, state(2, k)))]
    assert out == [1, 2, 3] and vehicle.finished


@pytest.mark.parametrize("role", ["predecessor", "follower", "disturbance"])
@budget(300)
@given(data=st.binary(max_size=200))
def test_no_bytes_on_any_input_raise_or_move_the_vehicle(role: str, data: bytes) -> None:
    vehicle, _ = stepper(2)
    vehicle.start()
    feed = {"predecessor": functools.partial(vehicle.on_neighbour, 0), "follower": functools.partial(vehicle.on_neighbour, 1)}
    assert feed.get(role, vehicle.on_disturbance)(data) == []
    assert vehicle.step == 0


@pytest.mark.parametrize(
    ("values", "name"),
    [
        ({"r": 0.0}, "r"),
        ({"m": math.nan}, "m"),
        ({"a_follower": -1.0}, "a_follower"),
        ({"hp": math.inf}, "hp"),
        ({"mode": "fast"}, "mode"),
        ({"loss": 1.0}, "loss"),
        ({"num_vehicles": 1}, "index"),
    ],
)
def test_bad_parameters_name_the_parameter(values: dict[str, Any], name: str) -> None:
    with pytest.raises(ParameterError) as error:
        settings(2, **values)
    assert error.value.name == name


# ---------------------------------------------------------------------------------------------------- manoeuvres

#: Three vehicles whose platoon changes at step 10 (dt 0.1 s, 20 steps): the parameters every vehicle plans it from.
PLATOON = {"platoon_r": [1.0, 1.5, 2.0], "platoon_a": [1.0, 1.0, 1.0], "platoon_m": [1.0, 2.0, 1.0], "platoon_spacing": [5.0, 5.0, 5.0]}


def test_a_vehicle_that_leaves_publishes_up_to_the_step_it_leaves_at_and_takes_nothing_after_it() -> None:
    vehicle, rejected = stepper(2, manoeuvres="leave:at=1,vehicle=2", **PLATOON)
    assert vehicle.neighbours == (1, 3)
    out = steps(vehicle.start()) + steps(vehicle.on_disturbance(disturbance(2, 0, 19)))
    for k in range(15):
        out += steps(vehicle.on_neighbour(0, state(1, k))) + steps(vehicle.on_neighbour(1, state(3, k)))
    assert out == list(range(11)) and vehicle.finished
    assert rejected == [], "the states of the steps after it left are not its inputs, nor forgeries"


def test_its_follower_reads_the_vehicle_ahead_of_the_one_that_left_from_the_step_it_left_at() -> None:
    vehicle, rejected = stepper(3, manoeuvres="leave:at=1,vehicle=2", **PLATOON)
    assert vehicle.neighbours == (2, 1), "its predecessor, then the one it reads after the change"
    vehicle.start()
    vehicle.on_disturbance(disturbance(3, 0, 19))
    out = [step for k in range(11) for step in steps(vehicle.on_neighbour(0, state(2, k, position=-5.0 * k)))]
    assert out == list(range(1, 11)) and vehicle.missing() == [Input(STATE, 1)]
    out = [step for k in range(20) for step in steps(vehicle.on_neighbour(1, state(1, k)))]
    assert out == list(range(11, 21)) and vehicle.finished and rejected == []
    assert vehicle.settings.stages[1].gains.spacing == 5.0 and vehicle.settings.stages[1].place == 2


def test_a_vehicle_that_joins_enters_behind_the_last_once_it_has_that_vehicle_s_state_at_its_step() -> None:
    vehicle, rejected = stepper(4, manoeuvres="join:at=1,gap=8", **PLATOON)
    assert vehicle.step == 10 and vehicle.neighbours == (3,) and vehicle.start() == []
    assert vehicle.missing() == [Input(STATE, 3), Input(DISTURBANCE, 4)]
    assert vehicle.on_neighbour(0, STATES.encode(0, 3, 9, (-10.0, 1.0, 0.2, 0.5, 0.0, 0.0))) == [], "before its step: not its input"
    out = vehicle.on_neighbour(0, STATES.encode(0, 3, 10, (-10.0, 1.0, 0.2, 0.5, 0.0, 0.0)))
    assert STATES.decode_motion(out[0][1]) == (4, 10, -18.0, 1.0, 0.2, 0.5), "8 m behind, at its speed, publishing its force"
    assert vehicle.settings.gains.m == 1.0, "modelled on vehicle 3"
    out = vehicle.on_disturbance(disturbance(4, 0, 19))
    assert steps(out) == [11] and rejected == []


def test_a_platoon_that_changes_is_refused_in_realtime_and_its_parameters_are_named() -> None:
    for values, name in (
        ({"mode": "realtime", "manoeuvres": "join:at=1,gap=8", **PLATOON}, "manoeuvres"),
        ({"manoeuvres": "join:at=1,gap=8", **PLATOON, "platoon_m": [1.0, 0.0, 1.0]}, "platoon_m"),
        ({"manoeuvres": "join:at=1,gap=8", **PLATOON, "platoon_r": [1.0]}, "platoon_r"),
        ({"manoeuvres": "leave:at=1,vehicle=7", **PLATOON}, "manoeuvre"),
    ):
        with pytest.raises(ParameterError) as error:
            settings(2, **values)
        assert error.value.name == name, values
    with pytest.raises(ParameterError) as error:
        settings(5, manoeuvres="join:at=1,gap=8", **PLATOON)
    assert error.value.name == "index" and "1..4" in str(error.value)


# ---------------------------------------------------------------------------------------------------- realtime


def realtime(clock: Clock, **values: Any) -> tuple[VehicleStepper, list[str]]:
    vehicle, rejected = stepper(3, clock, mode="realtime", **values)
    vehicle.start()
    return vehicle, rejected


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_forger_holding_the_run_id_and_the_layout_but_not_the_key_moves_nothing(mode: str) -> None:
    """The attack of the issue: on each genuine state, a "next step" 100 m ahead, in the run's exact layout."""
    forged_states = StateCodec(RUN, RunKey.generate())
    vehicle, rejected = stepper(3, Clock(), mode=mode)
    vehicle.start()
    forgeries = 0
    for k in range(3):
        vehicle.on_neighbour(0, state(2, k, position=float(k)))
        vehicle.on_neighbour(0, forged_states.encode(0, 2, k + 1, (k + 100.0, 0.0, 0.0, 0.0, 0.0, 0.0)))
        vehicle.on_disturbance(DisturbanceCodec(RUN, RunKey.generate()).encode(0, 3, k, 19, 1e6))
        forgeries += 2
    assert len(rejected) == forgeries and all("without the run key's tag" in why for why in rejected)
    if mode == "realtime":
        assert [s.position for s in vehicle.inputs[0].values()] == [0.0, 1.0, 2.0] and vehicle.latest_force == 0.0
    else:
        assert vehicle.rows == {} or all(row[0] is None or row[0].position < 3 for row in vehicle.rows.values())


def test_realtime_refuses_a_replayed_genuine_state_and_disturbance() -> None:
    vehicle, rejected = realtime(Clock())
    old_state, old_force = state(2, 1, position=1.0), disturbance(3, 1, 1, 5.0)
    vehicle.on_neighbour(0, old_state)
    vehicle.on_neighbour(0, state(2, 2, position=2.0))
    vehicle.on_disturbance(old_force)
    vehicle.on_disturbance(disturbance(3, 2, 2, 0.5))
    assert rejected == []
    vehicle.on_neighbour(0, old_state)
    vehicle.on_disturbance(old_force)
    assert rejected == ["step 1 from vehicle 2 after step 2 (a replay)", "a disturbance from step 1 after one from step 2 (a replay)"]
    assert vehicle.latest_force == 0.5 and vehicle.inputs[0][1].position == 1.0, "what was taken before stays"


def test_realtime_refuses_a_state_further_ahead_than_the_periods_since_the_neighbour_s_first() -> None:
    """A neighbour steps once a period: beyond the wall clock's count since its first state, a history's worth of
    states and 5 s of periods (the backlog) is a forgery or a broken node, and taking it would make every genuine
    state after it look like a replay."""
    clock = Clock()
    vehicle, rejected = realtime(clock)  # dt = 0.1 s: a history of 50 states and a backlog of 50 periods
    vehicle.on_neighbour(0, state(2, 3))
    vehicle.on_neighbour(0, state(2, 103))  # the newest of a history delivered at once
    clock.now = 2.0  # 20 periods on
    vehicle.on_neighbour(0, state(2, 124))
    vehicle.on_neighbour(0, state(2, 1123))
    vehicle.on_neighbour(0, state(2, 110))
    assert rejected == [
        "step 124 from vehicle 2 2.0 s after its step 3: at most step 123 (too far ahead)",
        "step 1123 from vehicle 2 2.0 s after its step 3: at most step 123 (too far ahead)",
    ]
    assert list(vehicle.inputs[0]) == [3, 103, 110] and vehicle.latest_steps[0] == 110, "the genuine state after them is taken"


def test_realtime_holds_until_a_neighbour_state_has_arrived_then_uses_the_latest() -> None:
    clock = Clock()
    vehicle, _ = realtime(clock)
    assert vehicle.on_period() == [] and vehicle.accounting.held == 0, "step 0 waits: not a held period"
    vehicle.on_neighbour(0, state(2, 0, position=1.0))
    vehicle.on_neighbour(0, state(2, 1, position=2.0))
    clock.now = 0.1
    out = vehicle.on_period()
    assert steps(out) == [1]
    assert vehicle.held[2] == 2.0, "the spacing error of the newest state (x = 2)"
    assert list(vehicle.inputs[0]) == [1], "older states are dropped"
    # realtime states carry the wall clock: after the 4-byte CDR header, the stamp's sec and nanosec
    assert out[0][1][4:8] == bytes(4) and int.from_bytes(out[0][1][8:12], "little") == 42


def test_a_missed_period_is_integrated_with_the_force_held_and_counted() -> None:
    clock = Clock()
    vehicle, _ = realtime(clock)
    vehicle.on_neighbour(0, state(2, 0, position=3.0, velocity=1.0))
    ((_, first),) = vehicle.on_period()  # step 1, with a force from the neighbour's state
    clock.now = 0.3  # three periods: two of them missed
    out = vehicle.on_period()
    assert steps(out) == [2, 3, 4]
    assert vehicle.accounting.periods == 3 and vehicle.accounting.missed == 2
    velocities = [STATES.decode(data)[3] for data in (first, out[0][1], out[1][1])]
    assert velocities[2] - velocities[1] == pytest.approx(velocities[1] - velocities[0]), "steps 2 and 3 hold step 1's force"
    assert velocities[1] > velocities[0] > 0
    assert vehicle.accounting.max_interval == pytest.approx(0.3)


def test_the_emulated_link_delays_live_states_and_its_loss_spares_step_0() -> None:
    clock = Clock()
    vehicle, _ = realtime(clock, delay_ms=250.0, loss=0.999999, seed=1)
    vehicle.on_neighbour(0, state(2, 0))
    assert list(vehicle.inputs[0]) == [0], "step 0 is never lost"
    for k in range(1, 50):
        vehicle.on_neighbour(0, state(2, k))
    assert list(vehicle.inputs[0]) == [0], "at a loss of ~1 every live state is lost"
    vehicle, _ = realtime(clock, delay_ms=250.0)
    vehicle.on_neighbour(0, state(2, 0))
    clock.now = 0.2
    assert vehicle.on_period() == [], "not arrived yet: 0.2 s < 0.25 s"
    clock.now = 0.3
    assert steps(vehicle.on_period()) == [1]


def test_the_age_of_live_states_is_measured_with_the_link_delay() -> None:
    clock = Clock()
    vehicle, _ = realtime(clock, delay_ms=100.0)
    vehicle.on_neighbour(0, state(2, 0))
    clock.now = 0.1
    vehicle.on_period()
    vehicle.on_neighbour(0, state(2, 1))  # sent at 0.1, arrives at 0.2
    clock.now = 0.25
    vehicle.on_period()
    assert vehicle.accounting.max_age == pytest.approx(0.15)
    assert vehicle.accounting.values()["max_neighbour_age_ms"] == 150.0


def test_the_emulated_link_loses_the_samples_its_model_loses_by_step() -> None:
    """In realtime a link model (``--link``) drops a live state whose step its seeded pattern loses, skipping steps
    the vehicle never saw; step 0 is never lost."""
    rule = "ge:p=0.3,r=0.3,loss_good=0.1,loss_bad=0.9,from=2"
    clock = Clock()
    vehicle, _ = realtime(clock, link=rule, seed=4)
    arriving = [0, *range(1, 200, 3)]  # every third step reaches it, as its periods pass (dt = 0.1 s)
    for k in arriving:
        clock.now = k * 0.1
        vehicle.on_neighbour(0, state(2, k))
    pattern = LossPattern(LinkPlan.parse(rule).rules[0].model, 4, 2, 3)
    kept = [k for k in arriving if k == 0 or not pattern.lost(k)]
    assert list(vehicle.inputs[0]) == kept and 0 < len(kept) < len(arriving)
    assert [k for k in arriving if k not in kept], "the pattern loses some"
