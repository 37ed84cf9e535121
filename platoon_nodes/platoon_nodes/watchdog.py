"""The supervisor's watch over a run: its launcher, its vehicles' publishers, its progress."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable

import numpy as np
from rclpy.node import Node

from platoon_core.common.run_rules import Status
from platoon_core.protocol.input_scheduler import InputScheduler, StallClock, another_key, stall_diagnosis
from platoon_nodes.diagnostics import Reports

#: How long the supervisor may go without its twice-a-second check before it counts itself as having been stopped,
#: where a SIGCONT says it was (SIGSTOP, SIGTSTP) [s]. Without one the gap was its executor held up (a call that
#: blocked, a starved machine: seen after kill -9 of a vehicle), and a vehicle lost after it is lost, not the
#: recorder's doing.
FROZEN_GAP = 2.0
#: How often the supervisor runs :meth:`Watchdog.check` [s].
CHECK_PERIOD = 0.5


class Watchdog:
    """Why a run must end now, if it must: checked twice a second by the supervisor."""

    def __init__(
        self,
        node: Node,
        scheduler: InputScheduler,
        state_topics: list[str],
        reports: Reports,
        unmatched: Callable[[], list[str]],
        startup_timeout: float,
        liveness_timeout: float,
    ) -> None:
        self.node = node
        self.scheduler = scheduler
        self.state_topics = state_topics
        self.reports = reports
        self.unmatched = unmatched
        self.clock = StallClock(startup_timeout, liveness_timeout, time.monotonic())
        self.parent = os.getppid()
        self.seen_publishers = np.zeros(len(state_topics), dtype=bool)
        self.last_check: float | None = None
        self.frozen: tuple[float, float] | None = None  # (when it resumed, for how long it was stopped) [s], monotonic
        self.gap: tuple[float, float] | None = None  # the last check more than FROZEN_GAP late: (when, how late) [s]
        self.continued = self.continued_seen = 0  # SIGCONTs received, and those the checks have seen
        if threading.current_thread() is threading.main_thread():  # where Python runs signal handlers
            signal.signal(signal.SIGCONT, self.on_continue)

    def on_continue(self, _number: int, _frame: object) -> None:
        self.continued += 1

    def launcher_gone(self, wait: float = 1.0) -> bool:
        """True if the process that started this one has died (it is reparented), polling up to ``wait`` s."""
        deadline = time.monotonic() + wait
        while os.getppid() == self.parent:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.05)
        return True

    def check(self) -> tuple[Status, str] | None:
        """(status, message) of a run that must end now, or None."""
        # first: a launcher killed outright takes its children with it, and their going is not the cause (under load
        # a vehicle's publisher can be gone before this check, which would end the run "vehicle_lost")
        if self.launcher_gone(wait=0.0):
            return Status.LAUNCHER_LOST, "the process that started the supervisor (spawn_platoon.py) is gone"
        now = time.monotonic()
        if self.last_check is not None and now - self.last_check > FROZEN_GAP:
            self.gap = (now, now - self.last_check)
        if self.continued != self.continued_seen:  # resumed: a long gap at this check or the one before was the stop
            self.continued_seen = self.continued
            if self.gap is not None and now - self.gap[0] <= 2 * CHECK_PERIOD:
                self.frozen = self.gap
        elif self.gap is not None and self.gap[0] == now:
            self.node.get_logger().warning(f"the supervisor's checks were {self.gap[1]:.1f} s apart: its executor was held up")
        self.last_check = now
        last_steps, final_steps = self.scheduler.last_step, self.scheduler.final_steps
        for i, topic in enumerate(self.state_topics):
            if self.node.count_publishers(topic) > 0:
                self.seen_publishers[i] = True
            elif self.seen_publishers[i] and last_steps[i] < final_steps[i]:  # one that left the platoon is not lost
                gone = f"vehicle {i + 1} is not alive: its publisher is gone (last step {last_steps[i]})"
                return self.lost(now) or (Status.VEHICLE_LOST, gone)
        limit = self.clock.expired(self.scheduler.inputs_started, self.scheduler.complete, now)
        if limit is not None:
            return self.lost(now) or (Status.VEHICLE_LOST, self.stall_message(limit, now))
        return None

    def lost(self, now: float) -> tuple[Status, str] | None:
        """The verdict on a run that lost its vehicles just after the supervisor itself was stopped: the vehicles ran
        on (realtime) while nothing recorded them, so it is the recorder that lost the run, not they that died."""
        if self.frozen is None or now - self.frozen[0] > self.clock.liveness + FROZEN_GAP:
            return None
        whole, steps = int(self.scheduler.complete), self.scheduler.config.num_steps
        held = f"the bag holds every vehicle's steps 0..{whole} of {steps}" if whole >= 0 else "the bag holds no whole step"
        stopped = f"the recorder was stopped for {self.frozen[1]:.1f} s (SIGSTOP) while the vehicles ran on"
        return Status.SUPERVISOR_LOST, f"{stopped}; {held}"

    def stall_message(self, limit: float, now: float) -> str:
        """Why the run stopped moving: discovery, or the lagging vehicle (see :func:`stall_diagnosis`)."""
        other_key = another_key(self.scheduler.untagged, self.scheduler.reported)
        if other_key is not None:
            return other_key
        if not self.scheduler.inputs_started:
            return f"the run could not start: in {limit:.0f} s discovery did not match {', '.join(self.unmatched())}"
        lagging = self.scheduler.lagging()
        report = self.reports.get(f"{self.node.get_namespace()}/vehicle_{lagging}")
        return stall_diagnosis(self.scheduler.last_step, limit, report, self.clock.last_advance, now, lagging)
