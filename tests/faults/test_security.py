"""What RELIABILITY.md says about DDS security holds: the Fast DDS in these wheels has no security plugins."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

NODE = "import rclpy\nrclpy.init()\nrclpy.create_node('secure_probe')\nprint('created')\n"


def test_sros2_security_is_refused_by_the_wheels(tmp_path: Path) -> None:
    (tmp_path / "enclaves" / "probe").mkdir(parents=True)
    env = {
        **os.environ,
        "ROS_SECURITY_ENABLE": "true",
        "ROS_SECURITY_STRATEGY": "Enforce",
        "ROS_SECURITY_KEYSTORE": str(tmp_path),
        "ROS_SECURITY_ENCLAVE_OVERRIDE": "/probe",
    }
    result = subprocess.run([sys.executable, "-c", NODE], env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode != 0 and "created" not in result.stdout
    assert "doesn't have the security libraries" in result.stderr
    plain = subprocess.run([sys.executable, "-c", NODE], capture_output=True, text=True, timeout=60)
    assert plain.returncode == 0 and "created" in plain.stdout, "the same node without security is fine"
