"""ROS_DOMAIN_IDs for network runs in parallel, claimed machine-wide: runs on one domain would meet and refuse.

A sweep's run takes a domain by an exclusive ``flock`` on that domain's file in :data:`CLAIMS` and keeps it until
the run ends; any other sweep on this machine (of this user or another) then skips that domain. The runs discover
each other over LOCALHOST, so one machine's claims are all that matter, also for the workers of a Dask cluster.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from platoon_core.common.run_rules import MAX_DOMAIN_ID, domain_id_from_environment

#: Where the claims live: one file per domain ID, shared by every user of the machine (a sticky, world-writable
#: directory, as /tmp itself). /tmp, not the user's TMPDIR: two sweeps with different TMPDIRs must see each other.
CLAIMS = Path("/tmp/platoon-ros-domains")
#: A sweep's domains start this far from the environment's own (the test suite gives its runs domains 1..100).
DOMAIN_OFFSET = 101


class NoFreeDomainError(RuntimeError):
    """Every domain ID but the environment's is claimed by other runs on this machine."""


def _claims_directory() -> Path:
    with contextlib.suppress(FileExistsError):
        CLAIMS.mkdir()
        os.chmod(CLAIMS, 0o1777)  # chmod, not mkdir's mode: the umask would take the others' write permission away
    return CLAIMS


@contextlib.contextmanager
def free_domain() -> Iterator[int]:
    """A domain ID nobody on this machine has claimed, held until the block ends; never the environment's own."""
    base = domain_id_from_environment()
    directory = _claims_directory()
    for n in range(MAX_DOMAIN_ID + 1):
        candidate = (base + DOMAIN_OFFSET + n) % (MAX_DOMAIN_ID + 1)
        if candidate == base:
            continue
        fd = os.open(directory / str(candidate), os.O_RDONLY | os.O_CREAT, 0o644)  # flock needs no write access
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        try:
            yield candidate
        finally:
            os.close(fd)  # its only descriptor: closing it ends the claim
        return
    raise NoFreeDomainError(f"every ROS_DOMAIN_ID in 0..{MAX_DOMAIN_ID} but {base} is taken by other runs on this machine")
