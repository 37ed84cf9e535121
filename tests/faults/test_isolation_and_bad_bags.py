"""Two platoons on one machine and domain do not meet; broken or foreign bags are named, not crashed on."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader

from platoon_core.bag.writer import BagWriter
from platoon_core.graph.contract import CONFIG_TYPE
from platoon_core.graph.qos import Qos
from platoon_core.run.bagread import read_run
from tests.helpers import HETEROGENEOUS, relative_error, run_script, start_spawn


@pytest.mark.alone  # two platoons at once: a load of its own
def test_two_namespaced_platoons_on_one_domain_run_side_by_side_untouched(tmp_path: Path) -> None:
    common = [*HETEROGENEOUS, "--disturbance", "pulse:vehicle=1,force=1,start=0.2,width=0.3", "--duration", "3"]
    other = start_spawn(tmp_path, "other", *common, "--hp", "0", "--namespace", "/other_platoon")
    ours = run_script("spawn_platoon.py", *common, "--namespace", "/platoon", "--out", str(tmp_path), "--name", "ours", "--quiet")
    out, err = other.communicate(timeout=120)
    assert ours.returncode == 0, ours.stdout + ours.stderr
    assert other.returncode == 0, out + err
    assert run_script("simulate.py", *common, "--out", str(tmp_path), "--name", "ref").returncode == 0
    ref = read_run(tmp_path / "ref")
    run = read_run(tmp_path / "ours")
    assert all(t.startswith(("/platoon/", "/clock", "/diagnostics")) for t in run.types), "only its own topics"
    assert (run.counts == 1).all()
    for field in run.states:
        assert relative_error(run.states[field], ref.states[field]) <= 1e-9, field
    assert "rejected" not in run.metadata["custom_data"] or run.metadata["custom_data"]["rejected_messages"] == "0"
    assert all(values["rejected"] == "0" for values in run.diagnostics().values()), "the other run's diagnostics are filtered out"


def test_a_bad_namespace_or_run_id_is_refused(tmp_path: Path) -> None:
    for flags, name in (
        (["--namespace", "platoon"], "--namespace"),
        (["--namespace", "/9x"], "--namespace"),
        (["--run-id", "a b"], "--run-id"),
    ):
        result = run_script("spawn_platoon.py", "--N", "2", *flags, "--out", str(tmp_path))
        assert result.returncode == 2 and f"argument {name}" in result.stderr
    assert not any(tmp_path.iterdir())


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A good bag, and broken copies of it: truncated, garbage, no metadata, foreign."""
    root = tmp_path_factory.mktemp("bags")
    assert run_script("simulate.py", "--N", "8", "--duration", "100", "--out", str(root), "--name", "good").returncode == 0
    made = {"good": root / "good"}
    for name in ("truncated", "garbage", "no-metadata"):
        shutil.copytree(root / "good", root / name)
        made[name] = root / name
    mcap = next(made["truncated"].glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) * 2 // 3])
    next(made["garbage"].glob("*.mcap")).write_bytes(b"\x89MCAP0\r\n" + b"\xff" * 4000)
    (made["no-metadata"] / "metadata.yaml").unlink()
    writer = BagWriter(root / "foreign")
    writer.add_topic("/chatter", "std_msgs/msg/String", Qos())
    writer.write("/chatter", 1_000_000_000, b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00")
    writer.close()
    made["foreign"] = root / "foreign"

    # one flipped byte in the compressed data of a chunk in the middle of the file
    shutil.copytree(root / "good", root / "flipped")
    made["flipped"] = root / "flipped"
    mcap = next(made["flipped"].glob("*.mcap"))
    with open(mcap, "rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes  # type: ignore[union-attr]
    assert len(chunks) >= 4, "the good bag spans several chunks"
    middle = chunks[len(chunks) // 2]
    data = bytearray(mcap.read_bytes())
    data[middle.chunk_start_offset + middle.chunk_length // 2] ^= 0x55
    mcap.write_bytes(bytes(data))

    for name, custom in (("custom-list", [1, 2]), ("custom-string", "done")):
        shutil.copytree(root / "good", root / name)
        made[name] = root / name
        metadata = yaml.safe_load((root / name / "metadata.yaml").read_text())
        metadata["rosbag2_bagfile_information"]["custom_data"] = custom
        (root / name / "metadata.yaml").write_text(yaml.safe_dump(metadata))

    good = read_run(root / "good")
    (config,) = (good.raw[t] for t, ty in good.types.items() if ty == CONFIG_TYPE)
    for name, topics in (
        ("bad-config", {"/platoon/config": (CONFIG_TYPE, b"\x00\x01\x00\x00" + b"\xff" * 30)}),
        ("wrong-type", {"/platoon/config": (CONFIG_TYPE, config[0]), "/platoon/vehicle_1/state": ("std_msgs/msg/String", STRING)}),
    ):
        writer = BagWriter(root / name)
        for topic, (msgtype, payload) in topics.items():
            writer.add_topic(topic, msgtype, Qos())
            writer.write(topic, 1_000_000_000, payload)
        writer.close()
        made[name] = root / name
    return made


STRING = b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00"


@pytest.mark.parametrize(
    ("bag", "script", "code", "text"),
    [
        ("truncated", "analyze.py", 3, "partial: the MCAP file could not be read to its end"),
        ("truncated", "bag_info.py", 3, "Partial:"),
        ("flipped", "analyze.py", 3, "of the MCAP file is damaged"),
        ("flipped", "bag_info.py", 3, "is damaged and nothing after it was read"),
        ("custom-list", "bag_info.py", 0, "Run ended:         unknown"),
        ("custom-string", "analyze.py", 0, "unknown"),
        ("bad-config", "analyze.py", 2, "cannot be decoded"),
        ("bad-config", "bag_info.py", 0, "cannot be decoded"),
        ("wrong-type", "analyze.py", 2, "/platoon/vehicle_1/state"),
        ("wrong-type", "bag_info.py", 0, "std_msgs/msg/String"),
        ("garbage", "analyze.py", 2, "MCAP file is damaged"),
        ("garbage", "bag_info.py", 3, "Partial:"),
        ("garbage", "replay_bag.py", 2, "no message to replay"),
        ("no-metadata", "analyze.py", 2, "metadata.yaml"),
        ("no-metadata", "bag_info.py", 2, "metadata.yaml"),
        ("no-metadata", "replay_bag.py", 2, "metadata.yaml"),
        ("foreign", "analyze.py", 2, "not a platoon run"),
        ("foreign", "bag_info.py", 0, "not a platoon run"),
    ],
)
def test_broken_and_foreign_bags_are_named(bags: dict[str, Path], bag: str, script: str, code: int, text: str) -> None:
    result = run_script(script, str(bags[bag]), *(["--quiet"] if script == "replay_bag.py" else []))
    assert result.returncode == code, result.stdout + result.stderr
    assert text in result.stdout + result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize("bag", ["truncated", "flipped"])
def test_a_damaged_bag_replays_what_it_holds_and_says_so(bags: dict[str, Path], bag: str) -> None:
    """A cut file is known to be cut before playing; a damaged chunk only once the stream reaches it."""
    result = run_script("replay_bag.py", str(bags[bag]), "--quiet", "--rate", "1000")
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stdout + result.stderr
    assert "warning: the bag is cut short" in result.stderr
    replayed = int(re.search(r"replayed (\d+) messages", result.stdout).group(1))  # type: ignore[union-attr]
    whole = int(yaml.safe_load((bags["good"] / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["message_count"])
    assert 0 < replayed < whole


@pytest.mark.parametrize("bag", ["truncated", "flipped"])
def test_a_partial_bag_is_analysed_up_to_its_last_whole_step_when_asked(bags: dict[str, Path], bag: str) -> None:
    good, cut = read_run(bags["good"]), read_run(bags[bag])
    assert cut.partial and 0 < cut.counts.sum() < good.counts.sum()
    result = run_script("analyze.py", str(bags[bag]), "--partial")
    assert result.returncode == 0, result.stderr
    assert "partial (completed)" in result.stdout
    metrics = json.loads((bags[bag] / "metrics.json").read_text())
    assert metrics["partial"] == cut.partial and "steps 0.." in metrics["partial"]
    assert run_script("bag_info.py", str(bags[bag]), "--partial").returncode == 0
