"""Make a bag whose writer died (SIGKILL, crash) complete again, and say how the run ended.

The MCAP file of such a bag has no summary and may end in a partial chunk.
Every complete record is copied into a new, finished MCAP file (with the
topics' recorded QoS), which then replaces the damaged one; metadata.yaml is
rewritten with the true counts, the status and a message. The original is
replaced only once the copy is complete, so a failed salvage loses nothing.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

from platoon_core.bag.file import (
    STILL_RECORDING,
    BagContents,
    BagError,
    bag_file,
    being_recorded,
    offered_profiles,
    read_metadata,
    recorded_topics,
)
from platoon_core.bag.writer import BagWriter
from platoon_core.common.paths import claimed_here
from platoon_core.graph.qos import Qos


def recorded_qos(metadata: dict[str, Any]) -> dict[str, tuple[Qos, int]]:
    """Per topic, the QoS recorded in metadata.yaml and how many publishers offered it."""
    qos: dict[str, tuple[Qos, int]] = {}
    for topic in recorded_topics(metadata):
        profiles = offered_profiles(topic) or [{}]
        qos[str(topic.get("name"))] = (Qos.from_profile(profiles[0]), len(profiles))
    return qos


def salvage(directory: str | Path, status: str, message: str) -> int:
    """Rewrite a bag left open by a dead writer; returns the number of messages kept.

    A bag still being recorded is refused (BagError): its writer would go on writing into the file this replaces.
    One whose directory this process claimed is its own to salvage (the launcher, whose supervisor died), and it
    stays held meanwhile, so that nothing else removes it.
    """
    directory = Path(directory)
    metadata = read_metadata(directory)
    if not claimed_here(directory) and being_recorded(directory):
        raise BagError(f"{directory}: {STILL_RECORDING}; only a bag whose recorder has ended can be salvaged")
    original = bag_file(directory)
    qos = recorded_qos(metadata)
    work = directory / ".salvage"
    shutil.rmtree(work, ignore_errors=True)
    writer = BagWriter(work, file_name=original.name)  # named as the original: its metadata says so
    contents = BagContents(original)
    for topic, msgtype, log_time, data in contents.messages():
        writer.add_topic(topic, msgtype, *qos.get(topic, (Qos(), 1)))
        writer.write(topic, log_time, data)
    custom = {k: str(v) for k, v in (metadata.get("custom_data") or {}).items() if k != "status"}
    custom.update(message=message, salvaged=contents.truncated or "the file was complete")
    writer.custom.update(custom)
    writer.close(status, {})
    os.replace(work / writer.file_name, original)
    os.replace(work / "metadata.yaml", directory / "metadata.yaml")
    shutil.rmtree(work, ignore_errors=True)
    return writer.message_count
