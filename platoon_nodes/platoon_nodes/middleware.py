"""The middleware settings platoon processes run with (Fast DDS profiles), in one place."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from importlib.resources import files
from pathlib import Path

#: Fast DDS reads its default profiles from the XML file this variable names.
PROFILES_VARIABLE = "FASTDDS_DEFAULT_PROFILES_FILE"
#: The XML namespace of Fast DDS profiles (written as the default namespace, as in the packaged file).
NAMESPACE = "http://www.eprosima.com"
ET.register_namespace("", NAMESPACE)


def profiles_file() -> Path:
    """The platoon's Fast DDS profiles (reliable-repair timing; see the file's comment)."""
    return Path(str(files("platoon_nodes") / "fastdds_profiles.xml"))


def environment(base: Mapping[str, str], lease: tuple[int, Path] | None = None) -> dict[str, str]:
    """``base`` plus the platoon's profiles file, unless ``base`` already names one (the user's choice wins).

    ``lease`` = (seconds, file): the same profiles with that participant lease, written to ``file``.
    """
    env = dict(base)
    if PROFILES_VARIABLE not in env:
        env[PROFILES_VARIABLE] = str(profiles_file() if lease is None else with_lease(*lease))
    return env


def added(base: Mapping[str, str]) -> dict[str, str]:
    """What :func:`environment` adds to ``base``: what a launch file sets for the nodes it starts, so that a
    launched platoon runs with the profiles a spawned one does."""
    return {key: value for key, value in environment(base).items() if base.get(key) != value}


def with_lease(seconds: int, target: Path) -> Path:
    """The platoon's profiles with a participant lease of ``seconds``, written to ``target``.

    The packaged 6 s lease lets the supervisor name a killed vehicle before its liveness timeout. Over a
    discovery server with 100 processes on 2 cores the server let such leases run out while every process
    was still starting, and took live participants for dead (see discovery.SERVER_LEASE).
    """
    tree = ET.parse(profiles_file())
    (duration,) = tree.getroot().iterfind(f".//{{{NAMESPACE}}}leaseDuration/{{{NAMESPACE}}}sec")
    duration.text = str(seconds)
    tree.write(target, encoding="UTF-8", xml_declaration=True)
    return target


def for_server(clients: Path, target: Path) -> Path:
    """The clients' profiles (``clients``) as a discovery server's (``fast-discovery-server -x``), written to ``target``.

    The same participant settings (socket buffers, lease), as a SERVER: the tool refuses any other kind.
    """
    tree = ET.parse(clients)
    (config,) = tree.getroot().iterfind(f".//{{{NAMESPACE}}}participant//{{{NAMESPACE}}}discovery_config")
    protocol = ET.Element(f"{{{NAMESPACE}}}discoveryProtocol")
    protocol.text = "SERVER"
    config.insert(0, protocol)
    tree.write(target, encoding="UTF-8", xml_declaration=True)
    return target
