"""Reading platoon bags back: the run a bag recorded (its checked configuration) and its states as arrays."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from platoon_core.bag.file import BagContents, BagError, bag_file, config_fields, read_metadata, read_states
from platoon_core.bag.writer import typestore
from platoon_core.graph.contract import CONFIG_TYPE, DIAGNOSTICS_TYPE
from platoon_core.model.trajectory import Trajectory
from platoon_core.run.config import RunConfig


@dataclass
class RecordedRun:
    """A run read back from its bag."""

    directory: Path
    metadata: dict[str, Any]
    config: RunConfig
    states: dict[str, np.ndarray]  # field -> (N + 1, K + 1) array, row 0 = leader; NaN where missing
    counts: np.ndarray  # (N + 1, K + 1) number of messages per vehicle and step
    raw: dict[str, list[bytes]]  # topic -> its messages, for the types read_run keeps (KEPT_TYPES)
    types: dict[str, str]  # topic -> message type
    message_counts: dict[str, int]  # topic -> how many messages the file holds (all of them, this run's or not)
    truncated: str | None = None  # why the MCAP file could not be read to its end
    damage: str | None = None  # where reading stopped, for such a file

    @property
    def status(self) -> str:
        custom = self.metadata.get("custom_data")
        return str(custom.get("status", "unknown")) if isinstance(custom, dict) else "unknown"

    @property
    def partial(self) -> str | None:
        """Why the bag holds less than its run recorded (a damaged or cut file), with the steps it does hold; None if whole."""
        if self.truncated is None:
            return None
        whole = (self.counts > 0).all(axis=0) if self.config.roster is None else ((self.counts > 0) | ~self.expected).all(axis=0)
        steps = int(np.argmin(whole)) - 1 if not whole.all() else whole.size - 1
        held = f"steps 0..{steps} of {self.config.num_steps} are whole" if steps >= 0 else "no step is whole"
        return f"{self.damage or self.truncated}; {held}"

    @property
    def expected(self) -> np.ndarray:
        """(N + 1, K + 1): the states a whole bag holds, one each: every vehicle at every step, or, where
        manoeuvres change the platoon, each from the step it enters to the step it leaves (row 0: the leader)."""
        K, shape = self.config.num_steps, self.counts.shape
        if self.config.roster is None:
            return np.ones(shape, dtype=bool)
        return np.vstack((np.ones((1, K + 1), dtype=bool), self.config.roster.recorded().T))

    def diagnostics(self) -> dict[str, dict[str, str]]:
        """The last diagnostics each node of this run reported: node name -> key -> value."""
        latest: dict[str, dict[str, str]] = {}
        for data in self.raw_of_type(DIAGNOSTICS_TYPE):
            array: Any = typestore().deserialize_cdr(data, DIAGNOSTICS_TYPE)
            for status in array.status:
                if status.hardware_id == self.config.run_id:
                    latest[status.name] = {kv.key: kv.value for kv in status.values}
        return latest

    def raw_of_type(self, msgtype: str) -> list[bytes]:
        """Every recorded message of one type, topic by topic."""
        return [data for topic, ty in self.types.items() if ty == msgtype for data in self.raw.get(topic, [])]

    def trajectory(self) -> Trajectory:
        """The recorded run as a :class:`Trajectory` (inputs shifted back to their interval)."""
        s = self.states
        x, v = s["position"].T, s["velocity"].T
        roster = self.config.roster
        inputs = {name: s[name][1:, 1:].T for name in ("control_force", "disturbance", "spacing_error")}
        if roster is not None:  # a vehicle's first state after it entered carries the force of the one it entered beside
            inside = roster.members()[: x.shape[0] - 1]
            inputs = {name: np.where(inside, values, np.nan) for name, values in inputs.items()}
        return Trajectory(
            params=self.config.params if roster is None else roster.params(self.config.params),
            dt=self.config.dt,
            time=np.arange(x.shape[0]) * self.config.dt,
            leader=np.stack((x[:, 0], v[:, 0], s["acceleration"][0]), axis=1),
            position=x[:, 1:],
            velocity=v[:, 1:],
            force=inputs["control_force"],
            disturbance=inputs["disturbance"],
            spacing_error=inputs["spacing_error"],
            # a bag from before the link fields (NaN) does not say; a run with perfect links and no fallback need not
            link_age=None if not np.nanmax(s["link_age"][1:, 1:], initial=0.0) > 0 else np.nan_to_num(s["link_age"][1:, 1:].T),
            fallback=None if self.config.fallback is None else s["law_in_use"][1:, 1:].T == 1,
            roster=roster,
        )


def decode_config(path: Path, fields: dict[str, Any]) -> RunConfig:
    """The run a recorded PlatoonConfig's fields describe; BagError if they describe no valid run."""
    try:
        return RunConfig.from_message_fields(fields, name=path.name)
    except (ValueError, TypeError) as error:  # a ParameterError, or a field of the wrong shape
        raise BagError(f"{path}: its {CONFIG_TYPE} message describes no valid run ({error})") from error


def read_config(directory: str | Path) -> RunConfig:
    """Only the recorded configuration of a run (the first message of its bag): cheap, for resuming sweeps."""
    path = Path(directory)
    read_metadata(path)
    return decode_config(path, config_fields(path, BagContents(bag_file(path))))


def read_run(directory: str | Path) -> RecordedRun:
    """Read a platoon bag directory (metadata.yaml + MCAP): its configuration, checked, then its states."""
    path = Path(directory)
    metadata = read_metadata(path)
    config = decode_config(path, config_fields(path, BagContents(bag_file(path))))
    t = read_states(path, config.vehicles, config.num_steps, config.run_id)
    return RecordedRun(path, metadata, config, t.states, t.counts, t.raw, t.types, t.message_counts, t.truncated, t.damage)
