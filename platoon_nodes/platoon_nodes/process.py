"""Process-level plumbing shared by the node executables: their lifecycle, signals, spinning, index ranges."""

from __future__ import annotations

import argparse
import gc
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.timer import Timer

from platoon_core.common.errors import ParameterError
from platoon_core.common.run_rules import domain_id_from_environment
from platoon_nodes import environment


def init_ros(program: str, args: list[str] | None = None) -> None:
    """rclpy.init for a process of the platoon, its environment checked and completed first (:mod:`.environment`).

    Every node and tool starts ROS here. A variable that would make rclpy.init or a node raise (or quietly run
    otherwise than asked) ends the process with exit 2 and the variable named; a missing log directory is
    supplied. Signals stay the process's own (:class:`Stop`), not rclpy's.
    """
    try:
        completed = environment.ros_environment(os.environ)
    except ParameterError as error:
        print(f"{program}: error: {environment.describe(error)}", file=sys.stderr)
        raise SystemExit(2) from None
    os.environ.update(completed)
    rclpy.init(args=args, domain_id=domain_id_from_environment(), signal_handler_options=SignalHandlerOptions.NO)


def parse_indices(text: str) -> list[int]:
    """'3' or '1-15' to a list of vehicle indices."""
    first, sep, last = text.partition("-")
    try:
        lo = int(first)
        hi = int(last) if sep else lo
    except ValueError as error:
        raise ParameterError("vehicles", f"must be an index or a range A-B, got {text!r}") from error
    if lo < 1 or hi < lo:
        raise ParameterError("vehicles", f"must be a range A-B with 1 <= A <= B, got {text!r}")
    return list(range(lo, hi + 1))


#: How often a node checks, before it sends its first data, whether discovery has matched its endpoints [s].
MATCH_POLL = 0.02
#: The longest interval a vehicle's check backs off to [s] (see :func:`poll_until`).
MATCH_POLL_MAX = 0.25


def poll_until(node: Node, ready: Callable[[], bool], longest: float = MATCH_POLL_MAX) -> Timer:
    """Call ``ready`` on ``node``'s executor until it returns True: first every MATCH_POLL, then ever less often.

    Each unmatched check grows the interval by half, up to ``longest`` (MATCH_POLL: a fixed interval). A fixed 20 ms poll cost every
    waiting vehicle process about 2 % of a core (the rmw match counts and the executor's dispatch of the
    callback); 100 processes on 2 cores then used the whole machine while waiting for discovery, and starved
    the discovery they waited for (measured with py-spy: no run of 100 processes started in 10 min).
    """
    timer: Timer

    def poll() -> None:
        if ready():
            timer.cancel()
        else:
            timer.timer_period_ns = min(int(timer.timer_period_ns * 1.5), int(longest * 1e9))

    timer = node.create_timer(MATCH_POLL, poll)
    return timer


class Stop:
    """A flag set by SIGINT/SIGTERM so that the spin loop ends and cleanup runs."""

    def __init__(self) -> None:
        self.signal: int | None = None
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, self._handler)

    def _handler(self, number: int, _frame: object) -> None:
        self.signal = number

    def __bool__(self) -> bool:
        return self.signal is not None


#: How long tearing down the DDS entities may take before the kernel ends the process [s].
TEARDOWN_LIMIT = 10


def exit_if_teardown_hangs(limit: int = TEARDOWN_LIMIT) -> None:
    """From now on, let the kernel end the process (SIGALRM) if it is still alive ``limit`` seconds later.

    Fast DDS 3.2 can deadlock while it deletes a writer as remote participants
    leave (its event thread waits for the discovery mutex that the thread
    removing the participants holds while it waits for the event thread): a
    supervisor and a vehicle hung for good in ``destroy_node`` after 30-process
    runs. That call holds the GIL, so no Python thread could step in; an alarm
    with the default action needs none. The run's results are out before
    teardown starts (the launcher reads how the run ended from the bag), so a
    hung teardown may be cut short; the shared-memory files it leaves in
    /dev/shm are as after a kill -9.
    """
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.alarm(limit)


def freeze_startup_objects() -> None:
    """Keep the garbage collector's full passes off what start-up made (modules, nodes, tables).

    Those objects live as long as the process, yet each full collection walks all of them: measured, a
    vehicle process of 30 nodes holds ~53 000 tracked objects, and a full pass over them stopped it for
    29-35 ms, once or twice a minute. In realtime mode that is a missed 20 Hz period for every vehicle whose
    timer fell in the pause (a period counts as missed when its callback is half a period late). Collected,
    then frozen (moved to the permanent generation), they are never scanned again; what the run allocates is
    collected as before.
    """
    gc.collect()
    gc.freeze()


#: SCHED_FIFO priority of a realtime vehicle process's control loop, as ros2_control's controller manager
#: asks for its control loop: above every normal (SCHED_OTHER) thread, below the kernel's own threads at 99.
DEFAULT_THREAD_PRIORITY = 50
#: The priorities SCHED_FIFO takes on Linux; 0 is the default scheduler.
THREAD_PRIORITIES = range(0, 100)


def check_thread_priority(priority: int) -> int:
    """``priority`` if it is 0 (the default scheduler) or a SCHED_FIFO priority, else ParameterError."""
    if priority not in THREAD_PRIORITIES:
        raise ParameterError("thread-priority", f"must be 0 (the default scheduler) or a SCHED_FIFO priority 1..99, got {priority}")
    return priority


def use_fifo_scheduling(priority: int) -> str | None:
    """Run the calling thread, and every thread it starts from now on, under SCHED_FIFO at ``priority``.

    Returns why not if the kernel refuses (no CAP_SYS_NICE and RLIMIT_RTPRIO below ``priority``): the thread
    then keeps the default scheduler. Under SCHED_FIFO a timer's callback runs when the timer fires instead of
    when the other processes' time slices end; the kernel still keeps 5 % of each second for normal threads
    (sched_rt_runtime_us), so a busy loop cannot take a core for good.
    """
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))  # 0: the calling thread (Linux)
    except OSError as error:
        return f"SCHED_FIFO priority {priority} refused ({error.strerror}; needs CAP_SYS_NICE or `ulimit -r {priority}`)"
    return None


def thread_scheduler() -> str:
    """The calling thread's scheduling, as the vehicles report it: ``SCHED_FIFO <priority>`` or ``SCHED_OTHER``."""
    if os.sched_getscheduler(0) == os.SCHED_FIFO:
        return f"SCHED_FIFO {os.sched_getparam(0).sched_priority}"
    return "SCHED_OTHER"


def fifo_scheduling_refused(priority: int) -> str | None:
    """Why :func:`use_fifo_scheduling` would fail here, tried in a thread of its own (this one keeps its scheduler)."""
    answer: list[str | None] = []
    probe = threading.Thread(target=lambda: answer.append(use_fifo_scheduling(priority)), name="sched-probe")
    probe.start()
    probe.join()
    return answer[0]


class Worker(Protocol):
    """A thread of a node process that the spin loop starts and stops; its failure ends the spin, which raises it."""

    failure: BaseException | None

    def start(self) -> None: ...

    def stop(self) -> None: ...


def spin_until_shutdown(
    nodes: Sequence[Node],
    done: Callable[[], bool] = lambda: False,
    drain: Callable[[], None] | None = None,
    poll: float = 0.05,
    stop: Stop | None = None,
    finish: Callable[[], int] | None = None,
    workers: Sequence[Worker] = (),
) -> int:
    """Spin the nodes on one EventsExecutor until a signal or ``done()``; then ``drain()`` if done.

    ``workers`` (threads that use the nodes, such as a control loop) start once the executor spins and
    stop before any node is torn down; one that fails ends the spin, and its error is raised after the teardown.

    The EventsExecutor is the fastest rclpy executor here; it only sees
    entities created before add_node, so nodes are complete when passed in.
    It runs callbacks in C++ for ``poll`` seconds at a time (a future that is
    never completed bounds each round); ``done()`` and the signal flag are
    checked between rounds, not after every callback, which cost a tenth of a
    100-vehicle process's time with ``spin_once``. Pass a ``stop`` made early
    (before the nodes) so that a signal during start-up is not lost either.

    ``finish()`` (save results, say how the run ended) runs before teardown
    and gives the exit code; teardown is then guarded by
    :func:`exit_if_teardown_hangs`, and so is ``rclpy.shutdown()`` after it.
    """
    stop = stop if stop is not None else Stop()
    executor = EventsExecutor()
    for node in nodes:
        executor.add_node(node)
    freeze_startup_objects()
    rounds: Future = Future()  # never done: spin_until_future_complete returns at each timeout
    code = 1  # unless the loop and finish() complete
    try:
        for worker in workers:
            worker.start()
        while not stop and not done() and rclpy.ok() and not any(worker.failure for worker in workers):
            executor.spin_until_future_complete(rounds, timeout_sec=poll)
        if drain is not None and done():
            drain()
        code = finish() if finish is not None else 0
    finally:
        for worker in workers:
            worker.stop()
        exit_if_teardown_hangs()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
    for worker in workers:
        if worker.failure is not None:
            raise worker.failure
    return code


@dataclass
class Hosted:
    """What a node process hosts, and the hooks of its run (their order: :func:`run_node_process`)."""

    nodes: Sequence[Node]
    done: Callable[[], bool] = lambda: False
    start: Callable[[], None] | None = None  # once the nodes exist, before the spin
    drain: Callable[[], None] | None = None  # when done(): what is acknowledged must also have been read
    finish: Callable[[], int] | None = None  # before teardown: save results, say how the run ended, the exit code
    workers: Sequence[Worker] = ()
    cleanup: Callable[[], None] | None = None  # whatever happens, an unexpected error included, before ROS ends


def run_node_process(
    program: str, parser: argparse.ArgumentParser, host: Callable[[argparse.Namespace], Hosted], argv: list[str] | None = None
) -> int:
    """A node executable's life: ROS started with its environment checked, the signals taken before anything
    else (a Ctrl-C during start-up is not lost), its arguments parsed without the ROS ones, its nodes built by
    ``host`` (a ParameterError or an existing output there: exit 2, named), spun until done or stopped
    (:func:`spin_until_shutdown`), then ``cleanup`` and ``rclpy.shutdown`` whatever happened."""
    args_in = sys.argv if argv is None else argv
    init_ros(program, args_in)
    stop = Stop()
    hosted: Hosted | None = None
    try:
        args = parser.parse_args(rclpy.utilities.remove_ros_args(args_in)[1:])
        try:
            hosted = host(args)
        except ParameterError as error:
            print(f"{program}: error: {environment.describe(error) if error.name in environment.VARIABLES else error}", file=sys.stderr)
            return 2
        except FileExistsError as error:
            print(f"{program}: error: {error}", file=sys.stderr)
            return 2
        if hosted.start is not None:
            hosted.start()
        return spin_until_shutdown(hosted.nodes, hosted.done, hosted.drain, stop=stop, finish=hosted.finish, workers=hosted.workers)
    finally:
        if hosted is not None and hosted.cleanup is not None:
            hosted.cleanup()
        if rclpy.ok():
            rclpy.shutdown()


def run_tool(program: str, node_name: str, command: Callable[[Node, SingleThreadedExecutor, Stop], int]) -> int:
    """A graph tool's life (topic.py, service.py): ROS started with its environment checked, a hidden node of
    ``node_name`` on an executor of its own, ``command`` run; a SystemExit with a message is the tool's error (its
    text on stderr, exit 2). The node and ROS end whatever happens."""
    init_ros(program)
    stop = Stop()
    node = rclpy.create_node(node_name, enable_rosout=False, start_parameter_services=False)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        return command(node, executor, stop)
    except SystemExit as error:
        if isinstance(error.code, str):
            print(error.code, file=sys.stderr)
            return 2
        raise
    finally:
        node.destroy_node()
        rclpy.shutdown()
