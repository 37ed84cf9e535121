#!/usr/bin/env python3
"""Theory of the paper, computed: sigma_min, the energy bound against the exact worst case, stability, norms.

python scripts/theory.py sigma-min --hp 0,0.1,0.5 --N 10,100,1000 [--png sigma.png] [--json]
python scripts/theory.py bound --hp 0.5 --N 5,10,20,40,80
python scripts/theory.py critical-length --hp 0.2 --hd 0.5
python scripts/theory.py critical-length --law linear:kp=1,kv=0.4 --dynamics lag:tau=0.5 --topology bd --n-max 40
python scripts/theory.py stability-map --n-max 12 --png nstab.png
python scripts/theory.py hinf --hp 0.5 --hd 0 --N 5,10,20
python scripts/theory.py step --hp 0 --N 10,150 --model continuous     the leader step's metrics, exactly
python scripts/theory.py step --hp 0.5 --hd 0.2 --N 10 --model both --dt 0.2,0.1,0.05,0.02,0.01,0.005
python scripts/theory.py claims --N 10,20,30,40,60,80,100,120,150     the paper's leader-step claims, judged
python scripts/theory.py margin --law linear --topology bd --N 10,20,40,80 [--json]   any time-invariant law's margin
python scripts/theory.py string --law acc --dynamics lag:tau=0.5 [--delay 0.1] [--h-min] [--json]   predecessor to vehicle
python scripts/theory.py string --law linear --topology bdl --N 10,20 [--delay 0.1] [--json]   head to tail, any topology
python scripts/theory.py validation [--write docs/validation.md] the published string-stability results, reproduced
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _venv import ensure_venv, exit_with

ensure_venv()

import numpy as np  # noqa: E402
from scipy.sparse.linalg import ArpackNoConvergence  # noqa: E402

from platoon_core.common.errors import ParameterError  # noqa: E402
from platoon_core.common.paths import check_output_file  # noqa: E402
from platoon_core.model import characteristic, string_model, string_stability, theory  # noqa: E402
from platoon_core.model.combination import Combination, combine  # noqa: E402
from platoon_core.model.dynamics import DEFAULT_DYNAMICS, parse_dynamics  # noqa: E402
from platoon_core.model.laws import DEFAULT_LAW, parse_law  # noqa: E402
from platoon_core.model.params import PlatoonParams  # noqa: E402
from platoon_core.model.topologies import parse_topology  # noqa: E402
from platoon_core.run.simulate import Model  # noqa: E402
from platoon_core.study import claims, exact, figures, validation  # noqa: E402
from platoon_core.study.analysis import DEFAULT_THRESHOLD  # noqa: E402
from platoon_core.study.scaling import fit_power  # noqa: E402

#: Largest N per command: sigma_min is sparse (N = 10^5 in 0.15 s); the Gramian and the norms are dense, O(N^3).
MAX_N = {
    "sigma-min": (1_000_000, "N"),
    "bound": (1000, "N^3"),
    "hinf": (1000, "N^3"),
    "step": (300, "N^4 for hp = 0"),
    "claims": (300, "N^4"),
    "margin": (string_model.MAX_STRING, "N, and N^3 where the vehicles read each other, up to 1000 of them"),
    "string": (1000, "N at each of 600 frequencies, head to tail"),
}
#: The lengths a command computes by default.
DEFAULT_N = [5, 10, 20, 40, 80, 160]


def floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",")]


def ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",")]


def sigma_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    rows = []
    for hp in args.hp:
        for N in args.N:
            p = PlatoonParams.create(N, hp, warn=False)
            rows.append({"hp": hp, "N": N, "sigma_min": theory.sigma_min(p), "lemma_lower_bound": theory.sigma_min_lower_bound(p)})
    return rows


def grid(args: argparse.Namespace) -> list[PlatoonParams]:
    """Every (hp, hd, N) combination of the command line."""
    return [PlatoonParams.create(N, hp, hd, warn=False) for hp in args.hp for hd in args.hd for N in args.N]


def bound_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    rows = []
    for p in grid(args):
        bound = theory.energy_bound(p)
        exact = theory.worst_case_gain(p).gain
        rows.append({"hp": p.hp, "hd": p.hd, "N": p.N, "paper_bound": bound, "exact_worst_gain": exact, "bound_holds": exact <= bound})
    return rows


def hinf_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    rows = []
    for p in grid(args):
        peak, omega = theory.hinf_norm(p)
        rows.append({"hp": p.hp, "hd": p.hd, "N": p.N, "hinf": peak, "peak_frequency": omega, "h2": theory.h2_norm(p)})
    return rows


def step_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The leader step's metrics, computed exactly (platoon_core.study.exact) for each model and dt."""
    models = list(Model) if args.model == "both" else [Model(args.model)]
    rows = []
    for p in grid(args):
        for model in models:
            for dt in args.dt:
                row: dict[str, Any] = {"hp": p.hp, "hd": p.hd, "N": p.N, "model": str(model), "dt": dt, "stable": True}
                try:
                    row |= dataclasses.asdict(exact.step_metrics(p, model, dt, threshold=args.threshold))
                except exact.UnstableError:
                    row |= {"stable": False} | {field.name: None for field in dataclasses.fields(exact.StepMetrics)}
                rows.append(row)
    return rows


def claims_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Each of the paper's leader-step claims, judged on the exact metrics of its configuration (platoon_core.study.claims)."""
    model = Model.CONTINUOUS if args.model == "both" else Model(args.model)
    rows: dict[str, list[dict[str, float]]] = {}
    for name, (hp, hd) in claims.CONFIGURATIONS.items():
        for N in args.N:
            metrics = exact.step_metrics(PlatoonParams.create(N, hp, hd, warn=False), model, args.dt[0], threshold=args.threshold)
            rows.setdefault(name, []).append({"N": N, **dataclasses.asdict(metrics)})
    out = []
    for verdict in claims.judge_all(rows):
        low, high = verdict.line_ratio or (None, None)
        out.append(
            {
                "claim": verdict.claim.text,
                "verdict": str(verdict.outcome),
                "evidence": verdict.evidence,
                "line": verdict.claim.line or None,
                "values_over_line": None if low is None else f"{low:.3g} to {high:.3g}",
                "line_verdict": None if verdict.line_outcome is None else str(verdict.line_outcome),
            }
        )
    return out


def margin_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The string's stability margin -max Re(lambda) at each N, for the chosen law, model and topology."""
    rows = []
    for N in args.N:
        params = PlatoonParams.create(N, hp=args.hp[0], hd=args.hd[0], warn=False)
        rows.append({"N": N, "margin": string_model.stability_margin(params, *combine(args.law, args.dynamics, args.topology, N))})
    return rows


def margin_fit(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """margin ~ c N^alpha over the lengths whose margin is positive, with alpha's 95 % interval (three or more)."""
    N, margin = np.array([r["N"] for r in rows], dtype=float), np.array([r["margin"] for r in rows])
    if int(np.sum(margin > 0)) < 3:
        return None
    fit = fit_power(N, margin)
    interval = [bound if math.isfinite(bound) else None for bound in fit.interval]  # None: an exact fit has no interval
    return {"coefficient": fit.coefficient, "exponent": fit.exponent, "interval": interval, "points": fit.points}


def string_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Over pf, Gamma from predecessor to vehicle: its peak gain and where, string stability, and the smallest headway.
    At each --N (over any topology), the head-to-tail peaks: the last vehicle's position over the leader's, and its
    spacing error over the first vehicle's, as a run's ratios measure it."""
    law = parse_law(args.law)
    wiring = parse_topology(args.topology) if args.topology else law.default_topology()
    law.check_topology(wiring)
    model = parse_dynamics(args.dynamics)
    spec = {"law": str(law.spec), "dynamics": str(model.spec), "topology": str(wiring.spec), "delay": args.delay}
    rows: list[dict[str, Any]] = []
    if wiring.kind == "pf":
        transfer = string_stability.string_transfer(law, model, args.delay)
        top = string_stability.peak(transfer)
        stable = string_stability.string_stable(transfer)
        row = {**spec, "hinf": top.gain, "peak_frequency": finite_or_none(top.frequency), "string_stable": stable}
        if args.h_min:
            row["h_min"] = string_stability.smallest_headway(law, model, args.delay)
        rows.append(row)
    elif args.h_min:
        raise ParameterError("h-min", f"the smallest headway is Gamma's, from predecessor to vehicle over pf, not over {wiring.spec}")
    elif args.N is None:
        raise ParameterError("N", f"give the string's length(s): over --topology {wiring.spec} the figure is head to tail")
    for N in args.N or []:
        law, model, topology = combine(args.law, args.dynamics, str(wiring.spec), N)
        params = PlatoonParams.create(N, warn=False)
        position = string_stability.head_to_tail(params, law, model, topology, args.delay)
        row = {**spec, "N": N, "position_gain": position.gain, "position_frequency": finite_or_none(position.frequency)}
        if N >= 2:
            spacing = string_stability.head_to_tail(params, law, model, topology, args.delay, spacing=True)
            row |= {"spacing_gain": spacing.gain, "spacing_frequency": finite_or_none(spacing.frequency)}
        rows.append(row)
    return rows


def finite_or_none(value: float) -> float | None:
    """A frequency as JSON holds it: None where a peak is approached as w grows."""
    return value if math.isfinite(value) else None


def write_validation(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """Print the validation table (or its rows as JSON), or replace it in ``--write``'s file."""
    table = validation.rows()
    if args.json:
        print(json.dumps([dataclasses.asdict(row) for row in table], indent=1, ensure_ascii=False))
    elif args.write is None:
        print(validation.markdown(table))
    if args.write is not None:
        target = Path(args.write)
        try:
            target.write_text(validation.replace_section(target.read_text(), validation.markdown(table)))
        except (OSError, ValueError) as error:
            parser.error(f"argument --write: {target}: {getattr(error, 'strerror', None) or error}")
        print(f"wrote the validation table into {target}")
    return 0 if all(row.holds for row in table) else 1


def critical_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    """N_stab at each --hp and --hd of the paper's law, or of any time-invariant --law (on --dynamics, over
    --topology), each length decided in exact arithmetic."""
    law, model, topology = scanned(args)
    if paper_model(args):
        scans = {(hp, hd): theory.critical_length(hp, hd, args.n_max) for hp in args.hp for hd in args.hd}
        return [{"hp": hp, "hd": hd, "n_stab": s.n_stab, "unstable": s.unstable, "n_max": s.n_max} for (hp, hd), s in scans.items()]
    if args.n_max > MAX_GENERAL_N:
        limit = f"at most {MAX_GENERAL_N} (its cost grows as N^3)"
        raise ParameterError("n-max", f"another law, model or topology than the paper's is scanned to {limit}")
    spec = {"law": str(law.spec), "dynamics": str(model.spec), "topology": str(topology.spec)}
    pairs = [(hp, hd) for hp in args.hp for hd in args.hd] if law.kind == DEFAULT_LAW else [(0.0, 0.0)]  # the gains of the paper's law
    rows = []
    for hp, hd in pairs:
        scan = characteristic.critical_length(law, model, topology, args.n_max, hp, hd)
        gains = {"hp": hp, "hd": hd} if law.kind == DEFAULT_LAW else {}
        rows.append({**gains, **spec, "n_stab": scan.n_stab, "unstable": scan.unstable, "n_max": scan.n_max})
    return rows


def scanned(args: argparse.Namespace) -> Combination:
    """The law, model and topology a scan of lengths 1..n_max runs (a graph lists its vehicles: it has one length)."""
    if args.topology and parse_topology(args.topology).kind == "graph":
        raise ParameterError("topology", "a graph lists its vehicles, and N_stab scans lengths 1..n_max: use theory.py margin at its N")
    return combine(args.law, args.dynamics, args.topology, 1)


def paper_model(args: argparse.Namespace) -> bool:
    """The paper's law on the double integrator over its own topology: its own, faster exact test."""
    law, model, topology = scanned(args)
    return law.kind == DEFAULT_LAW and model.kind == DEFAULT_DYNAMICS and topology.kind == "bd"


#: The longest string another law, model or topology than the paper's is scanned to (n_max = 60: 4 s).
MAX_GENERAL_N = 100


def stability_map(args: argparse.Namespace) -> list[dict[str, Any]]:
    if not paper_model(args):
        why = "stability-map maps the paper's law's hp and hd on the double integrator; critical-length scans any law"
        raise ParameterError("law", why)
    hps, hds = np.linspace(0, 2, args.grid), np.linspace(0, 4, args.grid)
    return [
        {"hp": float(hp), "hd": float(hd), "n_stab": theory.critical_length(float(hp), float(hd), args.n_max).n_stab}
        for hp in hps
        for hd in hds
    ]


def figure(command: str, rows: list[dict[str, Any]], path: str, n_max: int) -> None:
    plt = figures.pyplot()

    fig, ax = plt.subplots(figsize=(5, 4))
    if command == "sigma-min":
        for hp in sorted({r["hp"] for r in rows}):
            sel = [r for r in rows if r["hp"] == hp]
            ax.loglog([r["N"] for r in sel], [r["sigma_min"] for r in sel], "o-", label=f"hp = {hp:g}")
        Ns = np.array(sorted({r["N"] for r in rows}), dtype=float)
        ax.loglog(Ns, 1 / Ns**2, "k:", label="1/N²")
        ax.loglog(Ns, 1 / Ns, "k--", label="1/N")
        ax.set(xlabel="N", ylabel="σ_min((B + hp|B|) R Bᵀ)")
    elif command == "bound":
        for key, style in (("paper_bound", "--"), ("exact_worst_gain", "o-")):
            ax.loglog([r["N"] for r in rows], [r[key] for r in rows], style, label=key.replace("_", " "))
        ax.set(xlabel="N", ylabel="sup max_t H(t) for ||d||₂ = 1 [J]")
    elif command == "stability-map":
        hp = np.array([r["hp"] for r in rows])
        hd = np.array([r["hd"] for r in rows])
        n = np.array([n_max + 1 if r["n_stab"] is None else r["n_stab"] for r in rows], dtype=float)
        sc = ax.scatter(hp, hd, c=np.minimum(n, 11), cmap="rainbow_r", marker="s", s=30)
        fig.colorbar(sc, label="N_stab (11 = more than 10)")
        ax.plot([0, 1, 2], [0, 1, 1], "r-", label="hd = hp, hd < 1")
        ax.set(xlabel="hp", ylabel="hd")
    elif command == "critical-length":
        for hp in sorted({r["hp"] for r in rows}):
            sel = [r for r in rows if r["hp"] == hp]
            lengths = [n_max + 1 if r["n_stab"] is None else r["n_stab"] for r in sel]
            ax.plot([r["hd"] for r in sel], lengths, "o-", label=f"hp = {hp:g}")
        ax.axhline(n_max + 1, color="k", linestyle=":", label=f"stable up to n_max = {n_max}")
        ax.set(xlabel="hd", ylabel="N_stab")
    elif command == "step":
        for hp, hd, model, dt in sorted({(r["hp"], r["hd"], r["model"], r["dt"]) for r in rows}):
            sel = [r for r in rows if (r["hp"], r["hd"], r["model"], r["dt"]) == (hp, hd, model, dt) and r["stable"]]
            label = f"hp = {hp:g}, hd = {hd:g}, {model}, dt = {dt:g}"
            ax.loglog([r["N"] for r in sel], [r["total_error"] for r in sel], "o-", label=label)
        ax.set(xlabel="N", ylabel="total error Σ∫ Δ² + (v − v₀)² dt")
    elif command == "margin":
        ax.loglog([r["N"] for r in rows], [r["margin"] for r in rows], "o-", label="-max Re λ")
        ax.set(xlabel="N", ylabel="stability margin [1/s]")
    else:
        for key in ("hinf", "h2"):
            ax.loglog([r["N"] for r in rows], [r[key] for r in rows], "o-", label=key)
        ax.set(xlabel="N", ylabel="norm from d to Δ")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="theory.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "command",
        choices=("sigma-min", "bound", "stability-map", "critical-length", "hinf", "step", "claims", "margin", "string", "validation"),
    )
    parser.add_argument("--N", type=ints, default=None, help=f"string lengths (default {','.join(map(str, DEFAULT_N))}; string: none)")
    parser.add_argument("--hp", type=floats, default=[0.0, 0.5])
    parser.add_argument("--hd", type=floats, default=[0.0])
    parser.add_argument("--n-max", type=int, default=30, help="longest string scanned for N_stab")
    parser.add_argument("--grid", type=int, default=21, help="stability-map: points per axis")
    parser.add_argument("--model", choices=(*Model, "both"), default="both", help="step: the continuous-time or the sampled-data loop")
    parser.add_argument("--dt", type=floats, default=[0.1], help="step: the sampling period(s) [s], in (0, 10]; claims: the first")
    parser.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD, help="step, claims: convergence threshold [m, m/s]")
    parser.add_argument(
        "--law",
        default=DEFAULT_LAW,
        help="margin, string, critical-length: the control law (as spawn_platoon.py takes it; margin: the first --hp --hd)",
    )
    parser.add_argument("--dynamics", default=DEFAULT_DYNAMICS, help="margin, string, critical-length: the vehicle model")
    parser.add_argument(
        "--topology", default=None, help="margin, string, critical-length: whom each vehicle reads (default: the law's own)"
    )
    parser.add_argument("--delay", type=float, default=0.0, help="string: the communication delay on what a vehicle receives [s]")
    parser.add_argument("--h-min", action="store_true", help="string: also the smallest string-stable time headway h of the law")
    parser.add_argument("--write", default=None, metavar="PAGE", help="validation: replace the table between its markers in this file")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument("--png", default=None, help="also write a figure")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.N is None and args.command != "string":  # string: Gamma alone, unless lengths are asked for
        args.N = DEFAULT_N
    if any(n < 1 for n in args.N or []):
        parser.error("argument --N: every N must be >= 1")
    limit, cost = MAX_N.get(args.command, (math.inf, ""))
    if max(args.N or [0]) > limit:
        parser.error(f"argument --N: {args.command} is computed for N <= {limit} here (its cost grows as {cost}), got {max(args.N)}")
    if not all(math.isfinite(dt) and 0 < dt <= 10 for dt in args.dt):
        parser.error(f"argument --dt: every dt must be in (0, 10] s, got {args.dt}")
    if not (math.isfinite(args.threshold) and args.threshold > 0):
        parser.error(f"argument --threshold: must be > 0, got {args.threshold}")
    if not 1 <= args.n_max <= 500:
        parser.error("argument --n-max: must be in 1..500")
    if not 2 <= args.grid <= 201:
        parser.error("argument --grid: must be in 2..201 points per axis")
    if args.png is not None and args.command == "claims":
        parser.error("argument --png: claims has no figure (its verdicts are a table; the figures are sweep.py --preset paper's)")
    if args.png is not None and args.command == "critical-length" and args.law != DEFAULT_LAW:
        parser.error("argument --png: critical-length's figure is the paper's law's N_stab against hd; another law's is a table")
    if args.png is not None and args.command in ("string", "validation"):
        parser.error(f"argument --png: {args.command} has no figure (its result is a table)")
    if args.command == "validation":
        return write_validation(parser, args)
    if args.png is not None:
        try:
            check_output_file("png", args.png)
        except ParameterError as error:
            parser.error(f"argument --png: {error}")
    try:
        if parse_dynamics(args.dynamics).limited:  # the theory is of the linear loop; a limit is a run's nonlinearity
            raise ParameterError("dynamics", "the theory is of the linear loop: leave accel_min and accel_max to the runs")
        command = {
            "sigma-min": sigma_rows,
            "bound": bound_rows,
            "hinf": hinf_rows,
            "critical-length": critical_rows,
            "stability-map": stability_map,
            "step": step_rows,
            "claims": claims_rows,
            "margin": margin_rows,
            "string": string_rows,
        }
        rows = command[args.command](args)
    except ParameterError as error:
        parser.error(f"argument --{error.name}: {error.reason}")
    except (ArpackNoConvergence, np.linalg.LinAlgError, ValueError, RuntimeError) as error:
        # extreme asymmetries: the eigensolver does not converge, a factor is singular, |hd| = 1 has no scaling matrix
        parser.error(f"argument --hp/--hd: the theory cannot be computed for these --hp, --hd and --N ({error})")
    if args.json and args.command == "margin":
        spec = {"law": args.law, "dynamics": args.dynamics, "topology": args.topology}
        print(json.dumps({**spec, "margins": rows, "fit": margin_fit(rows)}, indent=1))
    elif args.json:
        print(json.dumps(rows, indent=1))
    elif args.command == "claims":  # sentences, not numbers: a Markdown table
        print("| " + " | ".join(rows[0]) + " |\n|" + "---|" * len(rows[0]))
        for row in rows:
            print("| " + " | ".join("" if v is None else str(v) for v in row.values()) + " |")
    else:
        keys: list[str] = []
        for row in rows:
            if list(row) != keys:  # Gamma's row, then the head-to-tail ones: a header for each kind
                keys = list(row)
                print("  ".join(f"{k:>16}" for k in keys))
            print("  ".join(f"{v:>16.6g}" if isinstance(v, float) else f"{v!s:>16}" for v in row.values()))
        if args.command == "margin" and (fit := margin_fit(rows)) is not None:
            low, high = (f"{bound:.2f}" if bound is not None else "?" for bound in fit["interval"])
            print(f"margin ~ {fit['coefficient']:.3g} N^{fit['exponent']:.2f} (exponent in [{low}, {high}], {fit['points']} lengths)")
        if args.command == "bound" and not all(r["bound_holds"] for r in rows):
            print("NOTE: the paper's bound does NOT hold where bound_holds is False (exact worst case from the Gramian).")
    if args.png:
        try:
            figure(args.command, rows, args.png, args.n_max)
        except OSError as error:
            parser.error(f"argument --png: cannot write {args.png}: {error.strerror or error}")
    return 0


if __name__ == "__main__":
    exit_with(main)
