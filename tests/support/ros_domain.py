"""A ROS_DOMAIN_ID of one's own: the test sessions (conftest.py) and the benchmarks claim it here.

The first free id in 1..101 (the Linux range of Fast DDS's default port mapping; 0 is left to
users) is locked with an exclusive lock file under the temp folder and held until the process
ends, so two runs on one machine never share a domain.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path
from typing import IO

DOMAINS = range(1, 102)
_held: list[IO[str]] = []


def claim_domain() -> int:
    """Lock a free domain id for the rest of this process; return it."""
    lock_dir = Path(tempfile.gettempdir()) / "bridge_ros_domains"
    lock_dir.mkdir(exist_ok=True)
    start = os.getpid() % len(DOMAINS)
    for i in range(len(DOMAINS)):
        domain = DOMAINS[(start + i) % len(DOMAINS)]
        fh = open(lock_dir / f"{domain}.lock", "w")  # noqa: SIM115 - held for the process
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        _held.append(fh)
        return domain
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..101: too many test or benchmark runs here")
