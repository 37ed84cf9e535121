"""scripts/theory.py: JSON output that matches the core, figures, and argument errors.

The commands run the script's ``main`` in this process (``script_here``); a refusal of it as a process is
``tests/faults/test_bad_input.py``'s.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from platoon_core.model import characteristic, string_model, string_stability, theory
from platoon_core.model.combination import combine
from platoon_core.model.dynamics import parse_dynamics
from platoon_core.model.laws import parse_law
from platoon_core.model.params import PlatoonParams
from platoon_core.model.topologies import parse_topology
from platoon_core.run.simulate import Model
from platoon_core.study import claims, exact
from tests.helpers import script_here


def test_sigma_min_json_matches_the_core_and_writes_a_figure(tmp_path: Path) -> None:
    png = tmp_path / "sigma.png"
    result = script_here("theory.py", "sigma-min", "--hp", "0,0.5", "--N", "10,100", "--json", "--png", str(png))
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert len(rows) == 4
    for row in rows:
        assert row["sigma_min"] == theory.sigma_min(PlatoonParams.create(row["N"], row["hp"]))
        assert row["sigma_min"] >= row["lemma_lower_bound"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bound_reports_where_the_paper_bound_fails() -> None:
    result = script_here("theory.py", "bound", "--hp", "0.5", "--N", "10,80")
    assert result.returncode == 0
    assert "does NOT hold" in result.stdout


def test_step_json_is_the_core_s_exact_metrics_for_each_model_and_dt() -> None:
    result = script_here("theory.py", "step", "--hp", "0.5", "--hd", "0,3", "--N", "4", "--dt", "0.1,0.05", "--json")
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
    result = script_here("theory.py", "claims", "--N", "10,15,20,30", "--json")
    assert result.returncode == 0, result.stderr
    verdicts = {row["claim"]: row for row in json.loads(result.stdout)}
    assert len(verdicts) == len(claims.LEADER_STEP_CLAIMS)
    assert verdicts["SPAV control effort: equal to 1"]["verdict"] == "differs"
    assert verdicts["SPSV total error: cubic (0.1N³)"]["line_verdict"] == "differs"
    refused = script_here("theory.py", "claims", "--png", str(tmp_path / "c.png"))
    assert refused.returncode == 2 and "argument --png" in refused.stderr and not (tmp_path / "c.png").exists()


def test_every_command_writes_its_figure(tmp_path: Path) -> None:
    """Each command has a figure (critical-length once had none: a KeyError after the work)."""
    sizes = {"stability-map": ["--grid", "3", "--n-max", "4"], "critical-length": ["--hd", "0,2", "--n-max", "5"]}
    for command in ("sigma-min", "bound", "stability-map", "critical-length", "hinf", "step", "margin"):
        png = tmp_path / f"{command}.png"
        flags = sizes.get(command, ["--N", "5,10"])
        result = script_here("theory.py", command, *flags, "--png", str(png))
        assert result.returncode == 0, f"{command}: {result.stderr}"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", command


def test_hinf_at_the_default_lengths_converges() -> None:
    """At N = 160 and hp = 0 the iterative eigensolver did not converge (the default --N ends at 160)."""
    result = script_here("theory.py", "hinf", "--hp", "0", "--N", "160", "--json")
    assert result.returncode == 0, result.stderr
    (row,) = json.loads(result.stdout)
    assert row["N"] == 160 and row["hinf"] > 0 and math.isfinite(row["hinf"])


def test_margin_json_is_the_core_s_for_any_law_model_and_topology_with_its_fit() -> None:
    flags = ["--law", "linear:kp=1,kv=2", "--dynamics", "double-integrator", "--topology", "bd", "--N", "10,20,40"]
    result = script_here("theory.py", "margin", *flags, "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    law, model, topology = parse_law("linear:kp=1,kv=2"), parse_dynamics("double-integrator"), parse_topology("bd")
    for row in report["margins"]:
        assert row["margin"] == string_model.stability_margin(PlatoonParams.create(row["N"]), law, model, topology)
    low, high = report["fit"]["interval"]
    assert low < report["fit"]["exponent"] < high and report["fit"]["points"] == 3


@pytest.mark.parametrize(
    ("flags", "said"),
    [
        (["--law", "ploeg", "--dynamics", "lag"], "argument --law: ploeg keeps a controller state of its own"),
        (["--law", "acc", "--topology", "bd"], "argument --topology: --law acc runs on --topology pf, not bd"),
        (["--law", "linear:h=1"], "argument --dynamics: --law linear: a time headway h > 0 reads the vehicle's acceleration"),
        (["--law", "linear", "--topology", "bd", "--N", "1500"], "argument --N: the margin is computed for groups of at most 1000"),
    ],
)
def test_margin_refuses_what_has_no_closed_loop_naming_the_flag(flags: list[str], said: str) -> None:
    result = script_here("theory.py", "margin", *flags)
    assert result.returncode == 2 and said in result.stderr, result.stderr


def test_string_json_is_the_core_s_with_the_smallest_headway() -> None:
    result = script_here("theory.py", "string", "--law", "acc", "--dynamics", "lag:tau=0.5", "--h-min", "--json")
    assert result.returncode == 0, result.stderr
    (row,) = json.loads(result.stdout)
    transfer = string_stability.string_transfer(parse_law("acc"), parse_dynamics("lag:tau=0.5"))
    assert row["hinf"] == string_stability.peak(transfer).gain and row["string_stable"] is True
    assert row["h_min"] == pytest.approx(1.0, abs=2e-6), "twice the lag"


def test_string_over_any_topology_gives_the_core_s_head_to_tail_gains_at_each_length() -> None:
    flags = ["--law", "path", "--dynamics", "lag:tau=0.5", "--N", "4,8", "--delay", "0.1", "--json"]
    result = script_here("theory.py", "string", *flags)
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert [row["N"] for row in rows] == [4, 8] and {row["topology"] for row in rows} == {"plf"}, "PATH's own topology"
    for row in rows:
        combination = combine("path", "lag:tau=0.5", "plf", row["N"])
        params = PlatoonParams.create(row["N"])
        assert row["position_gain"] == string_stability.head_to_tail(params, *combination, delay=0.1).gain
        assert row["spacing_gain"] == string_stability.head_to_tail(params, *combination, delay=0.1, spacing=True).gain


@pytest.mark.parametrize(
    ("flags", "said"),
    [
        (["--law", "path", "--dynamics", "lag"], "argument --N: give the string's length(s): over --topology plf the figure is head"),
        (["--law", "acc", "--topology", "bd", "--N", "5"], "argument --topology: --law acc runs on --topology pf, not bd"),
        (["--law", "linear", "--topology", "bdl", "--N", "1001"], "argument --N: string is computed for N <= 1000"),
        (["--law", "linear", "--topology", "bdl", "--N", "5", "--h-min"], "argument --h-min: the smallest headway is Gamma's"),
        (["--law", "ploeg", "--dynamics", "lag", "--delay", "-1"], "argument --delay: must be >= 0 s"),
        (["--law", "ploeg"], "argument --dynamics: --law ploeg: it reads the vehicle's acceleration"),
        (["--law", "bidirectional", "--h-min"], "argument --h-min: the smallest headway is Gamma's, from predecessor to vehicle over pf"),
        (["--law", "acc", "--dynamics", "lag", "--png", "x.png"], "argument --png: string has no figure"),
    ],
)
def test_string_refuses_what_it_cannot_judge_naming_the_flag(flags: list[str], said: str) -> None:
    result = script_here("theory.py", "string", *flags)
    assert result.returncode == 2 and said in result.stderr, result.stderr


def test_critical_length_of_any_law_is_the_core_s_exact_scan() -> None:
    flags = ["--law", "linear:kp=1,kv=0.6", "--dynamics", "lag:tau=0.5", "--topology", "bd", "--n-max", "8", "--json"]
    result = script_here("theory.py", "critical-length", *flags)
    assert result.returncode == 0, result.stderr
    (row,) = json.loads(result.stdout)
    assert row["law"] == "linear:kp=1,kv=0.6,h=0" and row["topology"] == "bd" and row["n_stab"] is None and row["unstable"] == []
    paper = script_here("theory.py", "critical-length", "--hp", "0.2", "--hd", "0.5", "--dynamics", "lag:tau=0.2", "--n-max", "8", "--json")
    (row,) = json.loads(paper.stdout)
    scan = characteristic.critical_length(*combine("bidirectional", "lag:tau=0.2", "bd", 1), 8, 0.2, 0.5)
    assert (row["hp"], row["hd"], row["n_stab"], row["unstable"]) == (0.2, 0.5, scan.n_stab, scan.unstable)


@pytest.mark.parametrize(
    ("command", "flags", "said"),
    [
        ("critical-length", ["--law", "linear", "--topology", "graph:1=[0],2=[1]"], "argument --topology: a graph lists its vehicles"),
        ("critical-length", ["--law", "linear", "--n-max", "101"], "argument --n-max: another law, model or topology than the paper's"),
        ("critical-length", ["--law", "ploeg", "--dynamics", "lag"], "argument --law: ploeg keeps a controller state of its own"),
        ("critical-length", ["--law", "linear", "--png", "x.png"], "argument --png: critical-length's figure is the paper's law's"),
        ("stability-map", ["--law", "acc"], "argument --law: stability-map maps the paper's law's hp and hd"),
    ],
)
def test_n_stab_refuses_what_it_cannot_scan_naming_the_flag(command: str, flags: list[str], said: str) -> None:
    result = script_here("theory.py", command, *flags)
    assert result.returncode == 2 and said in result.stderr, result.stderr
