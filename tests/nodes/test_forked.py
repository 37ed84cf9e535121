"""A forked node process behaves as the launcher expects of a Popen: its exit code, signals, a timeout."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

from platoon_nodes.forked import ForkedProcess


def nothing() -> None:
    pass


def exits_with_its_argument(argv: list[str]) -> int:
    return int(argv[1])


def sleeps(_argv: list[str]) -> int:
    time.sleep(60)
    return 0


def fails(_argv: list[str]) -> int:
    raise ValueError("a bug in the node")


def reports_environment(argv: list[str]) -> int:
    return 0 if os.environ.get("PLATOON_TEST") == argv[1] and os.getsid(0) == os.getpid() else 9


@pytest.mark.parametrize("code", [0, 3, 130])
def test_the_exit_code_of_main_is_the_process_exit_code(code: int) -> None:
    child = ForkedProcess(exits_with_its_argument, ["node", str(code)], os.environ, nothing)
    assert child.wait(timeout=30) == code
    assert child.poll() == code


def test_the_child_has_the_environment_it_was_given_and_a_session_of_its_own() -> None:
    child = ForkedProcess(reports_environment, ["node", "yes"], {**os.environ, "PLATOON_TEST": "yes"}, nothing)
    assert child.wait(timeout=30) == 0
    assert "PLATOON_TEST" not in os.environ, "the launcher's environment is untouched"


def test_an_exception_in_main_ends_the_child_with_1_and_its_traceback(capfd: pytest.CaptureFixture[str]) -> None:
    child = ForkedProcess(fails, ["node"], os.environ, nothing)
    assert child.wait(timeout=30) == 1
    assert "ValueError: a bug in the node" in capfd.readouterr().err


def test_a_signal_ends_the_child_and_a_wait_can_time_out() -> None:
    child = ForkedProcess(sleeps, ["node"], os.environ, nothing)
    with pytest.raises(subprocess.TimeoutExpired):
        child.wait(timeout=0.2)
    child.send_signal(signal.SIGTERM)  # the launcher's own handlers are undone in the child: SIGTERM ends it
    assert child.wait(timeout=30) == -signal.SIGTERM
    child.send_signal(signal.SIGTERM)  # an ended child is not signalled again (its PID may be reused)


def test_kill_ends_a_child_that_ignores_sigterm() -> None:
    ready, ready_to_read = os.pipe()

    def ignores_sigterm(_argv: list[str]) -> int:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        os.write(ready_to_read, b"!")
        time.sleep(60)
        return 0

    child = ForkedProcess(ignores_sigterm, ["node"], os.environ, nothing)
    assert os.read(ready, 1) == b"!"
    child.send_signal(signal.SIGTERM)
    with pytest.raises(subprocess.TimeoutExpired):
        child.wait(timeout=0.5)
    child.kill()
    assert child.wait(timeout=30) == -signal.SIGKILL
