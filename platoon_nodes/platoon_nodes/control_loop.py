"""A realtime vehicle process's control loop: one thread that runs its vehicles' control periods on a fixed-rate
schedule, as ros2_control's controller manager runs its update loop, rather than on the executor's timers.

The executor thread keeps everything else (the neighbours' states, disturbances, diagnostics, discovery), and only
the loop's thread asks for SCHED_FIFO. Measured on the 2-core VM (BENCHMARKS.md), 30 vehicles at
20 Hz in one process under SCHED_FIFO missed 115 of 6 x 35970 periods in 60 s runs as rclpy timers on the
EventsExecutor and 11 on this loop (a Python sleep loop alone: 0); over two processes 42 and 21.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from platoon_core.protocol.periods import next_deadline
from platoon_nodes.process import thread_scheduler, use_fifo_scheduling


class ControlLoop:
    """Calls ``run_period()`` once every ``period`` seconds on a thread of its own, from :meth:`start` to :meth:`stop`.

    ``priority`` > 0: the thread runs under SCHED_FIFO at that priority where the kernel permits it; ``warn`` is
    told once if it does not. :attr:`scheduler` is the thread's scheduling as it ran (``SCHED_FIFO 50``).
    """

    def __init__(
        self,
        period: float,
        run_period: Callable[[], object],
        priority: int = 0,
        warn: Callable[[str], object] = lambda _message: None,
    ) -> None:
        self.period, self.run_period, self.priority, self.warn = period, run_period, priority, warn
        self.scheduler = "not started"
        self.failure: BaseException | None = None  # what ended the loop early (process.spin_until_shutdown raises it)
        self._stopping = threading.Event()
        self._started = threading.Event()
        self._thread = threading.Thread(target=self._run, name="control-loop", daemon=True)

    def start(self) -> None:
        """Start the thread; return once it runs under its scheduling (so :attr:`scheduler` is its)."""
        self._thread.start()
        self._started.wait()

    def stop(self) -> None:
        """End the loop after the period it is in (no call after this returns)."""
        self._stopping.set()
        if self._thread.is_alive():
            self._thread.join()

    def _run(self) -> None:
        try:
            self._loop()
        except BaseException as error:  # the process's spin loop sees it, ends and raises it
            self.failure = error
        finally:
            self._started.set()

    def _loop(self) -> None:
        if self.priority:
            refused = use_fifo_scheduling(self.priority)
            if refused is not None:
                self.warn(f"{refused}: the control periods run under the default scheduler")
        self.scheduler = thread_scheduler()
        self._started.set()
        deadline = time.monotonic() + self.period
        # Event.wait sleeps on the monotonic clock (sem_clockwait) and wakes at once when stop() is called
        while not self._stopping.wait(max(deadline - time.monotonic(), 0.0)):
            self.run_period()
            deadline = next_deadline(deadline, time.monotonic(), self.period)
