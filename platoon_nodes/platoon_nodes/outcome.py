"""How a run on this host ended: the supervisor's exit and the bag's status, and a bag salvaged where the
supervisor died before closing it."""

from __future__ import annotations

import signal
from pathlib import Path
from typing import Any

import yaml

from platoon_core.bag.file import BagError
from platoon_core.bag.salvage import salvage
from platoon_core.bag.writer import load_yaml
from platoon_core.common.run_rules import RECORDING, Status


def bag_status(bag: Path) -> str | None:
    """The status the bag's metadata.yaml gives, if it is readable."""
    try:
        return str(load_yaml((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]["status"])
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return None


def run_outcome(code: int, status: str | None, interrupted: bool) -> tuple[int, bool]:
    """The exit code of a run whose supervisor exited with ``code``, and whether its bag needs salvage.

    A closed bag says how the run ended, even if the supervisor died after
    closing it (its teardown cut short); a bag still recording, or none after a
    Ctrl-C, means the supervisor died first.
    """
    if status in tuple(Status):
        return Status(status).exit_code, False
    if code < 0 or status == RECORDING or (interrupted and status is None):
        return code, True
    return code, False


def salvage_bag(bag: Path, code: int, interrupted: bool) -> dict[str, Any]:
    """The supervisor died without closing the bag: make the bag whole and say so.

    A Ctrl-C that reaches the supervisor while it is still starting (before it
    handles signals) kills it; that run was interrupted, not lost.
    """
    how = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exited with {code} without closing the bag"
    status = Status.INTERRUPTED if interrupted else Status.SUPERVISOR_LOST
    if interrupted:
        message = f"stopped by a signal while the supervisor was starting ({how})"
    else:
        message = f"the supervisor died ({how}); the bag holds everything recorded up to then"
    if not (bag / "metadata.yaml").exists():
        return {"status": status, "message": f"{message}; nothing was recorded yet"}
    try:
        kept = salvage(bag, status, message)
    except (BagError, OSError) as error:
        return {"status": status, "message": f"{message}; the bag could not be salvaged: {error}"}
    return {"status": status, "message": f"{message} ({kept} messages)"}
