"""Every script refuses malformed input with exit 2, a message naming the argument, and nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers import run_script

PARAMS_FILES = {
    "unknown-key": "N: 3\nspeed: 2\n",
    "wrong-type": "N: 3\nhp: fast\n",
    "wrong-length": "N: 3\nr: [1, 2]\n",
    "negative-gain": "N: 3\na: [1, -1, 1]\n",
    "not-a-mapping": "- 1\n- 2\n",
    "not-yaml": "N: [3\n",
}


@pytest.mark.parametrize("case", sorted(PARAMS_FILES))
@pytest.mark.parametrize("script", ["spawn_platoon.py", "simulate.py"])
def test_a_bad_params_file_is_named(tmp_path: Path, case: str, script: str) -> None:
    params = tmp_path / f"{case}.yaml"
    params.write_text(PARAMS_FILES[case])
    out = tmp_path / "runs"
    result = run_script(script, "--params", str(params), "--out", str(out), timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert "argument --params" in result.stderr and str(params) in result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists() or not any(out.iterdir()), "nothing written"


@pytest.mark.parametrize(
    ("flags", "name"),
    [
        (["--window", "0"], "--window"),
        (["--delay-ms", "-5"], "--delay-ms"),
        (["--loss", "1"], "--loss"),
        (["--liveness-timeout", "0"], "--liveness-timeout"),
        (["--startup-timeout", "nan"], "--startup-timeout"),
        (["--foxglove", "80"], "--foxglove"),
        (["--vehicles", "3-1"], "--vehicles"),
        (["--vehicles", "1-99"], "--vehicles"),
        (["--domain-id", "300"], "--domain-id"),
        (["--duration", "inf"], "--duration"),
        (["--seed", "-1"], "--seed"),
        (["--hd", "nan"], "--hd"),
        (["--N", "4", "--spacing", "1,2,x,4"], "--spacing"),
        (["--disturbance", "pulse:width=0"], "--disturbance"),
        (["--disturbance", "pulse:colour=3"], "--disturbance"),
        (["--leader", "bag:"], "--leader"),
        (["--name", "a/b"], "--name"),
    ],
)
def test_spawn_platoon_names_the_bad_argument(tmp_path: Path, flags: list[str], name: str) -> None:
    result = run_script("spawn_platoon.py", "--N", "5", *flags, "--out", str(tmp_path), timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert f"argument {name}" in result.stderr, result.stderr
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("script", "flags", "name"),
    [
        ("analyze.py", ["--threshold", "0"], "--threshold"),
        ("sweep.py", ["--hp", "x"], "--hp"),
        ("sweep.py", ["--N", "5", "--hp", "nan"], "--hp"),
        ("replay_bag.py", ["--clock-rate", "0"], "--clock-rate"),
        ("replay_bag.py", ["--foxglove", "99999"], "--foxglove"),
        ("theory.py", ["sigma-min", "--N", "0"], "--N"),
        ("topic.py", ["echo"], "topic"),
    ],
)
def test_the_other_scripts_name_the_bad_argument(tmp_path: Path, script: str, flags: list[str], name: str) -> None:
    positional = [str(tmp_path)] if script in ("analyze.py", "replay_bag.py") else []
    out = ["--out", str(tmp_path / "out")] if script == "sweep.py" else []
    result = run_script(script, *positional, *flags, *out, timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert name in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert not (tmp_path / "out").exists()
