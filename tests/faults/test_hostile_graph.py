"""Nothing another process publishes on the domain crashes a node, evicts genuine data or stalls a run.

A forger (``tests/faults/forger.py``) reads the run ID from the latched config, as any process on the domain can,
and publishes forged, random and malformed messages on the platoon's topics: bursts of another run's states,
this run's states from far ahead, with NaN or another sender, this run's next step 100 m ahead in the run's exact
layout with another key's tag, genuine states sent again, disturbances with step 10^12 or out of sequence, random
bytes on /diagnostics, /clock, the config and the poses. Every one is rejected and counted, the run equals the
reference to 1e-9, and the bag's run topics hold the run's messages only: the rest is in its quarantine.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from platoon_core.bag.writer import typestore
from platoon_core.run.bagread import read_run
from tests.helpers import HETEROGENEOUS, ROOT, held_run, run_script, start_spawn

NS = "/platoon"


def state(i: int) -> str:
    return f"{NS}/leader/state" if i == 0 else f"{NS}/vehicle_{i}/state"


def disturbance(i: int) -> str:
    return f"{NS}/vehicle_{i}/disturbance"


def forger(tmp_path: Path, readers: dict[str, int], budget: int, burst: int = 0) -> list[str]:
    """The forger's command: ``budget`` forgeries of each kind on each topic once ``readers`` readers match it."""
    spec = tmp_path / "forger.json"
    seed = int(os.environ.get("PLATOON_FORGER_SEED", "5"))  # make fuzz runs several
    spec.write_text(json.dumps({"namespace": NS, "readers": readers, "budget": budget, "burst": burst, "seed": seed}))
    return [sys.executable, "-m", "tests.faults.forger", str(spec)]


def test_every_forgery_is_rejected_and_counted_and_the_run_equals_the_reference(tmp_path: Path) -> None:
    common = [*HETEROGENEOUS, "--disturbance", "sine:vehicle=0,amplitude=1,frequency=1", "--duration", "5"]
    # vehicle 5's inputs (vehicle 4's state, its disturbance) are not forged: it starts after the forger is done
    readers = {state(3): 3, state(0): 1, state(1): 2, state(2): 3}
    readers |= {disturbance(i): 1 for i in range(1, 5)}
    # the supervisor reads /diagnostics (the recorder) and the config (another platoon's supervisor would publish there)
    readers |= {"/diagnostics": 1, "/clock": 0, f"{NS}/config": 1, f"{NS}/poses": 0}
    sent: dict[str, int] = {}

    def forged(line: str) -> None:
        assert "not acknowledged" not in line, line
        sent.update(json.loads(line))

    run, out = held_run(tmp_path, common, forger(tmp_path, readers, budget=150, burst=3000), forged)
    assert sent[state(3)] >= 3150 and min(sent.values()) >= 150
    rejected = {name: int(values["rejected"]) for name, values in run.diagnostics().items()}
    assert rejected == {
        f"{NS}/vehicle_1": sent[state(0)] + sent[state(2)] + sent[disturbance(1)],
        f"{NS}/vehicle_2": sent[state(1)] + sent[state(3)] + sent[disturbance(2)],
        f"{NS}/vehicle_3": sent[state(2)] + sent[disturbance(3)],
        f"{NS}/vehicle_4": sent[state(3)] + sent[disturbance(4)],
        f"{NS}/vehicle_5": 0,
    }
    recorder = sum(sent[state(i)] for i in (1, 2, 3)) + sent["/diagnostics"] + sent[f"{NS}/config"]
    assert run.metadata["custom_data"]["rejected_messages"] == str(recorder)
    assert f"{sum(rejected.values())} messages rejected" in out
    assert run.metadata["custom_data"]["quarantined_messages"] == str(recorder)
    # what any reader of the bag sees: on every run topic the run's messages, once each; the rest in the quarantine
    assert {topic: count for topic, count in run.message_counts.items() if topic.endswith("/state")} == {state(i): 101 for i in range(6)}
    assert run.message_counts[f"{NS}/rejected"] == recorder
    with AnyReader([tmp_path / "victim"], default_typestore=typestore()) as reader:
        states: dict[str, list[tuple[str, int]]] = defaultdict(list)
        reasons: dict[str, list[str]] = defaultdict(list)
        for connection, _, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            if connection.topic.endswith("/state"):
                states[connection.topic].append((message.run_id, message.step))
            elif connection.topic == f"{NS}/rejected":
                reasons[message.topic].append(message.reason)
    assert all(steps == [("victim", k) for k in range(101)] for steps in states.values())
    assert {topic: len(why) for topic, why in reasons.items()} == {
        state(1): sent[state(1)], state(2): sent[state(2)], state(3): sent[state(3)], "/diagnostics": sent["/diagnostics"],
        f"{NS}/config": sent[f"{NS}/config"],
    }  # fmt: skip
    assert sum(why.endswith("that is not a state of run 'victim'") for why in reasons[state(3)]) >= 3000, "the burst of another run's"
    assert any("without the run key's tag" in why for why in reasons[state(3)]), "the forger holding the layout, not the key"
    secret = (tmp_path / "run.key").read_text().strip()
    for written in (tmp_path / "victim").iterdir():  # the key is in no file of the bag, hex or raw, nor in the output
        assert secret.encode() not in written.read_bytes() and bytes.fromhex(secret) not in written.read_bytes(), written
    assert secret not in out
    assert run_script("bag_info.py", str(tmp_path / "victim")).stdout.count(f"{recorder} messages in the quarantine") == 1


def test_in_realtime_forgeries_in_the_run_s_layout_reaching_every_vehicle_move_no_force(tmp_path: Path) -> None:
    """The attack that moved every vehicle of an unauthenticated realtime run (330-360 N against 1.5 N): on each
    genuine state, this run's next step 100 m ahead in the run's exact layout (another key's tag), and genuine states
    sent again, for the whole run, on the leader's topic (every vehicle reads it over ``bdl``) and vehicle 3's."""
    flags = ["--N", "6", "--law", "linear", "--topology", "bdl", "--leader", "sine:speed=1,amplitude=0.5,frequency=0.3"]
    flags += ["--dt", "0.05", "--duration", "5"]
    spec = tmp_path / "forger.json"
    readers = {state(0): 6, state(3): 3}
    spec.write_text(json.dumps({"namespace": NS, "readers": readers, "budget": 1000, "flood": True, "seed": 3, "interval": 0.002}))
    spawn = start_spawn(tmp_path, "attacked", *flags, "--mode", "realtime", "--run-id", "victim")
    forger = subprocess.Popen([sys.executable, "-m", "tests.faults.forger", str(spec)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        out, err = spawn.communicate(timeout=120)
        line, _ = forger.communicate(timeout=60)
    finally:
        for process in (spawn, forger):
            if process.poll() is None:
                process.kill()
                process.wait()
    assert spawn.returncode == 0, out + err
    sent = json.loads(line)["sent"]
    assert min(sent.values()) >= 100, sent
    run = read_run(tmp_path / "attacked")
    rejected = {name: int(values["rejected"]) for name, values in run.diagnostics().items()}
    assert all(rejected[f"{NS}/vehicle_{i}"] > 0 for i in range(1, 7)), rejected
    assert (run.counts <= 1).all(), "each step once on the run's topics: forgeries and replays are in the quarantine"
    assert run.message_counts[f"{NS}/rejected"] >= int(run.metadata["custom_data"]["rejected_messages"]) > 0
    assert run_script("simulate.py", *flags, "--out", str(tmp_path), "--name", "unattacked").returncode == 0
    unattacked = np.nanmax(np.abs(read_run(tmp_path / "unattacked").states["control_force"]))
    attacked = np.nanmax(np.abs(run.states["control_force"]))
    assert attacked <= 2 * unattacked + 0.5, f"max |F| {attacked:.3g} N under attack, {unattacked:.3g} N unattacked"
