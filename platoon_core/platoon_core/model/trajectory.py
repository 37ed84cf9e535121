"""A run's states and inputs step by step, as the simulators produce them and a bag reads back."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from platoon_core.model.params import FloatArray, PlatoonParams

if TYPE_CHECKING:
    from platoon_core.model.manoeuvres import Roster


@dataclass
class Trajectory:
    """States at steps 0..K and the inputs held over each interval [t_k, t_k+1).

    ``force[k]``, ``disturbance[k]`` and ``spacing_error[k]`` are what was used to
    go from step k to k+1 (K rows); states have K+1 rows.
    """

    params: PlatoonParams
    dt: float
    time: FloatArray  # (K+1,)
    leader: FloatArray  # (K+1, 3): x0, v0, a0
    position: FloatArray  # (K+1, N)
    velocity: FloatArray  # (K+1, N)
    force: FloatArray  # (K, N)
    disturbance: FloatArray  # (K, N)
    spacing_error: FloatArray  # (K, N), Delta at t_k
    diverged_at: tuple[int, int] | None = None  # (step, vehicle) where a state became non-finite or huge
    #: (K+1, N) where the vehicle model has the acceleration as a state (an actuator lag); else None, and the
    #: acceleration over [t_k, t_k+1) is (force + disturbance) / m.
    acceleration: FloatArray | None = None
    collided_at: tuple[int, int] | None = None  # (step, vehicle) where a gap reached 0 in a run that stops there
    #: (K, N): the age [s] of the oldest sample each vehicle's law used over a link for the interval, and whether it
    #: drove by its fallback law then (:mod:`platoon_core.model.fallback`); None where a run does not say.
    link_age: FloatArray | None = None
    fallback: npt.NDArray[np.bool_] | None = None
    #: A run whose platoon changes: a column per vehicle of the roster, NaN where one is not in the platoon, and
    #: who is ahead of whom at each step (:mod:`platoon_core.model.manoeuvres`); None: vehicles 1..N throughout.
    roster: Roster | None = None
    #: The controller state of the run's law after its last step, each vehicle's (a law with one: Ploeg's), from
    #: which a run would go on; None for a law without one.
    controller_state: FloatArray | None = None

    @property
    def num_steps(self) -> int:
        return len(self.time) - 1

    def present(self) -> npt.NDArray[np.bool_]:
        """(K+1, N): whether each vehicle is in the platoon at each recorded step."""
        if self.roster is None:
            return np.ones(self.position.shape, dtype=bool)
        return self.roster.recorded()[: len(self.time)]

    def complete_prefix(self) -> Trajectory:
        """The trajectory up to its last step at which every state of the platoon is finite (a run stopped early)."""
        outside = ~self.present()
        finite = np.asarray((np.isfinite(self.position) | outside).all(axis=1) & (np.isfinite(self.velocity) | outside).all(axis=1))
        bad = np.flatnonzero(~finite)
        end = finite.size if bad.size == 0 else int(bad[0])
        if end == finite.size:
            return self
        steps = max(end - 1, 0)
        return Trajectory(
            params=self.params,
            dt=self.dt,
            time=self.time[:end],
            leader=self.leader[:end],
            position=self.position[:end],
            velocity=self.velocity[:end],
            force=self.force[:steps],
            disturbance=self.disturbance[:steps],
            spacing_error=self.spacing_error[:steps],
            diverged_at=self.diverged_at,
            link_age=None if self.link_age is None else self.link_age[:steps],
            fallback=None if self.fallback is None else self.fallback[:steps],
            roster=self.roster,
        )

    def ahead(self) -> tuple[FloatArray, FloatArray]:
        """The position and speed of the vehicle ahead of each (the leader for the first) at every recorded step;
        NaN where a vehicle is not in the platoon."""
        if self.roster is None:
            return np.hstack((self.leader[:, :1], self.position[:, :-1])), np.hstack((self.leader[:, 1:2], self.velocity[:, :-1]))
        x, v = np.full_like(self.position, np.nan), np.full_like(self.velocity, np.nan)
        for rows, order in self.roster.state_rows(len(self.time)):
            x[rows, order] = np.hstack((self.leader[rows, :1], self.position[rows][:, order[:-1]]))
            v[rows, order] = np.hstack((self.leader[rows, 1:2], self.velocity[rows][:, order[:-1]]))
        return x, v

    def spacing_errors_at_states(self) -> FloatArray:
        """Delta_i(t_k) for every recorded step k (K+1 rows)."""
        return self.ahead()[0] - self.position - self.params.spacing

    def velocity_errors(self) -> FloatArray:
        return self.velocity - self.leader[:, 1:2]

    def position_errors(self) -> FloatArray:
        """x_i(t_k) - (x0(t_k) - delta_1 - ... - delta_i): how far each vehicle is from where the leader puts it."""
        if self.roster is None:
            return self.position - (self.leader[:, :1] - np.cumsum(self.params.spacing))
        errors = np.full_like(self.position, np.nan)
        for rows, order in self.roster.state_rows(len(self.time)):
            errors[rows, order] = self.position[rows][:, order] - (self.leader[rows, :1] - np.cumsum(self.params.spacing[order]))
        return errors
