"""scripts/theory.py: JSON output that matches the core, figures, and argument errors."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from platoon_core.model import theory
from platoon_core.model.params import PlatoonParams
from platoon_core.run.simulate import Model
from platoon_core.study import claims, exact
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


def test_step_json_is_the_core_s_exact_metrics_for_each_model_and_dt() -> None:
    result = run_script("theory.py", "step", "--hp", "0.5", "--hd", "0,3", "--N", "4", "--dt", "0.1,0.05", "--json", timeout=120)
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert len(rows) == 8 and {r["model"] for r in rows} == {"sampled", "continuous"}
    for row in rows:
        p = PlatoonParams.create(row["N"], row["hp"], row["hd"], warn=False)
        if row["hd"] == 3:  # beyond hd < 2 hp + (a little): no step response converges
            assert row["stable"] is False and row["total_error"] is None
            continue
        metrics = dataclasses.asdict(exact.step_metrics(p, Model(row["model"]), row["dt"]))
        assert row["stable"] and all(row[k] == v for k, v in metrics.items())


def test_claims_judges_every_leader_step_claim_and_has_no_figure(tmp_path: Path) -> None:
    result = run_script("theory.py", "claims", "--N", "10,15,20,30", "--json", timeout=120)
    assert result.returncode == 0, result.stderr
    verdicts = {row["claim"]: row for row in json.loads(result.stdout)}
    assert len(verdicts) == len(claims.LEADER_STEP_CLAIMS)
    assert verdicts["SPAV control effort: equal to 1"]["verdict"] == "differs"
    assert verdicts["SPSV total error: cubic (0.1N³)"]["line_verdict"] == "differs"
    refused = run_script("theory.py", "claims", "--png", str(tmp_path / "c.png"), timeout=60)
    assert refused.returncode == 2 and "argument --png" in refused.stderr and not (tmp_path / "c.png").exists()


def test_bad_n_exits_2_naming_it() -> None:
    result = run_script("theory.py", "sigma-min", "--N", "0", timeout=60)
    assert result.returncode == 2 and "argument --N" in result.stderr


def test_every_command_writes_its_figure(tmp_path: Path) -> None:
    """Each command has a figure (critical-length once had none: a KeyError after the work)."""
    sizes = {"stability-map": ["--grid", "3", "--n-max", "4"], "critical-length": ["--hd", "0,2", "--n-max", "5"]}
    for command in ("sigma-min", "bound", "stability-map", "critical-length", "hinf", "step"):
        png = tmp_path / f"{command}.png"
        flags = sizes.get(command, ["--N", "5,10"])
        result = run_script("theory.py", command, *flags, "--png", str(png), timeout=120)
        assert result.returncode == 0, f"{command}: {result.stderr}"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", command


@pytest.mark.timeout(1200)
def test_hinf_at_the_default_lengths_converges() -> None:
    """At N = 160 and hp = 0 the iterative eigensolver did not converge (the default --N ends at 160).

    The dense computation takes about 250 s on the CI machine (4 min 10 s idle), so this test has a limit of its
    own, beyond the suite's 300 s.
    """
    result = run_script("theory.py", "hinf", "--hp", "0", "--N", "160", "--json", timeout=1100)
    assert result.returncode == 0, result.stderr
    (row,) = json.loads(result.stdout)
    assert row["N"] == 160 and row["hinf"] > 0 and math.isfinite(row["hinf"])
