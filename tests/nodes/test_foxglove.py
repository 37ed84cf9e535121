"""The live Foxglove view: a WebSocket client sees the platoon's channels and decodes its messages; the layout fits the bags."""

from __future__ import annotations

import asyncio
import json
import re
import socket
import struct
import time
from pathlib import Path
from typing import Any

import websockets
from platoon_core.bag import typestore
from platoon_core.bagread import read_run

from tests.helpers import ROOT, live_platoon, run_script


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


async def first_poses(port: int) -> tuple[dict[str, Any], bytes]:
    """Connect as Foxglove does, read the advertised channels, subscribe to the poses, return one message."""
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
        while "/platoon/poses" not in channels:
            message = json.loads(await asyncio.wait_for(ws.recv(), 30))
            if message["op"] == "advertise":
                channels.update({c["topic"]: c for c in message["channels"]})
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channels["/platoon/poses"]["id"]}]}))
        while True:
            frame = await asyncio.wait_for(ws.recv(), 30)
            if isinstance(frame, bytes) and frame[0] == 1:  # message data: opcode, subscription id, log time, payload
                (subscription,) = struct.unpack_from("<I", frame, 1)
                assert subscription == 7
                return channels, frame[13:]


def test_a_foxglove_client_sees_the_live_platoon(tmp_path: Path) -> None:
    port = free_port()
    flags = ["--N", "3", "--hp", "0.5", "--spacing", "5", "--mode", "realtime", "--duration", "100000", "--foxglove", str(port)]
    with live_platoon(tmp_path, *flags):
        channels, payload = asyncio.run(first_poses(port))
    for topic in ("/platoon/leader/state", *(f"/platoon/vehicle_{i}/state" for i in (1, 2, 3))):
        assert channels[topic]["encoding"] == "cdr" and channels[topic]["schemaEncoding"] == "ros2msg"
        assert channels[topic]["schemaName"] == "platoon_msgs/msg/VehicleState"
    poses: Any = typestore().deserialize_cdr(payload, "geometry_msgs/msg/PoseArray")
    assert poses.header.frame_id == "platoon" and len(poses.poses) == 4, "the leader and three vehicles"
    xs = [p.position.x for p in poses.poses]
    assert xs == sorted(xs, reverse=True), "x along the lane (REP 103): the leader is ahead"


def test_the_layout_shows_topics_that_a_recorded_run_has(tmp_path: Path) -> None:
    layout = json.loads((ROOT / "foxglove" / "platoon.json").read_text())
    panels = layout["configById"]
    assert {kind.split("!")[0] for kind in panels} >= {"3D", "Plot", "DiagnosticSummary"}
    referenced = set(re.findall(r'"(/[a-z_0-9/]+?)(?:\.[a-z_]+)?"', json.dumps(panels)))
    assert run_script("simulate.py", "--N", "30", "--duration", "1", "--out", str(tmp_path), "--name", "r").returncode == 0
    recorded = set(read_run(tmp_path / "r").types) | {"/platoon/poses", "/diagnostics"}  # those two come from the nodes only
    assert referenced and referenced <= recorded, referenced - recorded
