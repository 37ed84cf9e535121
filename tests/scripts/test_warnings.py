"""A tool warns as a command line tool does: one line on stderr, ``tool: warning: ...``, not Python's source lines."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers import run_script

#: hd > hp: the paper's theory gives no bound (region E); every tool that takes run flags warns of it.
UNSTABLE_REGION = ["--N", "3", "--hd", "0.1", "--duration", "0.2"]


@pytest.mark.parametrize("script", ["simulate.py", "spawn_platoon.py"])
def test_a_theory_warning_is_one_line_naming_the_tool(tmp_path: Path, script: str) -> None:
    result = run_script(script, *UNSTABLE_REGION, "--out", str(tmp_path), "--name", "run")
    assert result.returncode == 0, result.stderr
    warned = [line for line in result.stderr.splitlines() if "hd = 0.1 > hp = 0.0" in line]
    assert warned == [f"{script}: warning: hd = 0.1 > hp = 0.0: the string may be unstable beyond a critical length (region E)"]
    assert "run_flags.py" not in result.stderr and "TheoryWarning" not in result.stderr, result.stderr
