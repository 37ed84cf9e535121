"""The middleware settings platoon processes run with (Fast DDS profiles), in one place."""

from __future__ import annotations

from collections.abc import Mapping
from importlib.resources import files
from pathlib import Path

#: Fast DDS reads its default profiles from the XML file this variable names.
PROFILES_VARIABLE = "FASTDDS_DEFAULT_PROFILES_FILE"


def profiles_file() -> Path:
    """The platoon's Fast DDS profiles (reliable-repair timing; see the file's comment)."""
    return Path(str(files("platoon_nodes") / "fastdds_profiles.xml"))


def environment(base: Mapping[str, str]) -> dict[str, str]:
    """``base`` plus the platoon's profiles file, unless ``base`` already names one (the user's choice wins)."""
    env = dict(base)
    env.setdefault(PROFILES_VARIABLE, str(profiles_file()))
    return env
