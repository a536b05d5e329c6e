"""Test-session setup shared by every test folder of the repository.

Isolation: each pytest session takes a ROS_DOMAIN_ID of its own, held by an
exclusive lock file for the session's lifetime, and restricts discovery to this host, so two test
runs on one machine never see each other's topics. Child processes inherit both variables.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "tests"))
from support.ros_domain import claim_domain  # noqa: E402


def pytest_configure(config: pytest.Config) -> None:
    if "BRIDGE_TEST_DOMAIN_ID" not in os.environ:
        os.environ["BRIDGE_TEST_DOMAIN_ID"] = str(claim_domain())
    os.environ["ROS_DOMAIN_ID"] = os.environ["BRIDGE_TEST_DOMAIN_ID"]
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_report_header(config: pytest.Config) -> str:
    return (
        f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')}"
    )
