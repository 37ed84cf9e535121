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

import yaml

from platoon_core.bag import BagWriter, Qos, dump_yaml
from platoon_core.bagread import BagContents, bag_file, read_metadata


def recorded_qos(metadata: dict[str, object]) -> dict[str, Qos]:
    """Per topic, the QoS recorded in metadata.yaml."""
    result = {}
    for entry in metadata.get("topics_with_message_count", []) or []:  # type: ignore[attr-defined]
        topic = entry["topic_metadata"]
        try:
            profile = (yaml.safe_load(topic.get("offered_qos_profiles", "")) or [{}])[0]
        except yaml.YAMLError:
            profile = {}
        result[topic["name"]] = Qos(
            reliability=profile.get("reliability", "reliable"),
            durability=profile.get("durability", "volatile"),
            depth=int(profile.get("depth", 10) or 10),
            history=profile.get("history", "keep_last"),
        )
    return result


def salvage(directory: str | Path, status: str, message: str) -> int:
    """Rewrite a bag left open by a dead writer; returns the number of messages kept."""
    directory = Path(directory)
    metadata = read_metadata(directory)
    original = bag_file(directory)
    qos = recorded_qos(metadata)
    work = directory / ".salvage"
    shutil.rmtree(work, ignore_errors=True)
    writer = BagWriter(work)
    contents = BagContents(original)
    for topic, msgtype, log_time, data in contents.messages():
        writer.add_topic(topic, msgtype, qos.get(topic, Qos()))
        writer.write(topic, log_time, data)
    custom = {k: str(v) for k, v in (metadata.get("custom_data") or {}).items() if k != "status"}
    custom.update(message=message, salvaged=contents.truncated or "the file was complete")
    writer.custom.update(custom)
    writer.close(status, {})
    os.replace(work / writer.file_name, original)
    # the new metadata names the file as the original did
    info = writer.metadata()
    info["rosbag2_bagfile_information"]["relative_file_paths"] = [original.name]
    info["rosbag2_bagfile_information"]["files"][0]["path"] = original.name
    partial = directory / "metadata.yaml.part"
    partial.write_text(dump_yaml(info))
    os.replace(partial, directory / "metadata.yaml")
    shutil.rmtree(work, ignore_errors=True)
    return writer.message_count
