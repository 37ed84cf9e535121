"""The rules of a run's fields, once: the mode and status enums, the exit codes, each field's range, the size limits.

:class:`platoon_core.run.config.RunConfig` checks a whole run with these; a vehicle node checks its own parameters
with the same functions (``platoon_core.protocol.vehicle_stepper``), and the scenarios that replay a recorded run check
the fields they read (``platoon_core.scenarios.recorded``). Each raises a :class:`ParameterError` naming the field.
"""

from __future__ import annotations

import enum
import math
import os
import re
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from platoon_core.common.errors import ParameterError


class Mode(enum.StrEnum):
    """How a run keeps time: lockstep (deterministic, flow-controlled) or realtime (the wall clock)."""

    LOCKSTEP = "lockstep"
    REALTIME = "realtime"


class Status(enum.StrEnum):
    """How a run ended (``custom_data.status`` of its bag); :attr:`exit_code` is what the launcher exits with."""

    COMPLETED = "completed"
    INTERRUPTED = "interrupted"
    DIVERGED = "diverged"
    COLLIDED = "collided"  # a vehicle reached the one ahead, and the run was asked to stop there (--on-collision stop)
    VEHICLE_LOST = "vehicle_lost"
    SUPERVISOR_LOST = "supervisor_lost"  # the launcher found it dead (platoon_core.bag.salvage), or it was stopped while the run went on
    LAUNCHER_LOST = "launcher_lost"
    DISK_FULL = "disk_full"
    REFUSED = "refused"  # another platoon already runs in this namespace and domain: nothing is kept
    ERROR = "error"

    @property
    def exit_code(self) -> int:
        return _EXIT_CODES[self]

    @property
    def meaning(self) -> str:
        """What the status says of the run, for the reference pages."""
        return _MEANINGS[self]


_EXIT_CODES = {
    Status.COMPLETED: 0,
    Status.INTERRUPTED: 130,  # 128 + SIGINT, as a shell reports a process a signal ended
    Status.DIVERGED: 3,
    Status.COLLIDED: 8,
    Status.VEHICLE_LOST: 4,
    Status.SUPERVISOR_LOST: 5,
    Status.LAUNCHER_LOST: 6,
    Status.DISK_FULL: 7,
    Status.REFUSED: 2,
    Status.ERROR: 1,
}

_MEANINGS = {
    Status.COMPLETED: "every vehicle reached the last step; the bag holds the whole run",
    Status.INTERRUPTED: "Ctrl-C or SIGTERM stopped the run; the bag holds the steps recorded until then",
    Status.DIVERGED: "a vehicle's position left the leader's by 10¹² m or became non-finite (unstable settings); the bag ends there",
    Status.COLLIDED: "a vehicle's gap to the one ahead reached 0 in a run started with --on-collision stop; the bag ends at that step",
    Status.VEHICLE_LOST: "a vehicle published no step for --liveness-timeout, or its process ended",
    Status.SUPERVISOR_LOST: "the supervisor (the recorder) died or was stopped; the launcher salvaged its bag",
    Status.LAUNCHER_LOST: "the process that started the supervisor (spawn_platoon.py) is gone; the supervisor finished the bag",
    Status.DISK_FULL: "the disk filled up; the recorder stopped the run while the bag could still be finished",
    Status.REFUSED: "another platoon already runs in this namespace and domain; nothing was started or kept",
    Status.ERROR: "an unexpected error; the message says which",
}

#: The status of a bag whose recorder has not closed it (a run in progress, or one that was killed).
RECORDING = "recording"

#: Memory a run needs per vehicle-step: the reference's trajectory and bag records, and what analysis reads back.
MEMORY_PER_VEHICLE_STEP = 160
#: Disk a bag needs per vehicle-step (measured: 82 bytes for N = 20 under the worst case, zstd chunks).
DISK_PER_VEHICLE_STEP = 100
#: Free space below which a recorder stops a run (disk_full) rather than fill the disk: room to finish the file
#: (four of the bag's 256 KiB chunks in flight and 1 MiB for its summary). A run must fit above it to be started.
LOW_SPACE = 4 * 256 * 1024 + (1 << 20)
#: A run's bag has 2N + 5 topics, and an MCAP file at most 65 535 channels; 10 000 vehicles leave a wide margin.
MAX_RUN_VEHICLES = 10_000
#: Steps of one run: far beyond any memory, and still an exact integer in a float64.
MAX_STEPS = 1e12
#: The seed is recorded as a uint64, and numpy's generators take any seed below this.
SEED_LIMIT = 2**64
#: The longest control period [s].
MAX_DT = 10.0
#: The largest flow-control window [steps].
MAX_WINDOW = 10_000
#: The longest lockstep communication delay [steps]: each vehicle keeps that many steps of its neighbours' states.
MAX_DELAY_STEPS = 10_000
#: A run ID: what every message of the run carries (``--run-id``; by default 12 hex digits of a UUID).
RUN_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")
#: The largest ROS domain ID: the RTPS port mapping puts domain d on UDP ports from 7400 + 250 d on, past 65535 above 232.
MAX_DOMAIN_ID = 232
#: How ROS_DOMAIN_ID is written: decimal digits without a leading zero (rcl reads ``010`` as octal 8 and ``0x10`` as 16).
_DOMAIN_ID_TEXT = re.compile(r"0|[1-9][0-9]*")


def file_size(size: float) -> str:
    """A size as rosbag2 prints it (``format_file_size``): in the largest binary unit up to TiB it fills, bytes
    without decimals and the others with one (512 B, 1.5 KiB, 3.0 MiB)."""
    units = ("B", "KiB", "MiB", "GiB", "TiB")
    index = 0
    while size >= 1024 and index < len(units) - 1:
        size /= 1024
        index += 1
    return f"{size:.0f} B" if index == 0 else f"{size:.1f} {units[index]}"


def available_memory() -> int:
    """MemAvailable of /proc/meminfo [bytes] (what can be allocated without swapping)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 2**62


def finite(name: str, value: Any, low: float = -math.inf, low_open: bool = False) -> float:
    """``value`` as a float, finite and >= ``low`` (> ``low`` with ``low_open``)."""
    try:
        number = float(value)
    except (TypeError, ValueError) as error:
        raise ParameterError(name, f"must be a finite number, got {value!r}") from error
    above = number > low if low_open else number >= low
    if not (math.isfinite(number) and above):
        bound = "" if low == -math.inf else f" and {'>' if low_open else '>='} {low:g}"
        raise ParameterError(name, f"must be finite{bound}, got {value!r}")
    return number


def integer(name: str, value: Any, low: int, high: float) -> int:
    """``value`` as an int in ``low..high`` (a bool is not one)."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ParameterError(name, f"must be an integer in {low}..{high:.0f}, got {value!r}")
    return int(value)


def domain_id(value: Any, name: str = "domain-id") -> int:
    """A ROS domain ID, 0..MAX_DOMAIN_ID (``--domain-id``; ``name`` says where it came from)."""
    return integer(name, value, 0, MAX_DOMAIN_ID)


def domain_id_from_environment(environ: Mapping[str, str] | None = None) -> int:
    """The domain ``environ`` (default: this process's environment) gives ROS, by the rule of :func:`domain_id`.

    Unset or empty is domain 0, as rcl has it. Anything else must be a decimal domain ID: rcl itself would stop
    the node with an error for text and above 232, and take -1 for its "default" (domain 0) without a word.
    """
    text = (os.environ if environ is None else environ).get("ROS_DOMAIN_ID", "")
    if text == "":
        return 0
    if not _DOMAIN_ID_TEXT.fullmatch(text) or int(text) > MAX_DOMAIN_ID:
        raise ParameterError(
            "ROS_DOMAIN_ID", f"must be an integer in 0..{MAX_DOMAIN_ID} in decimal digits without a leading zero (or unset), got {text!r}"
        )
    return domain_id(int(text), "ROS_DOMAIN_ID")  # the flag's rule, which the text now passes


def mode(value: Any) -> Mode:
    if value not in tuple(Mode):
        raise ParameterError("mode", f"must be one of {', '.join(Mode)}, got {value!r}")
    return Mode(value)


def dt(value: Any) -> float:
    number = finite("dt", value, 0.0, low_open=True)
    if number > MAX_DT:
        raise ParameterError("dt", f"must be in (0, {MAX_DT:g}] s, got {value}")
    return number


def delay_steps(value: Any, mode: Mode) -> int:
    """The lockstep communication delay K (``--delay-steps``): realtime delays its emulated link by ``--delay-ms``."""
    steps = integer("delay_steps", value, 0, MAX_DELAY_STEPS)
    if steps and mode == Mode.REALTIME:
        raise ParameterError("delay_steps", f"is lockstep's communication delay (got {steps}); in realtime the link's delay is --delay-ms")
    return steps


#: What a run does when a vehicle's gap to the one ahead reaches 0 (``--on-collision``): go on (the vehicles are points
#: and pass through each other; the analysis names the collision) or stop there with the status ``collided``.
ON_COLLISION = ("continue", "stop")


def on_collision(value: Any) -> str:
    if value not in ON_COLLISION:
        raise ParameterError("on_collision", f"must be one of {', '.join(ON_COLLISION)}, got {value!r}")
    return str(value)


def collision_message(step: int, vehicle: int, dt: float, ahead: int | None = None) -> str:
    """How a run stopped at a collision says so (the reference engine and the supervisor alike); ``ahead``: the
    vehicle it reached (0: the leader), where a manoeuvre has changed who is ahead of whom (else vehicle - 1)."""
    ahead = vehicle - 1 if ahead is None else ahead
    reached = "the leader" if ahead == 0 else f"vehicle {ahead}"
    return f"vehicle {vehicle} reached {reached} (gap at or below 0) at step {step} (t = {step * dt:g} s); --on-collision stop"


def loss(value: Any) -> float:
    number = finite("loss", value, 0.0)
    if number >= 1:
        raise ParameterError("loss", f"must be in [0, 1), got {value}")
    return number


def seed(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < SEED_LIMIT:
        raise ParameterError("seed", f"must be in 0..2**64 - 1, got {value!r}")
    return int(value)


def run_vehicles(N: int) -> int:
    if N > MAX_RUN_VEHICLES:
        raise ParameterError("N", f"a run records 2N + 5 topics (an MCAP file holds 65535 at most): N <= {MAX_RUN_VEHICLES}, got {N}")
    return integer("N", N, 1, MAX_RUN_VEHICLES)


def num_steps(duration: float, period: float) -> int:
    """The steps of a run of ``duration`` at ``period`` (both checked), at least one."""
    if not duration / period <= MAX_STEPS:  # also inf, for a dt that underflows the division
        raise ParameterError("duration", f"--duration / --dt must be at most {MAX_STEPS:.0e} steps, got {duration / period:.3g}")
    return max(1, int(round(duration / period)))


def memory(N: int, steps: int, extra: int = 0) -> None:
    """Refuse a run of N vehicles over ``steps`` (plus ``extra`` bytes of tables) that cannot fit in memory."""
    needed = (steps + 1) * (N + 1) * MEMORY_PER_VEHICLE_STEP + extra
    if needed > 0.8 * available_memory():
        raise ParameterError(
            "duration",
            f"a run of N = {N} over {steps} steps needs about {file_size(needed)} of memory, and {file_size(available_memory())}"
            " is available; shorten --duration, raise --dt or lower --N",
        )


def disk(N: int, steps: int, out: str | Path) -> None:
    """Refuse a run whose bag cannot fit on the disk of ``out`` above the recorder's reserve; say the estimate."""
    target = Path(out)
    while not target.exists() and target != target.parent:
        target = target.parent
    usage = shutil.disk_usage(target)
    needed, free = (steps + 1) * (N + 1) * DISK_PER_VEHICLE_STEP, usage.free
    if usage.total > 0 and needed + LOW_SPACE > free:  # a pseudo file system (/proc) has no size: creating the directory fails
        raise ParameterError(
            "duration",
            f"the bag of N = {N} over {steps} steps needs about {file_size(needed)} and the recorder keeps {file_size(LOW_SPACE)} free"
            f" to finish it, and {target} has {file_size(free)} free",
        )
