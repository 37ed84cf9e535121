"""One platoon over two "hosts": two network namespaces joined by a veth pair, DDS over UDP only.

The vehicles 1-2 run in one namespace, the supervisor and vehicles 3-5 in the
other; each namespace has its own network stack, so everything the two halves
exchange crosses the veth link (shared memory is switched off with
FASTDDS_BUILTIN_TRANSPORTS=UDPv4). Discovery uses ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET,
as on real machines.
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


@pytest.fixture
def two_hosts() -> Iterator[tuple[str, str]]:
    suffix = str(os.getpid() % 100000)
    hosts = (f"platoon_a{suffix}", f"platoon_b{suffix}")
    created = ip("netns", "add", hosts[0])
    if created.returncode != 0 and ("Operation not permitted" in created.stderr or "Permission denied" in created.stderr):
        pytest.skip(f"this machine forbids network namespaces: {created.stderr.strip()}")
    assert created.returncode == 0, created.stderr
    try:
        steps = [
            ("netns", "add", hosts[1]),
            ("link", "add", f"va{suffix}", "type", "veth", "peer", "name", f"vb{suffix}"),
            ("link", "set", f"va{suffix}", "netns", hosts[0]),
            ("link", "set", f"vb{suffix}", "netns", hosts[1]),
            ("-n", hosts[0], "addr", "add", "10.231.0.1/24", "dev", f"va{suffix}"),
            ("-n", hosts[1], "addr", "add", "10.231.0.2/24", "dev", f"vb{suffix}"),
        ]
        for host, device in zip(hosts, (f"va{suffix}", f"vb{suffix}")):
            steps += [("-n", host, "link", "set", "lo", "up"), ("-n", host, "link", "set", device, "up")]
        for step in steps:
            result = ip(*step)
            assert result.returncode == 0, f"ip {' '.join(step)}: {result.stderr}"
        yield hosts
    finally:
        for host in hosts:
            ip("netns", "del", host)  # deleting a namespace also deletes its end of the veth pair


def test_a_platoon_split_over_two_hosts_equals_the_single_host_run(two_hosts: tuple[str, str], tmp_path: Path) -> None:
    common = [*HETEROGENEOUS, "--disturbance", "pulse:vehicle=4,force=1,start=0.2,width=0.3", "--duration", "2", "--run-id", "two-hosts"]
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    spawn = [sys.executable, str(SCRIPTS / "spawn_platoon.py"), *common, "--run-key", key_file(tmp_path)]
    first = subprocess.Popen(
        ["ip", "netns", "exec", two_hosts[0], *spawn, "--vehicles", "1-2", "--no-supervisor"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        second = subprocess.run(
            ["ip", "netns", "exec", two_hosts[1], *spawn, "--vehicles", "3-5", "--out", str(tmp_path), "--name", "split", "--quiet"],
            env=env,
            capture_output=True,
            text=True,
            timeout=240,
        )
        out, err = first.communicate(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert second.returncode == 0, second.stdout + second.stderr
    assert first.returncode == 0, out + err
    reference = run_script("simulate.py", *common[:-2], "--out", str(tmp_path), "--name", "ref")
    assert reference.returncode == 0, reference.stderr
    split, ref = read_run(tmp_path / "split"), read_run(tmp_path / "ref")
    assert (split.counts == 1).all()
    for field in split.states:
        assert relative_error(split.states[field], ref.states[field]) <= 1e-9, field
