"""The stream contract: how far each writer of a lockstep run may get ahead of its readers, and the history that
makes that lossless.

The state and disturbance topics are reliable keep_last(depth): a sample that falls out of the writer's or the
reader's history before the reader takes it is lost for good, and a lockstep vehicle then waits for it for ever.
So every depth here is derived from a bound on the samples a writer can have published that a reader has not
taken yet, and every writer (the supervisor's blocks, the reference recorder) uses the same numbers:

* The leader publishes step k only once every vehicle has reported step k - ``window``: it leads the slowest
  vehicle by at most ``window`` steps.
* Vehicle i computes step s + 1 from the step-s states of the vehicles it reads, so it is at most one step ahead of
  its predecessor, and of the leader by at most i; a vehicle can lead the slowest one (and so the recorder, which
  has every state up to the slowest vehicle's, and any vehicle that reads it) by at most ``window + num_vehicles``
  steps. Where the law reads the follower too (the paper's), two neighbours are never more than one step apart,
  but where it reads only the predecessor, a vehicle waiting for its disturbance may hold that many of its
  predecessor's states.
* A disturbance known in advance goes out as run-length segments of a block of at most ``horizon`` steps, the
  block that starts at the first step not yet covered, when the leader reaches it: at most ``window + horizon``
  steps, and so segments, are ahead of the vehicle that reads them.

A state-dependent disturbance (the paper's worst case) goes out one step at a time, once every vehicle has
reported that step. Realtime mode has no flow control: there the depth also holds ``REALTIME_BACKLOG`` seconds of
samples, how long a reader may stall before keep_last overwrites what it has not read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

#: Lockstep flow control: the leader leads the slowest vehicle by at most this many steps (``--window``).
DEFAULT_WINDOW = 8
#: A disturbance known in advance goes out in blocks of this many steps: a constant force then costs one message
#: per vehicle per block, and a force that changes every step (noise, a sine) one message per step.
DISTURBANCE_HORIZON = 64
#: Realtime mode: seconds of samples a reader may fall behind before its history overwrites them.
REALTIME_BACKLOG = 5.0
#: /platoon/poses, for viewers, goes out at this rate of the run's clock (the simulation clock in lockstep).
POSES_RATE_HZ = 10.0
#: Extra history beyond each bound: the bounds are exact, and a margin costs a few hundred bytes a topic.
MARGIN = 16


@dataclass(frozen=True)
class StreamContract:
    """Window, disturbance horizon and history depths of one run, computed in one place for every node."""

    num_vehicles: int
    window: int = DEFAULT_WINDOW
    horizon: int = DISTURBANCE_HORIZON
    realtime_dt: float | None = None  # the control period in realtime mode; None in lockstep

    def __post_init__(self) -> None:
        if self.num_vehicles < 1 or self.window < 1 or self.horizon < 1:
            raise ValueError(f"a stream contract needs N, window and horizon >= 1, got {self}")

    @property
    def state_lead(self) -> int:
        """Steps a state may be ahead of the vehicle that reads it: ``window + num_vehicles`` (see the module)."""
        return self.window + self.num_vehicles

    @property
    def state_depth(self) -> int:
        """keep_last depth of the leader and vehicle state topics."""
        return self._with_backlog(self.num_vehicles + self.window + 2 + MARGIN)

    @property
    def disturbance_depth(self) -> int:
        """keep_last depth of the disturbance topics."""
        return self._with_backlog(self.window + self.horizon + 1 + MARGIN)

    @property
    def disturbance_lead(self) -> int:
        """Steps the first step of a disturbance segment may be ahead of the vehicle that reads it."""
        return self.window + self.horizon

    def disturbance_block(self, first: int, num_steps: int, state_dependent: bool) -> int:
        """End (exclusive) of the block of steps whose disturbances go out together, starting at ``first``."""
        return min(first + (1 if state_dependent else self.horizon), num_steps)

    def _with_backlog(self, depth: int) -> int:
        if self.realtime_dt is None:
            return depth
        return max(depth, math.ceil(REALTIME_BACKLOG / self.realtime_dt))


def pose_steps(dt: float, first: int, last: int) -> npt.NDArray[np.int64]:
    """The steps in [first, last] at which poses go out: step 0, and each first step of a new 1/POSES_RATE_HZ period."""
    steps = np.arange(max(first, 0), last + 1, dtype=np.int64)
    return steps[(steps == 0) | (_period(steps, dt) > _period(steps - 1, dt))]


def is_pose_step(step: int, dt: float) -> bool:
    """``step in pose_steps(dt, step, step)``, for one step at a time.

    Python floats, not numpy scalars: the recorder asks this for every state it receives, and numpy's scalar
    arithmetic cost 13 % of its time (py-spy, N = 30 over 2 processes). The same IEEE operations in the same
    order as :func:`_period`, so the two agree bit for bit.
    """
    scale = dt * POSES_RATE_HZ
    return step == 0 or math.floor(step * scale + 1e-9) > math.floor((step - 1) * scale + 1e-9)


def _period(steps: Any, dt: float) -> Any:
    """The 1/POSES_RATE_HZ period a step's time falls in (a step that ends on a boundary counts as the next one)."""
    return np.floor(steps * (dt * POSES_RATE_HZ) + 1e-9)
