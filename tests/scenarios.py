"""The scenario matrix the network and the protocol are tested on (ROS-free: the core's tests use it too)."""

from __future__ import annotations

import numpy as np

#: Five vehicles whose parameters all differ (r decreasing along the string, as the paper assumes).
HETEROGENEOUS = [
    *("--N", "5", "--hp", "0.4", "--hd", "0.1"),
    *("--r", "2,1.8,1.5,1.5,1", "--a", "1,2,1.5,1,0.5"),
    *("--m", "1,2,1.5,1,0.8", "--spacing", "5,6,5,7,6"),
]

#: dt and length of a matrix run: 150 steps, so that disturbances known in advance cross more than one horizon
#: (64 steps) and cover more segments than a window.
TIMING = ["--dt", "0.02", "--duration", "3"]
STEPS = 150

#: The recorded run that "bag:" cases are driven by (a reference run: a moving leader, noise on every vehicle).
SOURCE = "bag:{source}"
MOVING = "sine:speed=1,amplitude=0.5,frequency=0.3"
#: The flags of that recorded run.
SOURCE_FLAGS = [*HETEROGENEOUS, *TIMING, "--leader", MOVING, "--disturbance", "noise:vehicle=0,norm=1", "--seed", "3"]

#: (leader, disturbance): every leader kind with a non-trivial disturbance, every disturbance kind under a moving leader.
SCENARIOS = {
    "constant+pulse": ("constant:speed=2", "pulse:vehicle=2,force=1,start=0.2,width=0.5"),
    "step+impulse": ("step:speed=1,initial=0.5,time=0.5", "impulse:vehicle=4,impulse=0.5,time=0.3"),
    "ramp+step": ("ramp:accel=0.5,initial=1,start=0.5,end=1.5", "step:vehicle=3,force=-1,start=1"),
    "sine+sine-one": (MOVING, "sine:vehicle=2,amplitude=1,frequency=1"),
    "emergency+sine-all": ("emergency:speed=2,friction=0.2,time=0.5", "sine:vehicle=0,amplitude=0.5,frequency=2"),
    "bag+noise": (SOURCE, "noise:vehicle=0,norm=2"),
    "ramp+none": ("ramp:accel=1,initial=0,start=0,end=2", "none"),
    "sine+worst": (MOVING, "worst:tf=1.5,seeded=1"),  # the uniform start: test_platoon, test_bag_inputs
    "brake+gramian-worst": ("brake:speed=1,decel=1,time=1", "gramian-worst:tf=2"),
    "sine+bag": (MOVING, SOURCE),
}
#: Disturbances that change from step to step: these also run with one process per vehicle.
TIME_VARYING = ["sine+sine-one", "emergency+sine-all", "bag+noise", "sine+worst", "brake+gramian-worst", "sine+bag"]


def scenario_flags(case: str, source: object) -> list[str]:
    """--leader and --disturbance of a case, its "bag:" inputs read from the recorded run at ``source``."""
    leader, disturbance = (text.format(source=source) for text in SCENARIOS[case])
    return ["--leader", leader, "--disturbance", disturbance]


def heterogeneous(N: int) -> list[str]:
    """Parameters that differ from vehicle to vehicle (r decreasing along the string, as the paper assumes)."""
    i = np.arange(N)

    def listed(values: np.ndarray) -> str:
        return ",".join(f"{v:.4g}" for v in values)

    return [
        *("--N", str(N), "--hp", "0.4", "--hd", "0.1"),
        *("--r", listed(2.0 - i / N), "--a", listed(1.0 + 0.5 * np.sin(i))),
        *("--m", listed(1.0 + 0.5 * np.cos(i)), "--spacing", listed(5.0 + (i % 3))),
    ]


#: Every kind of manoeuvre, for a run of at least four vehicles 5 m apart of 60 steps of 0.1 s: a cut-in ahead of
#: vehicle 3 at step 20, vehicle 2 leaving at step 30 and a vehicle joining at step 40.
EVERY_KIND = ["cut-in:at=2,ahead-of=3,gap=2.5", "leave:at=3,vehicle=2", "join:at=4,gap=8"]


def manoeuvre_flags(texts: list[str]) -> list[str]:
    """The ``--manoeuvre`` flags of these specs."""
    return [flag for text in texts for flag in ("--manoeuvre", text)]


#: Five different vehicles under a moving leader and a disturbance on every vehicle, which every kind of manoeuvre
#: changes (60 steps of 0.1 s): the one that leaves feels the disturbance until it leaves, the ones that enter never.
MANOEUVRED = [
    *HETEROGENEOUS,
    *("--dt", "0.1", "--duration", "6", "--leader", MOVING, "--disturbance", "sine:vehicle=0,amplitude=0.3"),
    *manoeuvre_flags(EVERY_KIND),
]
