"""Fast DDS shared-memory files a SIGKILLed process leaves in /dev/shm, and their cleanup.

A test that kills a ROS process takes `shm_names()` before and calls `cleanup_shm(before)`
after, so its leftovers do not pile up on the machine. `shm_files(pid)` tells which of them a
live process uses (a test of a graph that must not use shared memory samples it).
"""

from __future__ import annotations

import os
import re
from pathlib import Path


def shm_names() -> set[str]:
    """Names of the files in /dev/shm (empty where there is none)."""
    try:
        return set(os.listdir("/dev/shm"))
    except FileNotFoundError:
        return set()


def cleanup_shm(before: set[str]) -> None:
    """Remove Fast DDS /dev/shm files created since `before` that no live process maps."""
    new = [n for n in shm_names() - before if "fastrtps_" in n]
    if not new:
        return
    in_use: set[str] = set()
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            maps = Path(f"/proc/{pid}/maps").read_text()
            fds = [os.readlink(f"/proc/{pid}/fd/{fd}") for fd in os.listdir(f"/proc/{pid}/fd")]
        except OSError:
            continue
        in_use.update(n for n in new if f"/dev/shm/{n}" in maps or f"/dev/shm/{n}" in fds)
    for name in set(new) - in_use:
        if name.endswith(("_el", "_sl")) and name[:-3] in in_use:
            continue  # the lock file of a segment still in use
        (Path("/dev/shm") / name).unlink(missing_ok=True)


def shm_files(pid: int) -> set[str]:
    """The Fast DDS files in /dev/shm that process `pid` maps or holds open (OSError if it is
    gone)."""
    paths = set(re.findall(r"/dev/shm/\S+", Path(f"/proc/{pid}/maps").read_text()))
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            paths.add(os.readlink(f"/proc/{pid}/fd/{fd}"))
        except OSError:
            continue
    return {p for p in paths if p.startswith("/dev/shm/") and "fast" in p}
