"""Processes as /proc shows them (Linux)."""

from __future__ import annotations

import os
from pathlib import Path


def parent_of(pid: int) -> int | None:
    """The parent pid of a process (/proc/PID/stat field 4), None if it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat.rsplit(")", 1)[1].split()[1])


def descendants(root: int) -> list[int]:
    """Every live process below root (children, their children, ...), from /proc."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            ppid = parent_of(int(entry))
            if ppid is not None:
                children.setdefault(ppid, []).append(int(entry))
    out: list[int] = []
    todo = list(children.get(root, []))
    while todo:
        pid = todo.pop()
        out.append(pid)
        todo.extend(children.get(pid, []))
    return sorted(out)


def rss_and_fds(pid: int) -> tuple[int, int] | None:
    """(resident memory KiB from VmRSS, open file descriptors) of a process; None if gone."""
    try:
        rss = next(
            int(line.split()[1])
            for line in Path(f"/proc/{pid}/status").read_text().splitlines()
            if line.startswith("VmRSS:")
        )
        return rss, len(os.listdir(f"/proc/{pid}/fd"))
    except (OSError, StopIteration):
        return None


def process_label(argv: list[str]) -> str:
    """A short name of one of a run's processes from its command line."""
    for arg in argv:
        if arg.startswith("__node:="):
            return arg.split(":=", 1)[1]
    if "bridge_bringup.node_group" in argv:
        return "node_group (all nodes + recorder)"
    if any(a.endswith("/bridge_bringup/run") for a in argv):
        return "bridge-run (runner)"
    if any(a.endswith("/bridge_monitor/record") for a in argv):
        return "recorder"
    if any(a.endswith("/bridge_monitor/report") for a in argv):
        return "report"
    return Path(argv[0]).name if argv else "?"


def cmdline(pid: int) -> list[str]:
    """The command line of a process (empty if it is gone)."""
    try:
        raw = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return []
    return [a.decode(errors="replace") for a in raw.split(b"\0") if a]


def cpu_seconds(pid: int) -> float | None:
    """CPU time a process has used so far, user + system, s (/proc/PID/stat fields 14 and 15);
    None if it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
