"""The live Foxglove view: a WebSocket client sees the platoon's channels and decodes its messages; the layout fits the bags."""

from __future__ import annotations

import asyncio
import json
import re
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import websockets

from platoon_core.bag.foxglove_layout import FILE_NAME, layout
from platoon_core.bag.writer import typestore
from platoon_core.run.bagread import read_run
from tests.helpers import ROOT, live_platoon, run_script


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


async def first_poses(port: int) -> tuple[dict[str, Any], list[str], bytes, list[int]]:
    """Connect as Foxglove does, read the server's capabilities and channels, subscribe to the poses.

    Returns the channels, the capabilities, one poses message, and the times the server broadcast meanwhile.
    """
    deadline = time.monotonic() + 60
    while True:
        try:
            connection = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"])  # type: ignore[list-item]
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.5)
    async with connection as ws:
        channels: dict[str, Any] = {}
        capabilities: list[str] = []
        times: list[int] = []
        deadline = time.monotonic() + 60  # time frames keep coming: without a deadline, a lost advertisement hangs here
        while "/platoon/poses" not in channels:
            assert time.monotonic() < deadline, f"no advertisement of /platoon/poses in 60 s, only of {sorted(channels)}"
            frame = await asyncio.wait_for(ws.recv(), 30)
            if isinstance(frame, bytes):
                continue
            message = json.loads(frame)
            if message["op"] == "serverInfo":
                capabilities = message["capabilities"]
            if message["op"] == "advertise":
                channels.update({c["topic"]: c for c in message["channels"]})
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channels["/platoon/poses"]["id"]}]}))
        deadline = time.monotonic() + 60
        while True:
            assert time.monotonic() < deadline, f"no poses in 60 s after subscribing ({len(times)} time frames)"
            frame = await asyncio.wait_for(ws.recv(), 30)
            if isinstance(frame, bytes) and frame[0] == 2:  # time: opcode, timestamp [ns]
                times.append(struct.unpack_from("<Q", frame, 1)[0])
            if isinstance(frame, bytes) and frame[0] == 1:  # message data: opcode, subscription id, log time, payload
                (subscription,) = struct.unpack_from("<I", frame, 1)
                assert subscription == 7
                if "time" not in capabilities or times:
                    return channels, capabilities, frame[13:], times


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
def test_a_foxglove_client_sees_the_live_platoon_on_its_clock(tmp_path: Path, mode: str) -> None:
    """Lockstep runs on the simulation clock: the server has the Time capability and broadcasts /clock."""
    port = free_port()
    flags = ["--N", "3", "--hp", "0.5", "--spacing", "5", "--mode", mode, "--duration", "100000", "--foxglove", str(port)]
    with live_platoon(tmp_path, *flags):
        channels, capabilities, payload, times = asyncio.run(first_poses(port))
    for topic in ("/platoon/leader/state", *(f"/platoon/vehicle_{i}/state" for i in (1, 2, 3))):
        assert channels[topic]["encoding"] == "cdr" and channels[topic]["schemaEncoding"] == "ros2msg"
        assert channels[topic]["schemaName"] == "platoon_msgs/msg/VehicleState"
    poses: Any = typestore().deserialize_cdr(payload, "geometry_msgs/msg/PoseArray")
    assert poses.header.frame_id == "platoon" and len(poses.poses) == 4, "the leader and three vehicles"
    xs = [p.position.x for p in poses.poses]
    assert xs == sorted(xs, reverse=True), "x along the lane (REP 103): the leader is ahead"
    stamp = poses.header.stamp.sec * 10**9 + poses.header.stamp.nanosec
    if mode == "lockstep":
        assert "time" in capabilities and times and max(times) < 10**15, "simulated time, from 0"
        assert stamp < 10**15
    else:
        assert "time" not in capabilities and stamp > 10**18, "the wall clock"


def test_every_run_directory_has_the_layout_of_its_platoon(tmp_path: Path) -> None:
    """The layout plots every vehicle of the run and only topics its bag has; foxglove/platoon.json is N = 30's."""
    assert json.loads((ROOT / "foxglove" / "platoon.json").read_text()) == layout(30)
    for N in (1, 7):
        assert run_script("simulate.py", "--N", str(N), "--duration", "1", "--out", str(tmp_path), "--name", f"r{N}").returncode == 0
        panels = json.loads((tmp_path / f"r{N}" / FILE_NAME).read_text())["configById"]
        assert {kind.split("!")[0] for kind in panels} >= {"3D", "Plot", "DiagnosticSummary"}
        referenced = set(re.findall(r'"(/[a-z_0-9/]+?)(?:\.[a-z_]+)?"', json.dumps(panels)))
        assert {f"/platoon/vehicle_{i}/state" for i in range(1, N + 1)} <= referenced
        assert referenced <= set(read_run(tmp_path / f"r{N}").types), referenced - set(read_run(tmp_path / f"r{N}").types)


def test_a_replay_serves_the_bag_on_its_own_clock(tmp_path: Path) -> None:
    """replay_bag.py --foxglove: the Time capability, the bag's times (simulated, from 0) as the server's time."""
    assert run_script("simulate.py", "--N", "3", "--duration", "5", "--out", str(tmp_path), "--name", "r").returncode == 0
    port = free_port()
    replay = subprocess.Popen(
        [sys.executable, str(ROOT / "scripts" / "replay_bag.py"), str(tmp_path / "r"), "-l", "--foxglove", str(port), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _, capabilities, payload, times = asyncio.run(first_poses(port))
    finally:
        replay.terminate()
        _, err = replay.communicate(timeout=30)
    assert "Traceback" not in err, err
    poses: Any = typestore().deserialize_cdr(payload, "geometry_msgs/msg/PoseArray")
    stamp = poses.header.stamp.sec * 10**9 + poses.header.stamp.nanosec
    assert "time" in capabilities and times and all(0 <= t <= 5 * 10**9 for t in times)
    assert 0 <= stamp <= 5 * 10**9
