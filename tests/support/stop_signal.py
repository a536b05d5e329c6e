"""SIGINT and SIGTERM as a request to stop, for the support scripts that run a ROS loop."""

from __future__ import annotations

import signal
from collections.abc import Callable
from types import FrameType


def stop_on_signals() -> Callable[[], bool]:
    """Make SIGINT and SIGTERM only note that they came (the loop ends at its next turn); the
    function that says whether one did."""
    came: list[int] = []

    def _note(signum: int, frame: FrameType | None) -> None:
        came.append(signum)

    signal.signal(signal.SIGINT, _note)
    signal.signal(signal.SIGTERM, _note)
    return lambda: bool(came)
