"""Pieces of a graph run across hosts (tests/support/netns.py): a node group's spec file, and
stopping the hosts' processes."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

from bridge_bringup.scenario import NodeSpec
from support.netns import Network


def group_spec(path: Path, nodes: Sequence[NodeSpec]) -> Path:
    """A node_group spec of `nodes` (what bridge-run writes for a single_process scenario)."""
    path.write_text(json.dumps(
        [{"name": n.name, "node_class": n.node_class, "args": n.ros_args()} for n in nodes]
    ))  # fmt: skip
    return path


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
    net: Network, host: str, argv: Sequence[str], env: Mapping[str, str], log: Path
) -> subprocess.Popen[str]:
    """`argv` started in `host` with exactly `env`, stdout and stderr to the file `log`, no
    stdin."""
    with log.open("w") as out:
        return net.popen(host, argv, env, stdout=out, stderr=subprocess.STDOUT,
                         stdin=subprocess.DEVNULL)  # fmt: skip
