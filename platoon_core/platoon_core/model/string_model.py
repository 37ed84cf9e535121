"""The closed loop of a whole string for any time-invariant law, vehicle model and topology, and its margin.

A law that is time invariant (:attr:`Law.time_invariant`: its input an affine function of the states it reads,
no state of its own) has its linear model in its vehicle form: the input per unit mass is read off the form at
the zero state and at each unit state, so the theory and the runs use one law. With each vehicle's model
(:meth:`Dynamics.linear_model`) that gives the string's closed loop in deviations from its equilibrium, the
leader's motion held at its own (z' = M z, z every vehicle's model state, vehicle 1 first).

The stability margin is -max Re(lambda(M)): how fast the slowest mode of the string decays; Zheng et al. (2016)
show it decays as O(1/N^2) for bidirectional topologies without the leader, and stays bounded away from 0 where
every vehicle reads the leader.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from platoon_core.common.errors import ParameterError
from platoon_core.model.control import LocalGains, places
from platoon_core.model.dynamics import Dynamics
from platoon_core.model.laws import Law, NeighbourState, sees
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.topologies import Topology

#: What a law may read of each vehicle, in this order: the motion (x, v, a), and the control force it applied.
READ = ("position", "velocity", "acceleration", "control_force")
#: The most vehicles that read each other whose margin is computed here: their eigenvalues are dense, O((3N)^3).
MAX_MARGIN_VEHICLES = 1000
#: The longest string: a cascade (predecessor-type topologies) is one vehicle at a time.
MAX_STRING = 100_000


def feedback(law: Law, gains: LocalGains, index: int, neighbours: tuple[int, ...]) -> tuple[FloatArray, list[FloatArray]]:
    """The input per unit mass u_i / m_i as coefficients on :data:`READ` of the vehicle itself (its control force's
    is zero) and of each neighbour: the law's vehicle form probed at the zero state and at each unit state."""
    if not law.time_invariant:
        raise ParameterError("law", f"{law.kind} keeps a controller state of its own: it has no closed loop here")
    control = law.vehicle_form(gains, index, neighbours, 1.0)
    zero = [NeighbourState(0, 0.0, 0.0, 0.0, 0.0) for _ in neighbours]
    base = control(0.0, 0.0, 0.0, zero)[0]
    unit = [(1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0)]  # one a field of READ
    own: FloatArray = np.array([control(x, v, a, zero)[0] - base for x, v, a, _ in unit[:3]] + [0.0]) / gains.m
    each: list[FloatArray] = []
    for slot in range(len(neighbours)):
        row = []
        for x, v, a, force in unit:
            probed = list(zero)
            probed[slot] = NeighbourState(0, x, v, a, force)
            row.append(control(0.0, 0.0, 0.0, probed)[0] - base)
        each.append(np.array(row) / gains.m)
    return own, each


class StringLoop(NamedTuple):
    """The string's linear loop in deviations from its equilibrium, split into what the vehicles sense and what they
    receive over the link (:mod:`platoon_core.model.laws.base`), so that a delay theta can act on the latter alone:

        z' = (sensed + communicated e^(-theta s)) z + (leader_sensed + leader_communicated e^(-theta s)) [x0, v0, a0].
    """

    sensed: sp.csr_matrix
    communicated: sp.csr_matrix
    leader_sensed: FloatArray  # (N n, 3): on the leader's position, velocity and acceleration
    leader_communicated: FloatArray


def check_reads(law: Law, dynamics: Dynamics, coefficients: FloatArray, first: int) -> None:
    """Refuse a law whose input reads, of a vehicle, the fields of :data:`READ` from ``first`` on (what is not a
    state of its model): its loop has no linear model here. A ParameterError names --dynamics."""
    read = coefficients[first:]
    if np.any(read != 0):
        names = ", ".join(name for name, c in zip(READ[first:], read, strict=True) if c != 0)
        raise ParameterError("dynamics", f"--law {law.kind} reads the {names} of a vehicle, not a state of --dynamics {dynamics.spec}")


def string_loop(params: PlatoonParams, law: Law, dynamics: Dynamics, topology: Topology) -> StringLoop:
    """The loop of ``law`` on ``dynamics`` over ``topology``; a law that reads what is not a state of the model (an
    acceleration on the double integrator, a control force) has none: a ParameterError names the flag."""
    law.check_topology(topology)
    N, n = params.N, len(dynamics.states)
    parts: dict[bool, tuple[list[npt.NDArray[np.intp]], list[npt.NDArray[np.intp]], list[FloatArray]]] = {
        seen: ([], [], []) for seen in (True, False)
    }
    leader = {True: np.zeros((N * n, 3)), False: np.zeros((N * n, 3))}
    block_rows, block_columns = (index.ravel() for index in np.meshgrid(np.arange(n), np.arange(n), indexing="ij"))
    formation = places(params)

    def block(seen: bool, i: int, j: int, matrix: FloatArray) -> None:
        """Add an n x n block at vehicles (i, j), 1-based (duplicates are summed)."""
        rows, columns, values = parts[seen]
        rows.append(block_rows + (i - 1) * n)
        columns.append(block_columns + (j - 1) * n)
        values.append(np.asarray(matrix, dtype=float).ravel())

    for i in range(1, N + 1):
        neighbours = topology.neighbours(i, N)
        own, each = feedback(law, LocalGains.of_vehicle(params, i, neighbours, formation), i, neighbours)
        a, b = dynamics.of_vehicle(i).linear_model()
        block(True, i, i, a)
        for j, coefficients in [(i, own), *zip(neighbours, each, strict=True)]:
            check_reads(law, dynamics, coefficients, n if j else 3)  # the leader's acceleration is its input's, known
            # the gap and speed of a vehicle next to it are sensed; its acceleration and any other vehicle's state received
            seen = j == i or sees(i, j)
            position_speed, rest = coefficients[:3].copy(), coefficients[:3].copy()
            position_speed[2:] = 0.0
            rest[:2] = 0.0
            for kind, part in ((seen, position_speed), (j == i, rest)):
                if not np.any(part):
                    continue
                if j:
                    block(kind, i, j, np.outer(b, part[:n]))
                else:
                    leader[kind][(i - 1) * n : i * n] += np.outer(b, part)
    shape = (N * n, N * n)

    def matrix(seen: bool) -> sp.csr_matrix:
        rows, columns, values = parts[seen]
        if not values:
            return sp.csr_matrix(shape)
        return sp.coo_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(columns))), shape=shape).tocsr()

    return StringLoop(matrix(True), matrix(False), leader[True], leader[False])


def closed_loop(params: PlatoonParams, law: Law, dynamics: Dynamics, topology: Topology) -> sp.csr_matrix:
    """M of z' = M z (sparse): every vehicle's model state in deviation from the equilibrium, the leader's zero.

    A law that reads what is not a state of the model (an acceleration on the double integrator, a control force)
    has no such loop: a ParameterError names the flag."""
    loop = string_loop(params, law, dynamics, topology)
    return (loop.sensed + loop.communicated).tocsr()


def reading_groups(topology: Topology, num_vehicles: int) -> npt.NDArray[np.intp]:
    """Each vehicle's group (0-based, vehicle 1 first) of vehicles that read each other, directly or through others:
    the strongly connected components of who reads whom. The loop is block triangular over them."""
    N = num_vehicles
    pairs = np.array([(i - 1, j - 1) for i in range(1, N + 1) for j in topology.neighbours(i, N) if j], dtype=np.intp).reshape(-1, 2)
    reads = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(N, N))  # vehicle i reads vehicle j
    _, group = connected_components(reads, directed=True, connection="strong")
    return np.asarray(group, dtype=np.intp)


def stability_margin(params: PlatoonParams, law: Law, dynamics: Dynamics, topology: Topology) -> float:
    """-max Re(lambda) of the string's closed loop [1/s]: positive where it is stable.

    The eigenvalues are those of each group of vehicles that read each other (the strongly connected components of
    who reads whom): a predecessor-type string is a cascade, whose loop has each vehicle's eigenvalues N times
    over, and a dense eigensolver would scatter such a repeated eigenvalue by eps^(1/N) (0.4 against 0.09 s^-1 at
    N = 300 for ACC); one vehicle at a time they are exact to rounding."""
    N = params.N
    loop = closed_loop(params, law, dynamics, topology)
    group = reading_groups(topology, N)
    largest = int(np.bincount(group).max())
    if largest > MAX_MARGIN_VEHICLES:
        limit = f"at most {MAX_MARGIN_VEHICLES} vehicles that read each other (dense eigenvalues)"
        raise ParameterError("N", f"the margin is computed for groups of {limit}, got {largest}")
    n = len(dynamics.states)
    sizes = np.bincount(group)
    alone = np.flatnonzero(sizes[group] == 1)  # vehicles that read no vehicle that reads them: their own block
    worst = -np.inf
    if len(alone):  # one batched eigensolve: 10^4 vehicles of a cascade one at a time took 1.3 s of sparse slicing
        rows = (alone[:, None, None] * n + np.arange(n)[None, :, None]).repeat(n, axis=2)
        blocks = np.asarray(loop[rows.ravel(), np.swapaxes(rows, 1, 2).ravel()]).reshape(len(alone), n, n)
        worst = float(np.linalg.eigvals(blocks).real.max())
    for component in np.flatnonzero(sizes > 1):
        states = (np.flatnonzero(group == component)[:, None] * n + np.arange(n)).ravel()
        worst = max(worst, float(np.linalg.eigvals(loop[states][:, states].toarray()).real.max()))
    return -worst
