"""A run's configuration: the command-line flags shared by spawn_platoon.py and simulate.py.

Both scripts parse the same flags into a :class:`RunConfig`, record the same
``PlatoonConfig`` and so produce bags that every analysis tool reads alike.
"""

from __future__ import annotations

import argparse
import enum
import math
import shutil
import uuid
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from platoon_core import __version__
from platoon_core.contract import DEFAULT_WINDOW, StreamContract
from platoon_core.params import FloatArray, ParameterError, PlatoonParams
from platoon_core.paths import check_name
from platoon_core.scenarios import (
    BAG,
    DISTURBANCE_KINDS,
    DisturbanceProfile,
    LeaderProfile,
    Spec,
    check_recorded,
    parse_disturbance,
    parse_leader,
    parse_spec,
)
from platoon_core.simulate import initial_state


class Mode(enum.StrEnum):
    """How a run keeps time: lockstep (deterministic, flow-controlled) or realtime (the wall clock)."""

    LOCKSTEP = "lockstep"
    REALTIME = "realtime"


MODES = tuple(Mode)


#: How a run ended (``custom_data.status`` of its bag) and the exit code that says so.
EXIT = {
    "completed": 0,
    "interrupted": 130,
    "diverged": 3,
    "vehicle_lost": 4,
    "supervisor_lost": 5,  # set by the launcher when it finds the supervisor dead (see platoon_core.salvage)
    "launcher_lost": 6,
    "disk_full": 7,
    "refused": 2,  # another platoon already runs in this namespace and domain: nothing is kept
    "error": 1,
}


#: Memory a run needs per vehicle-step: the reference's trajectory and bag records, and what analysis reads back.
MEMORY_PER_VEHICLE_STEP = 160
#: Disk a bag needs per vehicle-step (measured: 82 bytes for N = 20 under the worst case, zstd chunks).
DISK_PER_VEHICLE_STEP = 100
#: A run's bag has 2N + 5 topics, and an MCAP file at most 65 535 channels; 10 000 vehicles leave a wide margin.
MAX_RUN_VEHICLES = 10_000
#: Steps of one run: far beyond any memory, and still an exact integer in a float64.
MAX_STEPS = 1e12
#: The seed is recorded as a uint64, and numpy's generators take any seed below this.
SEED_LIMIT = 2**64


def _gib(size: float) -> str:
    return f"{size / 2**30:.3g} GiB"


def available_memory() -> int:
    """MemAvailable of /proc/meminfo [bytes] (what can be allocated without swapping)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 2**62


def check_run_vehicles(N: int) -> None:
    if N > MAX_RUN_VEHICLES:
        raise ParameterError("N", f"a run records 2N + 5 topics (an MCAP file holds 65535 at most): N <= {MAX_RUN_VEHICLES}, got {N}")


def check_size(N: int, num_steps: int, disturbance: Spec, dt: float, out: str | Path | None) -> None:
    """Refuse, before any work, a run that cannot fit in memory or on the disk of ``out``; say the estimate."""
    check_run_vehicles(N)
    vehicle_steps = (num_steps + 1) * (N + 1)
    memory = vehicle_steps * MEMORY_PER_VEHICLE_STEP
    if disturbance.kind == "gramian-worst":  # the lifted map: 2N x N per step of its horizon
        tf = disturbance.options["tf"]
        steps = num_steps if tf <= 0 else max(1, round(tf / dt))
        memory += 2 * steps * 2 * N * N * 8
    if memory > 0.8 * available_memory():
        raise ParameterError(
            "duration",
            f"a run of N = {N} over {num_steps} steps needs about {_gib(memory)} of memory, and {_gib(available_memory())}"
            " is available; shorten --duration, raise --dt or lower --N",
        )
    if out is not None:
        target = Path(out)
        while not target.exists() and target != target.parent:
            target = target.parent
        usage = shutil.disk_usage(target)
        disk, free = vehicle_steps * DISK_PER_VEHICLE_STEP, usage.free
        if usage.total > 0 and disk > free:  # a pseudo file system (/proc) has no size: creating the directory fails
            raise ParameterError(
                "duration", f"the bag of N = {N} over {num_steps} steps needs about {_gib(disk)}, and {target} has {_gib(free)} free"
            )


def _float_list(text: str) -> float | list[float]:
    values = [float(v) for v in text.split(",")]
    return values[0] if len(values) == 1 else values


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
        help="YAML file with any of N, hp, hd, r, a, m, spacing (flags override it)",
    )
    scenario = parser.add_argument_group("scenario")
    scenario.add_argument(
        "--leader",
        default="step:speed=1",
        help="leader profile: constant, step, ramp, sine, brake, or bag:RUN_DIR (a recorded run's leader; default step:speed=1)",
    )
    scenario.add_argument(
        "--disturbance",
        default="none",
        help="none, pulse, impulse, step, sine, noise, worst, gramian-worst, or bag:RUN_DIR (a recorded run's disturbances; default none)",
    )
    scenario.add_argument("--seed", type=int, default=0, help="seed of every random choice (default 0)")
    timing = parser.add_argument_group("timing")
    timing.add_argument("--mode", default=Mode.LOCKSTEP.value, help="lockstep (deterministic, default) or realtime")
    timing.add_argument("--dt", type=float, default=0.05, help="control period [s] (default 0.05)")
    timing.add_argument("--duration", type=float, default=30.0, help="simulated time [s] (default 30)")
    output = parser.add_argument_group("output")
    output.add_argument("--out", default="runs", help="directory that receives the run's bag (default runs/)")
    output.add_argument("--name", default=None, help="run name, the bag directory's name (default: a time stamp)")


@dataclass(frozen=True)
class RunConfig:
    """Everything a run is made of; ``to_message_fields`` is what gets recorded."""

    params: PlatoonParams
    leader: LeaderProfile
    disturbance: DisturbanceProfile
    mode: str
    dt: float
    duration: float
    num_steps: int
    seed: int
    run_id: str
    name: str
    window: int = DEFAULT_WINDOW
    delay_ms: float = 0.0
    loss: float = 0.0

    def to_message_fields(self) -> dict[str, Any]:
        """Field values of platoon_msgs/PlatoonConfig (header excluded)."""
        p = self.params
        return {
            "run_id": self.run_id,
            "software_version": f"platoon {__version__}",
            "num_vehicles": p.N,
            "hp": p.hp,
            "hd": p.hd,
            "r": p.r.tolist(),
            "a": p.a.tolist(),
            "m": p.m.tolist(),
            "spacing": p.spacing.tolist(),
            "mode": self.mode,
            "dt": self.dt,
            "duration": self.duration,
            "num_steps": self.num_steps,
            "leader": str(self.leader.spec),
            "disturbance": str(self.disturbance.spec),
            "seed": self.seed,
            "window": self.window,
            "delay_ms": self.delay_ms,
            "loss": self.loss,
        }

    @classmethod
    def from_message_fields(cls, fields: dict[str, Any], name: str = "") -> RunConfig:
        """Rebuild a run from a recorded config (the bag is self-describing)."""
        params = PlatoonParams.create(
            int(fields["num_vehicles"]),
            fields["hp"],
            fields["hd"],
            np.asarray(fields["r"]),
            np.asarray(fields["a"]),
            np.asarray(fields["m"]),
            np.asarray(fields["spacing"]),
            warn=False,
        )
        steps = int(fields["num_steps"])
        return cls(
            params=params,
            leader=parse_leader(fields["leader"]),
            disturbance=parse_disturbance(fields["disturbance"], params, float(fields["dt"]), steps, int(fields["seed"])),
            mode=fields["mode"],
            dt=float(fields["dt"]),
            duration=float(fields["duration"]),
            num_steps=steps,
            seed=int(fields["seed"]),
            run_id=fields["run_id"],
            name=name,
            window=int(fields["window"]),
            delay_ms=float(fields["delay_ms"]),
            loss=float(fields["loss"]),
        )

    @property
    def contract(self) -> StreamContract:
        """Flow-control window, disturbance horizon and history depths of this run's stream topics."""
        return StreamContract(self.params.N, self.window, realtime_dt=self.dt if self.mode == Mode.REALTIME else None)

    def disturbance_blocks(self) -> list[tuple[int, int]]:
        """The (first, end) blocks of steps whose disturbances the supervisor publishes together (lockstep)."""
        blocks, first, K = [], 0, self.num_steps
        while first < K:
            end = self.contract.disturbance_block(first, K, self.disturbance.state_dependent)
            blocks.append((first, end))
            first = end
        return blocks

    def initial_state(self) -> tuple[FloatArray, FloatArray]:
        return initial_state(self.params, self.leader)


def _per_vehicle(name: str, text: str | None) -> float | list[float] | None:
    if text is None:
        return None
    try:
        return _float_list(text)
    except ValueError as error:
        raise ParameterError(name, f"must be a number or a comma list of numbers, got {text!r}") from error


def config_from_args(args: argparse.Namespace, **fields: Any) -> RunConfig:
    """Check every flag; raise :class:`ParameterError` naming the bad one. ``fields`` sets other fields (the window)."""
    if args.N is not None:
        check_run_vehicles(args.N)  # before any per-vehicle array is made
    overrides = {"N": args.N, "hp": args.hp, "hd": args.hd, **{n: _per_vehicle(n, getattr(args, n)) for n in ("r", "a", "m", "spacing")}}
    if args.params:
        params = PlatoonParams.from_yaml(args.params, **overrides)
    else:
        params = PlatoonParams.create(**{"N": 30, **{k: v for k, v in overrides.items() if v is not None}})
    if args.mode not in MODES:
        raise ParameterError("mode", f"must be one of {', '.join(MODES)}, got {args.mode!r}")
    if not (math.isfinite(args.dt) and 0 < args.dt <= 10):
        raise ParameterError("dt", f"must be in (0, 10] s, got {args.dt}")
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ParameterError("duration", f"must be > 0 s, got {args.duration}")
    if not 0 <= args.seed < SEED_LIMIT:
        raise ParameterError("seed", f"must be in 0..2**64 - 1, got {args.seed}")
    if not args.duration / args.dt <= MAX_STEPS:  # also inf, for a dt that underflows the division
        raise ParameterError("duration", f"--duration / --dt must be at most {MAX_STEPS:.0e} steps, got {args.duration / args.dt:.3g}")
    num_steps = max(1, int(round(args.duration / args.dt)))
    # the spec alone (checked, nothing built): a worst case's own tables are what check_size estimates
    check_size(params.N, num_steps, parse_spec("disturbance", args.disturbance, DISTURBANCE_KINDS), args.dt, getattr(args, "out", None))
    leader = parse_leader(args.leader)
    if leader.spec.kind == BAG:
        check_recorded("leader", leader.spec.source, args.dt, num_steps)
    disturbance = parse_disturbance(args.disturbance, params, args.dt, num_steps, args.seed)
    if disturbance.spec.kind == BAG:
        check_recorded("disturbance", disturbance.spec.source, args.dt, num_steps, params.N)
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    name = args.name or f"{stamp}-N{params.N}-hp{params.hp:g}-hd{params.hd:g}"
    check_name(name)
    return RunConfig(
        params=params,
        leader=leader,
        disturbance=disturbance,
        mode=args.mode,
        dt=args.dt,
        duration=args.duration,
        num_steps=num_steps,
        seed=args.seed,
        run_id=uuid.uuid4().hex[:12],
        name=name,
        **fields,
    )


#: A run of equal forces on one vehicle: vehicle (1-based), first and last step, force.
SEGMENT_DTYPE = np.dtype([("index", "<u4"), ("step", "<u8"), ("last_step", "<u8"), ("force", "<f8")])


def segment_array(forces: FloatArray, first_step: int) -> np.ndarray:
    """Run-length encode a (steps, N) block of forces into SEGMENT_DTYPE records, vehicle by vehicle, in one pass."""
    steps, N = forces.shape
    if steps == 0 or N == 0:
        return np.zeros(0, dtype=SEGMENT_DTYPE)
    begins = np.ones((N, steps), dtype=bool)
    with np.errstate(invalid="ignore"):  # inf - inf: a change, as NaN is
        begins[:, 1:] = (np.diff(forces, axis=0) != 0).T  # a new segment where the force changes
    vehicle, start = np.nonzero(begins)  # row-major: by vehicle, then in time
    end = np.full(start.size, steps - 1)
    same_vehicle = vehicle[1:] == vehicle[:-1]
    end[:-1][same_vehicle] = start[1:][same_vehicle] - 1
    segments = np.empty(start.size, dtype=SEGMENT_DTYPE)
    segments["index"], segments["force"] = vehicle + 1, forces[start, vehicle]
    segments["step"], segments["last_step"] = start + first_step, end + first_step
    return segments


def disturbance_segments(forces: FloatArray, first_step: int) -> list[tuple[int, int, int, float]]:
    """Run-length encode a (steps, N) block of forces into (vehicle, first, last, force) segments."""
    segments = segment_array(forces, first_step)
    return list(zip(segments["index"].tolist(), segments["step"].tolist(), segments["last_step"].tolist(), segments["force"].tolist()))
