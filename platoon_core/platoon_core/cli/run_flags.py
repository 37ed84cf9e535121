"""The command-line flags that define a run, shared by spawn_platoon.py, simulate.py and the sweeps.

Every script parses the same flags into a :class:`~platoon_core.run.config.RunConfig` through
:func:`config_from_args`, records the same ``PlatoonConfig`` and so produces bags that every analysis tool
reads alike. The checks are :meth:`RunConfig.create`'s; this module only maps flags onto it.
"""

from __future__ import annotations

import argparse
from typing import Any

from platoon_core.common import run_rules
from platoon_core.common.errors import ParameterError
from platoon_core.common.run_rules import Mode, run_vehicles
from platoon_core.graph.streams import DEFAULT_WINDOW
from platoon_core.model.dynamics import DEFAULT_DYNAMICS, DYNAMICS
from platoon_core.model.fallback import DEFAULT_AFTER
from platoon_core.model.laws import DEFAULT_LAW, LAWS
from platoon_core.model.links import LINK_MODELS, PERFECT
from platoon_core.model.params import PlatoonParams, read_params_file
from platoon_core.model.sensors import EXACT
from platoon_core.model.topologies import TOPOLOGIES
from platoon_core.run.config import RunConfig
from platoon_core.scenarios import DISTURBANCE_KINDS, LEADER_KINDS


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags that define a run (model, scenario, timing, output)."""
    model = parser.add_argument_group("model")
    model.add_argument("--N", type=int, default=None, help="number of vehicles (>= 1; default 30)")
    model.add_argument("--hp", type=float, default=None, help="velocity asymmetry h_p (default 0)")
    model.add_argument("--hd", type=float, default=None, help="position asymmetry h_Delta (default 0)")
    for name, text in (
        ("r", "velocity coupling r_i [N s/m]"),
        ("a", "position coupling a_i [N/m]"),
        ("m", "mass m_i [kg]"),
        ("spacing", "desired spacing delta_ref_i [m]"),
    ):
        model.add_argument(f"--{name}", type=str, default=None, help=f"{text}: a scalar or a comma list of N values")
    model.add_argument(
        "--params",
        type=str,
        default=None,
        metavar="FILE.yaml",
        help="YAML file with any of N, hp, hd, r, a, m, spacing, law, dynamics, topology (flags override it)",
    )
    model.add_argument(
        "--law",
        default=None,
        help=f"control law: {', '.join(LAWS)} (kind:key=value,...; default {DEFAULT_LAW}, whose gains are --hp --hd --r --a)",
    )
    model.add_argument(
        "--dynamics",
        default=None,
        help=f"vehicle model: {', '.join(DYNAMICS)} (default {DEFAULT_DYNAMICS}); each takes actuator limits accel_min, accel_max [m/s^2]",
    )
    model.add_argument(
        "--topology",
        default=None,
        help=f"whom each vehicle reads: {', '.join(TOPOLOGIES)} or FILE.yaml (each vehicle's neighbours), where the law runs on "
        "several (default: the law's own)",
    )
    scenario = parser.add_argument_group("scenario")
    scenario.add_argument(
        "--leader",
        default="step:speed=1",
        help=f"leader profile: {', '.join(LEADER_KINDS)}, or bag:RUN_DIR (a recorded run's leader; default step:speed=1)",
    )
    scenario.add_argument(
        "--disturbance",
        default="none",
        help=f"{', '.join(DISTURBANCE_KINDS)}, or bag:RUN_DIR (a recorded run's disturbances; default none)",
    )
    scenario.add_argument("--seed", type=int, default=0, help="seed of every random choice (default 0)")
    scenario.add_argument(
        "--on-collision",
        choices=run_rules.ON_COLLISION,
        default="continue",
        help="when a vehicle's gap to the one ahead reaches 0: go on (the default; the analysis names it) or stop there",
    )
    scenario.add_argument(
        "--manoeuvre",
        action="append",
        default=None,
        metavar="SPEC",
        help="a change of the platoon while it runs, repeatable: cut-in:at=T,ahead-of=I,gap=G (a vehicle enters G m ahead of "
        "vehicle I), leave:vehicle=I,at=T, join:at=T,gap=G (a vehicle enters G m behind the last); entering vehicles are "
        "numbered N+1, N+2, ... (reference engine)",
    )
    timing = parser.add_argument_group("timing")
    timing.add_argument("--mode", default=Mode.LOCKSTEP.value, help="lockstep (deterministic, default) or realtime")
    timing.add_argument("--dt", type=float, default=0.05, help="control period [s] (default 0.05)")
    timing.add_argument("--duration", type=float, default=30.0, help="simulated time [s] (default 30)")
    timing.add_argument(
        "--delay-steps",
        type=int,
        default=0,
        metavar="K",
        help="lockstep: what a law receives over the link at step k is what was published for step k - K (default 0)",
    )
    timing.add_argument(
        "--link",
        action="append",
        default=None,
        metavar="MODEL",
        help=f"loss on the links, seeded: {', '.join(LINK_MODELS)} (iid:p=0.1, ge:p=0.01,r=0.2,loss_good=0,loss_bad=1), for "
        "every link or, with from=J and/or to=I, the links from vehicle J (0: the leader) to vehicle I; repeatable, the "
        "last that names a link wins (default none)",
    )
    timing.add_argument(
        "--sensor-noise",
        default=EXACT,
        metavar="MODEL",
        help="how a radar errs on the position and speed of the vehicles next to it, seeded: none (the default) or "
        "gauss:position=0.1,speed=0.05 (standard deviations [m, m/s])",
    )
    timing.add_argument(
        "--fallback",
        default="",
        metavar="LAW",
        help="a law that reads only what a vehicle senses (e.g. acc), which a vehicle drives by while the oldest sample "
        "it holds over a link is older than --fallback-after (default none)",
    )
    timing.add_argument(
        "--fallback-after",
        type=float,
        default=DEFAULT_AFTER,
        metavar="SECONDS",
        help=f"the age of a sample beyond which a vehicle falls back (default {DEFAULT_AFTER:g})",
    )
    output = parser.add_argument_group("output")
    output.add_argument("--out", default="runs", help="directory that receives the run's bag (default runs/)")
    output.add_argument("--name", default=None, help="run name, the bag directory's name (default: a time stamp)")


def _per_vehicle(name: str, text: str | None) -> float | list[float] | None:
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError as error:
        raise ParameterError(name, f"must be a number or a comma list of numbers, got {text!r}") from error
    return values[0] if len(values) == 1 else values


#: The params file's keys beyond the model's parameters: the plug-ins, written as their flags are (an example each).
PLUGIN_KEYS = {"law": "acc:h=1.2,lambda=0.5", "dynamics": "lag:tau=0.5", "topology": "pf"}


def config_from_args(args: argparse.Namespace, **fields: Any) -> RunConfig:
    """The run the flags describe, checked and runnable; a :class:`ParameterError` names the flag (``--delay-ms``).

    ``fields`` sets fields that have flags of their own elsewhere (window, delay_ms, loss, run_id).
    """
    try:
        if args.N is not None:
            run_vehicles(args.N)  # before any per-vehicle array is made
        overrides = {
            "N": args.N,
            "hp": args.hp,
            "hd": args.hd,
            **{n: _per_vehicle(n, getattr(args, n)) for n in ("r", "a", "m", "spacing")},
        }
        plugins = {key: getattr(args, key, None) for key in PLUGIN_KEYS}  # None: not given on the command line
        if args.params:
            data = read_params_file(args.params)
            for key in PLUGIN_KEYS:
                if key in data:
                    written = data.pop(key)
                    if not isinstance(written, str):
                        raise ParameterError("params", f"{args.params}: {key} must be written as its flag is, such as {PLUGIN_KEYS[key]!r}")
                    plugins[key] = plugins[key] or written  # the flag overrides the file
            params = PlatoonParams.from_file_data(args.params, data, **overrides)
        else:
            params = PlatoonParams.create(**{"N": 30, **{k: v for k, v in overrides.items() if v is not None}})
        config = RunConfig.create(
            params,
            leader=args.leader,
            disturbance=args.disturbance,
            mode=args.mode,
            dt=args.dt,
            duration=args.duration,
            seed=args.seed,
            name=args.name,
            law=plugins["law"] or DEFAULT_LAW,
            dynamics=plugins["dynamics"] or DEFAULT_DYNAMICS,
            topology=plugins["topology"],
            delay_steps=getattr(args, "delay_steps", 0),
            link=getattr(args, "link", None) or PERFECT,
            sensor_noise=getattr(args, "sensor_noise", EXACT),
            fallback=getattr(args, "fallback", ""),
            fallback_after=getattr(args, "fallback_after", DEFAULT_AFTER),
            on_collision=getattr(args, "on_collision", "continue"),
            manoeuvres=getattr(args, "manoeuvre", None) or (),
            **{"window": DEFAULT_WINDOW, **fields},
        )
        config.check_runnable(getattr(args, "out", None))
    except ParameterError as error:
        raise ParameterError(error.name.replace("_", "-"), error.reason) from error
    return config
