"""Every script refuses malformed input with exit 2, a message naming the argument, and nothing written.

The cases run each script's ``main`` in this process (``script_here``); that each script, as a process, turns a
refusal into exit 2 and a message without a traceback is ``test_every_script_as_a_process_refuses_in_one_message``.
"""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from tests.helpers import run_script, script_here

PARAMS_FILES = {
    "unknown-key": "N: 3\nspeed: 2\n",
    "wrong-type": "N: 3\nhp: fast\n",
    "wrong-length": "N: 3\nr: [1, 2]\n",
    "negative-gain": "N: 3\na: [1, -1, 1]\n",
    "not-a-mapping": "- 1\n- 2\n",
    "not-yaml": "N: [3\n",
    "duplicate-key": "N: 3\nhp: 0.5\nhp: 0.1\n",
}
#: Files that are no text at all: the YAML parser would raise UnicodeDecodeError.
BINARY_PARAMS_FILES = {"binary": b"\x00\xff\xfe\x00 binary", "latin-1": b"N: 5\nhp: \xe9\n"}


def command_line(script: str, flags: list[str], tmp_path: Path) -> list[str]:
    """``flags`` with what the script takes besides: a run or bag directory first, an --out that must stay absent."""
    positional = [str(tmp_path)] if script in ("analyze.py", "replay_bag.py") else []
    out = ["--out", str(tmp_path / "out")] if script in ("spawn_platoon.py", "simulate.py", "sweep.py") else []
    return [*positional, *(flag.format(tmp=tmp_path) for flag in flags), *out]


@pytest.mark.parametrize(
    ("script", "flags", "name"),
    [
        ("spawn_platoon.py", ["--N", "5", "--loss", "1"], "--loss"),
        ("simulate.py", ["--N", "3", "--manoeuvre", "leave:at=1,vehicle=4"], "--manoeuvre"),
        ("sweep.py", ["--hp", "x"], "--hp"),
        ("analyze.py", ["--threshold", "0"], "--threshold"),
        ("bag_info.py", ["{tmp}/no-such-bag"], "bag"),
        ("replay_bag.py", ["--clock", "0"], "--clock"),
        ("theory.py", ["sigma-min", "--N", "0"], "argument --N"),
        ("topic.py", ["echo"], "topic"),
        ("service.py", ["call"], "service"),
    ],
)
def test_every_script_as_a_process_refuses_in_one_message(tmp_path: Path, script: str, flags: list[str], name: str) -> None:
    result = run_script(script, *command_line(script, flags, tmp_path), timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert ": error: " in result.stderr and name in result.stderr, result.stderr
    assert "Traceback" not in result.stderr, result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("case", sorted(PARAMS_FILES) + sorted(BINARY_PARAMS_FILES))
@pytest.mark.parametrize("script", ["spawn_platoon.py", "simulate.py"])
def test_a_bad_params_file_is_named(tmp_path: Path, case: str, script: str) -> None:
    params = tmp_path / f"{case}.yaml"
    params.write_bytes(PARAMS_FILES[case].encode() if case in PARAMS_FILES else BINARY_PARAMS_FILES[case])
    out = tmp_path / "runs"
    result = script_here(script, "--params", str(params), "--out", str(out))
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
        (["--vehicles", "1-2"], "--run-key"),  # another host runs the rest: it must share the key
        (["--no-supervisor"], "--run-key"),
        (["--run-key", "/nonexistent/run.key"], "--run-key"),
        (["--run-key", "/etc/hostname"], "--run-key"),  # mode 0644: others may read it
        (["--domain-id", "300"], "--domain-id"),
        (["--thread-priority", "100"], "--thread-priority"),
        (["--thread-priority", "-1"], "--thread-priority"),
        (["--duration", "inf"], "--duration"),
        (["--seed", "-1"], "--seed"),
        (["--hd", "nan"], "--hd"),
        (["--N", "4", "--spacing", "1,2,x,4"], "--spacing"),
        (["--disturbance", "pulse:width=0"], "--disturbance"),
        (["--disturbance", "pulse:colour=3"], "--disturbance"),
        (["--leader", "bag:"], "--leader"),
        (["--name", "a/b"], "--name"),
        (["--namespace", "/" + "a" * 225], "--namespace"),  # 226 characters: /vehicle_5/disturbance passes rmw's 247
        (["--namespace", "/" + "a" * 210, "--full-nodes"], "--namespace"),  # and its parameter services 210 characters
    ],
)
def test_spawn_platoon_names_the_bad_argument(tmp_path: Path, flags: list[str], name: str) -> None:
    result = script_here("spawn_platoon.py", "--N", "5", *flags, "--out", str(tmp_path))
    assert result.returncode == 2, result.stdout + result.stderr
    assert f"argument {name}" in result.stderr, result.stderr
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("script", "flags", "name"),
    [
        ("analyze.py", ["--threshold", "0"], "--threshold"),
        ("sweep.py", ["--hp", "x"], "--hp"),
        ("sweep.py", ["--N", "5", "--hp", "nan"], "--hp"),
        ("replay_bag.py", ["--clock", "0"], "argument --clock"),
        ("replay_bag.py", ["--foxglove", "99999"], "--foxglove"),
        ("theory.py", ["sigma-min", "--N", "0"], "--N"),
        ("topic.py", ["echo"], "topic"),
        ("simulate.py", ["--N", "3", "--manoeuvre", "leave:at=1,vehicle=4"], "argument --manoeuvre: leave: vehicle=4: no such vehicle"),
        (
            "simulate.py",
            ["--N", "3", "--manoeuvre", "leave:at=1,vehicle=2", "--integrator", "continuous"],
            "a run with --manoeuvre is sampled",
        ),
        ("sweep.py", ["--manoeuvre", "leave:at=1"], "argument --manoeuvre: leave: give vehicle=I"),
    ],
)
def test_the_other_scripts_name_the_bad_argument(tmp_path: Path, script: str, flags: list[str], name: str) -> None:
    result = script_here(script, *command_line(script, flags, tmp_path))
    assert result.returncode == 2, result.stdout + result.stderr
    assert name in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("flags", "name"),
    [
        (["--seed", str(2**64)], "--seed"),
        (["--N", "1e10"], "--N"),
        (["--N", "100000"], "--N"),
        (["--dt", "1e-9"], "--duration"),
        (["--duration", "1e9"], "--duration"),
        (["--name", "x" * 250], "--name"),
        (["--name", "x" * 300], "--name"),
        (["--out", "{file}"], "--out"),
        (["--out", "/proc/platoon-runs"], "--out"),
    ],
)
@pytest.mark.parametrize("script", ["spawn_platoon.py", "simulate.py"])
def test_runs_too_large_or_unwritable_are_refused_before_any_work(tmp_path: Path, script: str, flags: list[str], name: str) -> None:
    """The sizes are checked first, with the estimate; nothing is created, not even an empty directory."""
    a_file = tmp_path / "a-file"
    a_file.write_text("")
    flags = [flag.format(file=a_file) for flag in flags]
    out = [] if "--out" in flags else ["--out", str(tmp_path / "runs")]
    result = script_here(script, *flags, *out)
    assert result.returncode == 2, result.stdout + result.stderr
    assert f"argument {name}" in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"], "nothing written"


@pytest.mark.parametrize(
    ("script", "flags", "name"),
    [
        ("theory.py", ["stability-map", "--grid", "0"], "--grid"),
        ("theory.py", ["stability-map", "--png", "/nonexistent/x.png"], "--png"),
        ("theory.py", ["sigma-min", "--N", "100000000"], "--N"),
        ("theory.py", ["bound", "--N", "5000"], "--N"),
        ("sweep.py", ["--out", "{file}", "--N", "3"], "--out"),
        ("sweep.py", ["--processes", "3", "--N", "2", "--engine", "ros", "--out", "{tmp}/out"], "--processes"),
        ("replay_bag.py", ["{tmp}", "--regex", "["], "-e/--regex"),
        ("topic.py", ["hz", "/platoon/leader/state", "--window", "-5"], "--window"),
        ("topic.py", ["echo", "/platoon/leader/state", "--count", "0"], "--count"),
    ],
)
def test_bad_sizes_and_paths_of_the_other_scripts_are_named(tmp_path: Path, script: str, flags: list[str], name: str) -> None:
    a_file = tmp_path / "a-file"
    a_file.write_text("")
    result = script_here(script, *(flag.format(file=a_file, tmp=tmp_path) for flag in flags))
    assert result.returncode == 2, result.stdout + result.stderr
    assert f"argument {name}" in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"], "nothing written"


def test_hp_at_or_above_one_warns_as_the_readme_says(tmp_path: Path) -> None:
    result = run_script("simulate.py", "--N", "3", "--hp", "1.5", "--duration", "1", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert "hp = 1.5 >= 1 is outside the paper's assumption" in result.stderr


@pytest.mark.parametrize("script", ["spawn_platoon.py", "replay_bag.py"])
def test_a_live_view_port_another_program_holds_is_refused_before_anything_starts(tmp_path: Path, script: str) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        arguments = ["--N", "2", "--out", str(tmp_path / "out")] if script == "spawn_platoon.py" else [str(tmp_path)]
        result = script_here(script, *arguments, "--foxglove", str(port))
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stdout + result.stderr
    assert f"argument --foxglove: port {port} on 127.0.0.1 cannot be used" in result.stderr, result.stderr
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir()), "nothing recorded"


def test_the_paper_s_exact_worst_case_is_refused_for_another_law_naming_the_disturbance(tmp_path: Path) -> None:
    result = script_here("simulate.py", "--N", "3", "--law", "acc", "--disturbance", "gramian-worst", "--out", str(tmp_path))
    assert result.returncode == 2 and "argument --disturbance: gramian-worst is the exact worst case of the paper's law" in result.stderr
    assert not any(tmp_path.iterdir())


def test_the_continuous_platoon_is_the_paper_s_only(tmp_path: Path) -> None:
    result = script_here("simulate.py", "--N", "3", "--law", "acc", "--integrator", "continuous", "--out", str(tmp_path))
    assert result.returncode == 2 and "argument --integrator" in result.stderr and not any(tmp_path.iterdir())
