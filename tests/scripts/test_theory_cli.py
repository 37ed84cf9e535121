"""scripts/theory.py: JSON output that matches the core, figures, and argument errors."""

from __future__ import annotations

import json
from pathlib import Path

from platoon_core.params import PlatoonParams

from platoon_core import theory
from tests.helpers import run_script


def test_sigma_min_json_matches_the_core_and_writes_a_figure(tmp_path: Path) -> None:
    png = tmp_path / "sigma.png"
    result = run_script("theory.py", "sigma-min", "--hp", "0,0.5", "--N", "10,100", "--json", "--png", str(png), timeout=120)
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert len(rows) == 4
    for row in rows:
        assert row["sigma_min"] == theory.sigma_min(PlatoonParams.create(row["N"], row["hp"]))
        assert row["sigma_min"] >= row["lemma_lower_bound"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bound_reports_where_the_paper_bound_fails() -> None:
    result = run_script("theory.py", "bound", "--hp", "0.5", "--N", "10,80", timeout=120)
    assert result.returncode == 0
    assert "does NOT hold" in result.stdout


def test_bad_n_exits_2_naming_it() -> None:
    result = run_script("theory.py", "sigma-min", "--N", "0", timeout=60)
    assert result.returncode == 2 and "argument --N" in result.stderr
