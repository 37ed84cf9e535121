"""Domain IDs for runs in parallel: no two claims on one machine share one, and none is the environment's own."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from contextlib import ExitStack

import pytest

from platoon_core.common.domains import free_domain
from platoon_core.common.errors import ParameterError
from platoon_core.common.run_rules import MAX_DOMAIN_ID, domain_id_from_environment
from platoon_core.study.sweeps import one_machine


def test_claims_held_at_once_are_all_different_and_never_the_environments() -> None:
    with ExitStack() as stack:
        claimed = [stack.enter_context(free_domain()) for _ in range(20)]
        assert len(set(claimed)) == len(claimed)
        assert domain_id_from_environment() not in claimed
        assert all(0 <= domain <= MAX_DOMAIN_ID for domain in claimed)
    with free_domain() as again:
        assert again == claimed[0], "a claim ended is free again"


def test_a_domain_claimed_by_another_process_is_skipped_until_that_process_ends() -> None:
    """Two sweeps on one machine: each is its own process, and the claim is the machine's, not the process's."""
    code = textwrap.dedent(
        """
        import sys, time
        from platoon_core.common.domains import free_domain
        with free_domain() as domain:
            print(domain, flush=True)
            time.sleep(600)
        """
    )
    other = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert other.stdout is not None
        theirs = int(other.stdout.readline())
        with free_domain() as mine:
            assert mine != theirs
    finally:
        other.kill()
        other.wait()
    with free_domain() as mine:
        assert mine == theirs


@pytest.mark.parametrize("value", ["300", "abc", "-1", "1.5"])
def test_a_bad_environment_domain_is_named(value: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ROS_DOMAIN_ID", value)
    with pytest.raises(ParameterError, match="ROS_DOMAIN_ID"), free_domain():
        pass


def test_a_sweeps_network_point_discovers_only_its_own_machine() -> None:
    """Domains are claimed per machine, so a point's launcher must not reach other machines' points."""
    wide = {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
        "ROS_STATIC_PEERS": "10.0.0.2",
        "ROS_DISCOVERY_SERVER": "10.0.0.2:11811",
        "PATH": "/bin",
    }
    assert one_machine(wide) == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "PATH": "/bin"}
