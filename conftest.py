"""Test-session setup shared by every test folder of the repository.

Isolation (issue 2 item 7): each pytest session takes a ROS_DOMAIN_ID of its own, held by an
exclusive lock file for the session's lifetime, and restricts discovery to this host, so two test
runs on one machine never see each other's topics. Child processes inherit both variables.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

import pytest

#: Domain ids safe with the default Fast DDS port mapping (0-101 on Linux); 0 is left to users.
_DOMAINS = range(1, 102)
_lock_file = None


def _claim_domain() -> int:
    """Lock the first free domain id on this machine and keep the lock until the session ends."""
    global _lock_file
    lock_dir = Path(tempfile.gettempdir()) / "bridge_ros_domains"
    lock_dir.mkdir(exist_ok=True)
    start = os.getpid() % len(_DOMAINS)
    for i in range(len(_DOMAINS)):
        domain = _DOMAINS[(start + i) % len(_DOMAINS)]
        fh = open(lock_dir / f"{domain}.lock", "w")  # noqa: SIM115 - held for the session
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        _lock_file = fh
        return domain
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..101: too many test sessions on this machine")


def pytest_configure(config: pytest.Config) -> None:
    if "BRIDGE_TEST_DOMAIN_ID" not in os.environ:
        os.environ["BRIDGE_TEST_DOMAIN_ID"] = str(_claim_domain())
    os.environ["ROS_DOMAIN_ID"] = os.environ["BRIDGE_TEST_DOMAIN_ID"]
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_report_header(config: pytest.Config) -> str:
    return (f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')}")
