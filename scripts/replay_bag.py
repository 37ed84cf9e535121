#!/usr/bin/env python3
"""Replay a recorded run onto the ROS 2 graph, like `ros2 bag play`.

python scripts/replay_bag.py runs/RUN [-r 2] [-l] [--clock [HZ]] [-e REGEX] [--topics T ...] [-m /a:=/b ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _venv import ensure_venv, exit_with

ensure_venv()

from platoon_nodes.environment import exit_unless_usable  # noqa: E402

exit_unless_usable("replay_bag.py")  # before rclpy loads (rcl ends the process at its import), and before the player starts ROS

from platoon_nodes.replay import main  # noqa: E402

if __name__ == "__main__":
    exit_with(main)
