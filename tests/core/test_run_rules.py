"""The disk a run is started on: its bag must fit above the recorder's reserve, or the run is refused up front."""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from platoon_core import run_rules
from platoon_core.params import ParameterError
from platoon_core.record import reference_run
from platoon_core.run_rules import DISK_PER_VEHICLE_STEP, LOW_SPACE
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
    with pytest.raises(ParameterError, match=r"keeps 2 MiB free to finish it") as refused:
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
