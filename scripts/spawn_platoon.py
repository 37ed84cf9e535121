#!/usr/bin/env python3
"""Start a distributed platoon: the supervisor and N vehicle nodes over K processes.

    python scripts/spawn_platoon.py --N 30 --hp 0.5

It records the run as a bag in --out/--name, shows progress, prints a summary
and exits 0 when the run completed. Ctrl-C stops every process it started and
keeps the bag.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _venv import ensure_venv, exit_with

if __name__ == "__main__":
    launched = time.monotonic()  # the start-up time counts the launcher's own imports too
    ensure_venv()
    from platoon_nodes.environment import exit_unless_rmw_loads

    exit_unless_rmw_loads("spawn_platoon.py")  # before rclpy loads: rcl ends the process at its import
    try:
        from platoon_nodes.launch import main
    except KeyboardInterrupt:  # Ctrl-C while importing: nothing was started yet
        sys.exit(130)
    exit_with(lambda: main(launched=launched))
