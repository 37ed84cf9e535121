#!/usr/bin/env python3
"""Call and list services like ros2cli's ros2 service (e.g. the replay's rosbag2_player services).

python scripts/service.py call /rosbag2_player/pause rosbag2_interfaces/srv/Pause
python scripts/service.py call /rosbag2_player/burst rosbag2_interfaces/srv/Burst "{num_messages: 100}"
python scripts/service.py list -t
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _venv import ensure_venv, exit_with

ensure_venv()

from platoon_nodes.environment import exit_unless_rmw_loads  # noqa: E402

exit_unless_rmw_loads("service.py")  # before rclpy loads: rcl ends the process at its import

from platoon_nodes.service import main  # noqa: E402

if __name__ == "__main__":
    exit_with(main)
