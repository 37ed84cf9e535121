"""Two platoons on one machine and domain do not meet; broken or foreign bags are named, not crashed on."""

from __future__ import annotations

from pathlib import Path

import pytest
from platoon_core.bagread import read_run

from tests.helpers import HETEROGENEOUS, relative_error, run_script, start_spawn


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
    import shutil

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
    from platoon_core.bag import BagWriter, Qos

    writer = BagWriter(root / "foreign")
    writer.add_topic("/chatter", "std_msgs/msg/String", Qos())
    writer.write("/chatter", 1_000_000_000, b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00")
    writer.close()
    made["foreign"] = root / "foreign"
    return made


@pytest.mark.parametrize(
    ("bag", "script", "code", "text"),
    [
        ("truncated", "analyze.py", 0, ""),
        ("truncated", "bag_info.py", 0, "cut short"),
        ("garbage", "analyze.py", 2, "MCAP file is damaged"),
        ("garbage", "bag_info.py", 0, "cut short"),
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


def test_a_truncated_bag_is_analysed_up_to_its_last_complete_chunk(bags: dict[str, Path]) -> None:
    good, cut = read_run(bags["good"]), read_run(bags["truncated"])
    assert cut.truncated and 0 < cut.counts.sum() < good.counts.sum()
    assert "cut short" in run_script("bag_info.py", str(bags["truncated"])).stdout
