"""One platoon over four "hosts": four network namespaces on one bridge, DDS over UDP only.

The supervisor and the vehicles are spread over four namespaces, each with its own network stack and a veth link
to a bridge in a fifth (the switch), so everything they exchange crosses the links (shared memory is switched off
with FASTDDS_BUILTIN_TRANSPORTS=UDPv4). Discovery uses ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, as on real machines.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from platoon_core.run.bagread import read_run
from tests.helpers import HETEROGENEOUS, SCRIPTS, key_file, relative_error, run_script


def ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=False)


#: Each host's part of the platoon: vehicles 1-2, 3, 4, and the supervisor with vehicle 5.
PARTS = (
    ["--vehicles", "1-2", "--no-supervisor"],
    ["--vehicles", "3", "--no-supervisor"],
    ["--vehicles", "4", "--no-supervisor"],
    ["--vehicles", "5"],
)


@pytest.fixture
def hosts() -> Iterator[tuple[str, ...]]:
    """Four namespaces on a bridge in a fifth, 10.231.0.1-4/24."""
    suffix = str(os.getpid() % 100000)
    switch, names = f"platoon_s{suffix}", tuple(f"platoon_{n}{suffix}" for n in range(len(PARTS)))
    created = ip("netns", "add", switch)
    if created.returncode != 0 and ("Operation not permitted" in created.stderr or "Permission denied" in created.stderr):
        pytest.skip(f"this machine forbids network namespaces: {created.stderr.strip()}")
    assert created.returncode == 0, created.stderr
    try:
        steps = [("-n", switch, "link", "add", "br0", "type", "bridge"), ("-n", switch, "link", "set", "br0", "up")]
        for n, host in enumerate(names):
            inner, outer = f"h{n}{suffix}", f"s{n}{suffix}"
            steps += [
                ("netns", "add", host),
                ("link", "add", inner, "type", "veth", "peer", "name", outer),
                ("link", "set", inner, "netns", host),
                ("link", "set", outer, "netns", switch),
                ("-n", switch, "link", "set", outer, "master", "br0"),
                ("-n", switch, "link", "set", outer, "up"),
                ("-n", host, "addr", "add", f"10.231.0.{n + 1}/24", "dev", inner),
                ("-n", host, "link", "set", "lo", "up"),
                ("-n", host, "link", "set", inner, "up"),
            ]
        for step in steps:
            result = ip(*step)
            assert result.returncode == 0, f"ip {' '.join(step)}: {result.stderr}"
        yield names
    finally:
        for host in (*names, switch):
            ip("netns", "del", host)  # deleting a namespace also deletes its ends of the veth pairs, and the bridge


def test_a_platoon_over_four_hosts_equals_the_single_host_run(hosts: tuple[str, ...], tmp_path: Path) -> None:
    """Every vehicle reads the leader (``bdl``) over links that lose samples in bursts, falling back to the paper's
    law while its samples are stale: every state crosses the bridge, and the run is the reference's."""
    lossy = ["--law", "linear", "--topology", "bdl", "--link", "ge:p=0.1,r=0.3", "--fallback", "bidirectional", "--fallback-after", "0.1"]
    common = [
        *HETEROGENEOUS,
        *lossy,
        "--disturbance",
        "pulse:vehicle=4,force=1,start=0.2,width=0.3",
        "--duration",
        "2",
        "--run-id",
        "four-hosts",
    ]
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    spawn = [sys.executable, str(SCRIPTS / "spawn_platoon.py"), *common, "--run-key", key_file(tmp_path)]
    others = [
        subprocess.Popen(["ip", "netns", "exec", host, *spawn, *part], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for host, part in zip(hosts[:-1], PARTS[:-1], strict=True)
    ]
    outputs = []
    try:
        last = subprocess.run(
            ["ip", "netns", "exec", hosts[-1], *spawn, *PARTS[-1], "--out", str(tmp_path), "--name", "split", "--quiet"],
            env=env,
            capture_output=True,
            text=True,
            timeout=240,
        )
        outputs = [process.communicate(timeout=60) for process in others]
    finally:
        for process in others:
            if process.poll() is None:
                process.kill()
                process.wait()
    assert last.returncode == 0, last.stdout + last.stderr
    for process, (out, err) in zip(others, outputs, strict=True):
        assert process.returncode == 0, out + err
    reference = run_script("simulate.py", *common[:-2], "--out", str(tmp_path), "--name", "ref")
    assert reference.returncode == 0, reference.stderr
    split, ref = read_run(tmp_path / "split"), read_run(tmp_path / "ref")
    assert (split.counts == 1).all()
    assert (split.states["law_in_use"][1:, 1:] == 1).any(), "some vehicle falls back"
    for field in split.states:
        assert relative_error(split.states[field], ref.states[field]) <= 1e-9, field
