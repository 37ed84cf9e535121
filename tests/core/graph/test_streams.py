"""The stream contract: no scenario, size or schedule makes a writer outrun the history of its readers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from platoon_core.graph.streams import DISTURBANCE_HORIZON, StreamContract, is_pose_step, pose_steps
from platoon_core.run.config import disturbance_segments
from tests.fuzzing import budget

contracts = st.builds(
    StreamContract,
    num_vehicles=st.integers(1, 120),
    window=st.integers(1, 100),
    horizon=st.integers(1, 2 * DISTURBANCE_HORIZON),
)


@budget(200)
@given(contract=contracts, steps=st.integers(1, 400), state_dependent=st.booleans(), data=st.data())
def test_disturbance_blocks_and_their_segments_fit_the_history(
    contract: StreamContract, steps: int, state_dependent: bool, data: st.DataObject
) -> None:
    N = min(contract.num_vehicles, 4)
    # forces that change at random steps, down to every step (noise): the most segments a block can have
    forces = data.draw(arrays(np.float64, (steps, N), elements=st.sampled_from([0.0, -1.5, 2.0, 1e-300])))
    first, covered = 0, {i: 0 for i in range(1, N + 1)}
    while first < steps:
        end = contract.disturbance_block(first, steps, state_dependent)
        assert first < end <= first + (1 if state_dependent else contract.horizon)
        segments = disturbance_segments(forces[first:end], first)
        for vehicle in range(1, N + 1):
            own = [s for s in segments if s[0] == vehicle]
            # the leader may be `window` steps ahead when a block goes out: window + horizon segments unread
            assert contract.window + len(own) < contract.disturbance_depth
            for _, start, last, force in own:
                assert start == covered[vehicle], "contiguous: the vehicle's sequence check accepts every segment"
                assert (forces[start : last + 1, vehicle - 1] == force).all()
                covered[vehicle] = last + 1
        first = end
    assert all(step == steps for step in covered.values())


class LockstepModel:
    """Flow control under any order of events, to measure how far writers get ahead of readers.

    Vehicle i steps from s to s + 1 once its neighbours' step-s states exist; the leader publishes step L + 1 once
    the recorder has taken every vehicle's state up to L + 1 - window; the recorder takes states in any order.
    """

    def __init__(self, contract: StreamContract) -> None:
        self.contract, self.N = contract, contract.num_vehicles
        self.leader = 0
        self.steps = np.zeros(self.N + 1, dtype=int)  # vehicle i at index i
        self.recorded = np.zeros(self.N + 1, dtype=int)  # newest state of vehicle i the recorder has taken
        self.most_unread = 0

    def leader_steps(self) -> None:
        if self.leader + 1 <= self.recorded[1:].min() + self.contract.window:
            self.leader += 1

    def vehicle_steps(self, i: int) -> None:
        predecessor = self.leader if i == 1 else self.steps[i - 1]
        if predecessor >= self.steps[i] and (i == self.N or self.steps[i + 1] >= self.steps[i]):
            self.steps[i] += 1

    def recorder_takes(self, i: int) -> None:
        self.recorded[i] = min(self.recorded[i] + 1, self.steps[i])

    def check(self) -> None:
        assert self.leader - self.steps[1] <= self.contract.state_lead, "the leader's lead over vehicle 1"
        unread = self.steps[1:] - self.recorded[1:]
        self.most_unread = max(self.most_unread, int(unread.max()))
        assert self.most_unread < self.contract.state_depth, "unread states of a vehicle at the recorder"
        assert (np.abs(np.diff(self.steps[1:])) <= 1).all(), "neighbours are never more than one step apart"


@budget(300)
@given(contract=contracts, schedule=st.lists(st.integers(0, 10_000), min_size=1, max_size=600))
def test_no_schedule_of_the_lockstep_protocol_outgrows_the_state_history(contract: StreamContract, schedule: list[int]) -> None:
    model = LockstepModel(StreamContract(min(contract.num_vehicles, 12), contract.window, contract.horizon))
    N = model.N
    for event in schedule:
        actor = event % (N + 2)
        if actor == 0:
            model.leader_steps()
        elif actor <= N:
            model.vehicle_steps(actor)
        else:
            model.recorder_takes(1 + event // (N + 2) % N)
        model.check()


@pytest.mark.parametrize(("N", "window"), [(1, 1), (5, 8), (30, 8), (100, 3)])
def test_the_staircase_reaches_window_plus_N_unread_states_and_the_history_holds_them(N: int, window: int) -> None:
    """The worst schedule: the recorder has read nothing, and each vehicle steps as soon as it can, from the back."""
    model = LockstepModel(StreamContract(N, window))
    for _ in range(window + N + 2):
        model.leader_steps()
        for i in range(N, 0, -1):
            model.vehicle_steps(i)
        model.check()
    assert model.most_unread == window + N


@pytest.mark.parametrize("dt", [0.001, 0.05, 1.0])
def test_realtime_history_holds_the_backlog(dt: float) -> None:
    lockstep = StreamContract(30)
    realtime = StreamContract(30, realtime_dt=dt)
    assert realtime.state_depth >= max(lockstep.state_depth, 5.0 / dt)
    assert realtime.disturbance_depth >= max(lockstep.disturbance_depth, 5.0 / dt)


@pytest.mark.parametrize("fields", [{"num_vehicles": 0}, {"window": 0}, {"horizon": 0}])
def test_a_contract_needs_positive_sizes(fields: dict[str, int]) -> None:
    with pytest.raises(ValueError, match="needs N, window and horizon"):
        StreamContract(**{"num_vehicles": 3, **fields})


@budget(300)
@given(dt=st.floats(1e-4, 10.0), first=st.integers(0, 10**9), length=st.integers(0, 300))
def test_the_recorder_s_pose_steps_are_the_reference_engine_s(dt: float, first: int, length: int) -> None:
    """The supervisor asks one step at a time (Python floats), the reference engine for all at once (numpy)."""
    last = first + length
    assert [k for k in range(first, last + 1) if is_pose_step(k, dt)] == pose_steps(dt, first, last).tolist()
