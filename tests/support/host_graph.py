"""Pieces of a graph run across hosts (tests/support/netns.py): a node group's spec file, the
anchorages' and the control room's node groups, starting and stopping the hosts' processes, and
the same hosts all on one machine without namespaces (OneHost)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bridge_bringup.runner import die_with_parent
from bridge_bringup.scenario import NodeSpec
from support.netns import HOSTS, Host, Network

#: Every host's address on one machine.
LOOPBACK = "127.0.0.1"


class OneHost:
    """The hosts of a graph all in this process's own network namespace (no links, every
    address the loopback's): what a harness uses of Network (`hosts`, `popen`), for the same
    graph on one host."""

    def __init__(self, hosts: Sequence[str] = HOSTS) -> None:
        self.hosts = {h: Host(h, "", LOOPBACK, "") for h in hosts}

    def popen(
        self, host: str, argv: Sequence[str], env: Mapping[str, str], **kwargs: Any
    ) -> subprocess.Popen[str]:
        """Start `argv` with exactly `env`, as Network.popen does in `host`'s namespace."""
        assert host in self.hosts, host
        kwargs.setdefault("preexec_fn", die_with_parent)
        return subprocess.Popen(list(argv), env=dict(env), text=True, **kwargs)


def group_spec(path: Path, nodes: Sequence[NodeSpec]) -> Path:
    """A node_group spec of `nodes` (what bridge-run writes for a single_process scenario, but
    without scenario.in_one_process: these groups are hosts apart, so the commands keep their
    liveliness lease)."""
    path.write_text(json.dumps(
        [{"name": n.name, "node_class": n.node_class, "args": n.ros_args()} for n in nodes]
    ))  # fmt: skip
    return path


def group_argv(
    spec: Mapping[str, NodeSpec], anchorages: Sequence[str], root: Path, bag: Path
) -> dict[str, list[str]]:
    """The command lines of the anchorages' node group (the nodes `anchorages`, on an
    EventsExecutor, the supervisor's loop) and of the control room's (the monitor, with the
    recorder into `bag`), their spec files written into `root`."""
    group = [sys.executable, "-m", "bridge_bringup.node_group"]
    return {
        "control_room": [
            *group,
            str(group_spec(root / "control_room.json", [spec["monitor"]])),
            "--main",
            "monitor",
            "--record",
            str(bag),
        ],
        "anchorages": [
            *group,
            str(group_spec(root / "anchorages.json", [spec[n] for n in anchorages])),
            "--main",
            "supervisor",
            "--executor",
            "events",
        ],
    }


def stop(procs: Sequence[subprocess.Popen[str]], timeout_s: float) -> list[int | None]:
    """SIGINT to each, then SIGKILL to those not ended `timeout_s` (s) later; their exit codes
    (None: it had to be killed)."""
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + timeout_s
    codes: list[int | None] = []
    for proc in procs:
        try:
            codes.append(proc.wait(timeout=max(0.0, deadline - time.monotonic())))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            codes.append(None)
    return codes


def start_logged(
    net: Network | OneHost, host: str, argv: Sequence[str], env: Mapping[str, str], log: Path
) -> subprocess.Popen[str]:
    """`argv` started in `host` with exactly `env`, stdout and stderr to the file `log`, no
    stdin."""
    with log.open("w") as out:
        return net.popen(host, argv, env, stdout=out, stderr=subprocess.STDOUT,
                         stdin=subprocess.DEVNULL)  # fmt: skip
