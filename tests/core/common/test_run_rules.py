"""The run rules: the disk a run is started on (its bag must fit above the recorder's reserve, or the run is refused up
front), and the ROS domain a run takes from ``--domain-id`` or the environment."""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from platoon_core.common import run_rules
from platoon_core.common.errors import ParameterError
from platoon_core.common.run_rules import DISK_PER_VEHICLE_STEP, LOW_SPACE
from platoon_core.run.record import reference_run
from tests.fuzzing import budget
from tests.protocol_platoon import config_of


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A real 4 MiB file system (tmpfs), as a user's nearly full disk."""
    disk = tmp_path / "small-disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(disk)], capture_output=True, text=True)
    if mounted.returncode != 0 and ("permission denied" in mounted.stderr.lower() or "not permitted" in mounted.stderr.lower()):
        pytest.skip(f"this machine does not allow mounting a small tmpfs: {mounted.stderr.strip()}")
    assert mounted.returncode == 0, mounted.stderr
    try:
        yield disk
    finally:
        subprocess.run(["umount", str(disk)], check=False)


def steps_for(size: int, N: int) -> int:
    """The run of N vehicles whose bag is estimated at ``size`` bytes."""
    return size // ((N + 1) * DISK_PER_VEHICLE_STEP) - 1


def test_a_bag_that_fits_only_into_the_recorders_reserve_is_refused(small_disk: Path) -> None:
    free = shutil.disk_usage(small_disk).free
    steps = steps_for(free - LOW_SPACE // 2, 5)  # fits the free space, not the free space above the reserve
    with pytest.raises(ParameterError, match=r"keeps 2.0 MiB free to finish it") as refused:
        run_rules.disk(5, steps, small_disk / "runs")
    assert refused.value.name == "duration"
    run_rules.disk(5, steps_for(free - LOW_SPACE, 5) - 1, small_disk / "runs")  # just above the reserve: accepted


def test_the_largest_run_accepted_leaves_the_reserve_free_when_its_bag_is_written(small_disk: Path) -> None:
    """The recorder stops a run once the free space falls below LOW_SPACE: a run accepted up front never gets there."""
    free = shutil.disk_usage(small_disk).free
    N, dt = 5, 0.05
    steps = steps_for(free - LOW_SPACE, N) - 1
    run_rules.disk(N, steps, small_disk)
    flags = ("--N", str(N), "--dt", str(dt), "--duration", repr(steps * dt), "--disturbance", "noise:norm=2")
    config = config_of(*flags, "--out", str(small_disk), "--name", "run")
    assert config.num_steps == steps
    reference_run(config, small_disk / "run")
    assert shutil.disk_usage(small_disk).free >= LOW_SPACE


@pytest.mark.parametrize(("text", "domain"), [("", 0), ("0", 0), ("7", 7), ("101", 101), ("232", 232)])
def test_the_environment_s_domain_id_is_rcl_s_reading_of_it(text: str, domain: int) -> None:
    assert run_rules.domain_id_from_environment({"ROS_DOMAIN_ID": text}) == domain
    assert run_rules.domain_id_from_environment({}) == 0, "unset is domain 0"


@budget(300)
@given(text=st.text(max_size=6))
@example(text="300")
@example(text="233")
@example(text="abc")
@example(text="-1")  # rcl would read it as its "default domain" and run on 0
@example(text="010")  # rcl would read it as octal 8
@example(text="0x10")
@example(text=" 5")
@example(text="\u0663")  # a digit, but not a decimal one rcl reads
def test_an_environment_domain_id_is_a_decimal_domain_id_or_refused_naming_the_variable_and_the_range(text: str) -> None:
    try:
        domain = run_rules.domain_id_from_environment({"ROS_DOMAIN_ID": text})
    except ParameterError as error:
        assert error.name == "ROS_DOMAIN_ID" and f"0..{run_rules.MAX_DOMAIN_ID}" in error.reason and repr(text) in error.reason
        return
    assert text == "" or (text == str(domain) and 0 <= domain <= run_rules.MAX_DOMAIN_ID)


def test_the_environment_and_the_flag_have_one_range() -> None:
    assert run_rules.domain_id(232) == 232
    for bad in (233, -1):
        with pytest.raises(ParameterError, match=r"0\.\.232") as flag:
            run_rules.domain_id(bad)
        assert flag.value.name == "domain-id"
        with pytest.raises(ParameterError, match=r"0\.\.232"):
            run_rules.domain_id_from_environment({"ROS_DOMAIN_ID": str(bad)})
