"""Reading platoon bags back into arrays (bulk CDR decoding, no per-message objects)."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.reader import make_reader

from platoon_core.bag import CONFIG_TYPE, STATE_TYPE, typestore
from platoon_core.cdr import STATE_FIELDS, decode
from platoon_core.run import RunConfig
from platoon_core.simulate import Trajectory


class BagError(ValueError):
    """A bag that is missing, foreign or broken; the message says what is wrong."""


@dataclass
class RecordedRun:
    """A run read back from its bag."""

    directory: Path
    metadata: dict[str, Any]
    config: RunConfig
    states: dict[str, np.ndarray]  # field -> (N + 1, K + 1) array, row 0 = leader; NaN where missing
    counts: np.ndarray  # (N + 1, K + 1) number of messages per vehicle and step
    raw: dict[str, list[bytes]]

    @property
    def status(self) -> str:
        return str(self.metadata.get("custom_data", {}).get("status", "unknown"))

    def trajectory(self) -> Trajectory:
        """The recorded run as a :class:`Trajectory` (inputs shifted back to their interval)."""
        s = self.states
        x, v = s["position"].T, s["velocity"].T
        return Trajectory(
            params=self.config.params,
            dt=self.config.dt,
            time=np.arange(x.shape[0]) * self.config.dt,
            leader=np.stack((x[:, 0], v[:, 0], s["acceleration"][0]), axis=1),
            position=x[:, 1:],
            velocity=v[:, 1:],
            force=s["control_force"][1:, 1:].T,
            disturbance=s["disturbance"][1:, 1:].T,
            spacing_error=s["spacing_error"][1:, 1:].T,
        )


def bag_file(directory: Path) -> Path:
    files = sorted(directory.glob("*.mcap"))
    if not files:
        raise BagError(f"{directory}: no .mcap file (not a platoon bag?)")
    return files[0]


def read_run(directory: str | Path) -> RecordedRun:
    """Read a platoon bag directory (metadata.yaml + MCAP)."""
    path = Path(directory)
    if not path.is_dir():
        raise BagError(f"{path}: not a directory")
    try:
        metadata = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    except (OSError, KeyError, TypeError, yaml.YAMLError) as error:
        raise BagError(f"{path}: no readable rosbag2 metadata.yaml ({error})") from error
    raw: dict[str, list[bytes]] = defaultdict(list)
    types: dict[str, str] = {}
    with open(bag_file(path), "rb") as stream:
        try:
            for schema, channel, message in make_reader(stream).iter_messages(log_time_order=False):
                raw[channel.topic].append(message.data)
                types[channel.topic] = schema.name if schema else ""
        except Exception as error:
            raise BagError(f"{path}: the MCAP file is damaged ({error})") from error
    config_topics = [t for t, ty in types.items() if ty == CONFIG_TYPE]
    if not config_topics:
        raise BagError(f"{path}: no {CONFIG_TYPE} message; not a platoon run")
    config_message: Any = typestore().deserialize_cdr(raw[config_topics[0]][0], CONFIG_TYPE)
    config = RunConfig.from_message_fields({k: getattr(config_message, k) for k in config_message.__dataclass_fields__}, name=path.name)
    N, K = config.params.N, config.num_steps
    states = {f: np.full((N + 1, K + 1), np.nan) for f in STATE_FIELDS}
    counts = np.zeros((N + 1, K + 1), dtype=np.int64)
    for topic, ty in types.items():
        if ty != STATE_TYPE or not raw[topic]:
            continue
        records = decode(raw[topic])
        index = records["index"].astype(np.int64)
        step = records["step"].astype(np.int64)
        keep = (index <= N) & (step <= K)
        np.add.at(counts, (index[keep], step[keep]), 1)
        for f in STATE_FIELDS:
            states[f][index[keep], step[keep]] = records[f][keep]
    return RecordedRun(path, metadata, config, states, counts, dict(raw))
