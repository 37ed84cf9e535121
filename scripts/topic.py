#!/usr/bin/env python3
"""Inspect the live graph like ros2cli: list, type, find, echo, pub, hz, bw, delay, info, nodes.

python scripts/topic.py list -t                  (-c: how many, -v: publishers and subscribers)
python scripts/topic.py type /platoon/config
python scripts/topic.py find platoon_msgs/msg/VehicleState
python scripts/topic.py echo /platoon/vehicle_1/state --field position
python scripts/topic.py hz /platoon/vehicle_1/state
python scripts/topic.py pub /chatter std_msgs/msg/String '{data: hello}' -r 10
python scripts/topic.py bw /platoon/vehicle_1/state
python scripts/topic.py delay /platoon/vehicle_1/state
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _venv import ensure_venv, exit_with

ensure_venv()

from platoon_nodes.environment import exit_unless_rmw_loads  # noqa: E402

exit_unless_rmw_loads("topic.py")  # before rclpy loads: rcl ends the process at its import

from platoon_nodes.graph import main  # noqa: E402

if __name__ == "__main__":
    exit_with(main)
