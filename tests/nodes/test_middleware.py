"""The platoon's Fast DDS profiles: Fast DDS accepts them, and every node spawn_platoon.py starts runs with them."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

from platoon_nodes.middleware import NAMESPACE, PROFILES_VARIABLE, environment, for_server, profiles_file, with_lease
from tests.helpers import children_of, cmdline, default_receive_buffer, live_platoon

NODE_WITH_READER_AND_WRITER = """
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("profiles_check")
node.create_publisher(String, "profiles_check", 10)
node.create_subscription(String, "profiles_check", lambda msg: None, 10)
node.destroy_node()
rclpy.shutdown()
"""


def fast_dds_complaints(profiles: Path) -> str:
    env = {**os.environ, PROFILES_VARIABLE: str(profiles)}
    result = subprocess.run([sys.executable, "-c", NODE_WITH_READER_AND_WRITER], env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return "\n".join(line for line in (result.stdout + result.stderr).splitlines() if "XMLPARSER" in line)


def test_fast_dds_parses_the_profiles_without_a_complaint(tmp_path: Path) -> None:
    assert fast_dds_complaints(profiles_file()) == ""
    broken = tmp_path / "broken.xml"
    broken.write_text(profiles_file().read_text().replace("<sec>0</sec>", "<sec>zero</sec>", 1))
    assert "XMLPARSER" in fast_dds_complaints(broken), "a profile Fast DDS cannot parse is reported (the check can fail)"


def test_a_profiles_file_the_user_set_is_kept() -> None:
    assert environment({})[PROFILES_VARIABLE] == str(profiles_file())
    assert environment({PROFILES_VARIABLE: "/etc/mine.xml"})[PROFILES_VARIABLE] == "/etc/mine.xml"


def test_the_profiles_with_another_lease_differ_in_the_lease_only_and_fast_dds_parses_them(tmp_path: Path) -> None:
    longer = with_lease(30, tmp_path / "profiles.xml")
    assert fast_dds_complaints(longer) == ""
    original, changed = ET.parse(profiles_file()).getroot(), ET.parse(longer).getroot()
    leases = [element.text for element in changed.iterfind(f".//{{{NAMESPACE}}}leaseDuration/{{{NAMESPACE}}}sec")]
    assert leases == ["30"]
    for element in original.iterfind(f".//{{{NAMESPACE}}}leaseDuration/{{{NAMESPACE}}}sec"):
        element.text = "30"
    assert ET.tostring(original) == ET.tostring(changed)
    assert environment({}, (30, tmp_path / "other.xml"))[PROFILES_VARIABLE] == str(tmp_path / "other.xml")
    assert environment({PROFILES_VARIABLE: "/etc/mine.xml"}, (30, tmp_path / "x.xml"))[PROFILES_VARIABLE] == "/etc/mine.xml"


def test_the_servers_profiles_are_the_clients_as_a_server(tmp_path: Path) -> None:
    clients = with_lease(30, tmp_path / "clients.xml")
    server = ET.parse(for_server(clients, tmp_path / "server.xml")).getroot()
    assert [element.text for element in server.iterfind(f".//{{{NAMESPACE}}}discoveryProtocol")] == ["SERVER"]
    for config in server.iterfind(f".//{{{NAMESPACE}}}discovery_config"):
        for protocol in config.findall(f"{{{NAMESPACE}}}discoveryProtocol"):
            config.remove(protocol)
    assert ET.tostring(server) == ET.tostring(ET.parse(clients).getroot())


def test_the_profiles_ask_for_socket_buffers_above_the_systems_default() -> None:
    root = ET.parse(profiles_file()).getroot()
    sizes = [
        int(e.text or 0) for tag in ("sendSocketBufferSize", "listenSocketBufferSize") for e in root.iterfind(f".//{{{NAMESPACE}}}{tag}")
    ]
    assert len(sizes) == 2
    assert min(sizes) > default_receive_buffer()


def test_every_node_process_of_a_run_has_the_profiles(tmp_path: Path) -> None:
    with live_platoon(tmp_path, "--N", "4", "--processes", "2", "--duration", "600") as spawn:
        deadline = time.monotonic() + 60
        nodes: list[int] = []
        while time.monotonic() < deadline and len(nodes) < 3:  # the supervisor and two vehicle processes
            nodes = [pid for pid in children_of(spawn.pid) if "platoon_nodes." in cmdline(pid)]
            time.sleep(0.2)
        assert len(nodes) == 3, [cmdline(pid) for pid in nodes]
        for pid in nodes:
            variables = dict(item.split(b"=", 1) for item in Path(f"/proc/{pid}/environ").read_bytes().split(b"\0") if b"=" in item)
            assert variables.get(PROFILES_VARIABLE.encode()) == str(profiles_file()).encode(), cmdline(pid)
