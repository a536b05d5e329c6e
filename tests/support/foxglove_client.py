"""A Foxglove WebSocket protocol client for the live view's tests.

Speaks the protocol as the Foxglove app does (subprotocol ``foxglove.sdk.v1``, what
foxglove-sdk's server accepts): reads ``serverInfo`` and ``advertise``, sends ``subscribe``,
and parses binary ``message data`` frames (opcode 1: subscription id u32, log time u64 ns,
payload; little endian). Built on the ``websockets`` library's synchronous client; the live
node under test runs in its own process (start_live).
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import socket
import struct
import subprocess
import threading
import time
import urllib.request
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOL = "foxglove.sdk.v1"
OP_MESSAGE_DATA = 1


@dataclass
class Received:
    """One message data frame: the channel it belongs to, log time (ns), payload (CDR)."""

    channel_id: int
    log_time_ns: int
    payload: bytes


@dataclass
class FoxgloveClient:
    """One connection to a Foxglove WebSocket server."""

    ws: ClientConnection
    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[int, dict[str, Any]] = field(default_factory=dict)
    statuses: list[dict[str, Any]] = field(default_factory=list)
    messages: list[Received] = field(default_factory=list)
    subscriptions: dict[int, int] = field(default_factory=dict)

    @classmethod
    def open(cls, port: int, rcvbuf: int | None = None) -> FoxgloveClient:
        """Connect to ws://127.0.0.1:port (rcvbuf: a small socket receive buffer, bytes, for
        a client meant to fall behind)."""
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if rcvbuf is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        sock.connect(("127.0.0.1", port))
        ws = connect(
            f"ws://127.0.0.1:{port}",
            sock=sock,
            subprotocols=[SUBPROTOCOL],
            max_size=None,
            open_timeout=10,
        )
        ws.__enter__()  # as a context manager would (websockets >= 17.1); close() ends it
        return cls(ws)

    def topics(self) -> dict[str, dict[str, Any]]:
        """The advertised channels by topic."""
        return {c["topic"]: c for c in self.channels.values()}

    def pump(self, timeout_s: float) -> bool:
        """Receive and file one frame; False when none came within timeout_s."""
        try:
            frame = self.ws.recv(timeout=timeout_s)
        except TimeoutError:
            return False
        if isinstance(frame, bytes):
            if frame[0] == OP_MESSAGE_DATA:
                sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                self.messages.append(
                    Received(self.subscriptions.get(sub_id, -1), log_time, frame[13:])
                )
            return True
        doc = json.loads(frame)
        op = doc.get("op")
        if op == "serverInfo":
            self.server_info = doc
        elif op == "advertise":
            self.channels.update({c["id"]: c for c in doc["channels"]})
        elif op == "unadvertise":
            for cid in doc["channelIds"]:
                self.channels.pop(cid, None)
        elif op == "status":
            self.statuses.append(doc)
        return True

    def until(self, done: Callable[[], bool], timeout_s: float) -> bool:
        """Pump frames until done() or timeout_s; returns done()."""
        end = time.monotonic() + timeout_s
        while not done() and time.monotonic() < end:
            self.pump(min(0.2, max(0.0, end - time.monotonic())))
        return done()

    def drain(self, idle_s: float = 1.0, max_s: float = 60.0) -> None:
        """Pump until nothing arrives for idle_s (or max_s)."""
        end = time.monotonic() + max_s
        while time.monotonic() < end and self.pump(idle_s):
            pass

    def wait_channels(self, topics: Iterable[str], timeout_s: float = 20.0) -> dict[str, int]:
        """Wait for the channels of topics to be advertised; their ids by topic."""
        wanted = set(topics)
        if not self.until(lambda: wanted <= set(self.topics()), timeout_s):
            raise AssertionError(f"not advertised: {sorted(wanted - set(self.topics()))}")
        return {t: c["id"] for t, c in self.topics().items() if t in wanted}

    def subscribe(self, channel_ids: Iterable[int]) -> None:
        """Subscribe to channels (subscription id = channel id + 100, to tell them apart)."""
        subs = []
        for cid in channel_ids:
            self.subscriptions[cid + 100] = cid
            subs.append({"id": cid + 100, "channelId": cid})
        self.send({"op": "subscribe", "subscriptions": subs})

    def send(self, doc: dict[str, Any] | str) -> None:
        self.ws.send(doc if isinstance(doc, str) else json.dumps(doc))

    def by_channel(self, channel_id: int) -> list[Received]:
        return [m for m in self.messages if m.channel_id == channel_id]

    def vanish(self) -> None:
        """Drop the TCP connection without a WebSocket close (a client that died)."""
        sock = self.ws.socket
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        with contextlib.suppress(OSError):
            sock.shutdown(socket.SHUT_RDWR)
        sock.close()

    def close(self) -> None:
        with contextlib.suppress(ConnectionClosed, OSError, RuntimeError):
            self.ws.close()


@dataclass
class LiveProcess:
    """`ros2 run bridge_monitor live` in its own process, with the ports it took."""

    proc: subprocess.Popen
    port: int
    page_port: int
    log: list[str]

    def get(self, path: str) -> dict[str, Any]:
        """GET a JSON document of the page server (/api/summary, /api/stats)."""
        with urllib.request.urlopen(f"http://127.0.0.1:{self.page_port}{path}", timeout=10) as r:
            return json.loads(r.read())

    def stop(self) -> int | None:
        """SIGINT, then SIGKILL after 10 s; the exit code."""
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, 2)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, 9)
                self.proc.wait(timeout=10)
        return self.proc.returncode


def start_live(*params: str, timeout_s: float = 60.0) -> LiveProcess:
    """Start the live node (port 0, page_port 0: free ports) with extra ``name:=value``
    parameters; return once it logged its ports."""
    from bridge_bringup.runner import die_with_parent, executable_path

    argv = [
        str(executable_path("bridge_monitor", "live")),
        "--ros-args",
        "-p",
        "port:=0",
        "-p",
        "page_port:=0",
    ]
    for p in params:
        argv += ["-p", p]
    proc = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        preexec_fn=die_with_parent,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    log: list[str] = []
    end = time.monotonic() + timeout_s
    assert proc.stdout is not None
    while time.monotonic() < end:
        ready, _, _ = select.select([proc.stdout], [], [], 0.5)
        if ready:
            line = proc.stdout.readline()
            if not line:
                break
            log.append(line)
            if "Foxglove WebSocket server on ws://" in line:
                port = int(line.split("ws://", 1)[1].split(":", 1)[1].split()[0])
                page = int(line.rsplit(":", 1)[1].strip().rstrip("/"))
                # keep reading its output, so that the pipe never fills and blocks the node
                threading.Thread(target=lambda: log.extend(proc.stdout), daemon=True).start()
                return LiveProcess(proc, port, page, log)
    proc.kill()
    raise RuntimeError("the live node did not start: " + "".join(log)[-2000:])


def main(argv: list[str] | None = None) -> int:
    """A client process (for a test to freeze with SIGSTOP): subscribe to topics, print one
    line 'subscribed', read until a line arrives on stdin, then drain and print
    {"received": {topic: count}} as JSON."""
    import argparse
    import sys

    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--rcvbuf", type=int, default=None)
    ap.add_argument("topics", nargs="+")
    args = ap.parse_args(argv)
    client = FoxgloveClient.open(args.port, rcvbuf=args.rcvbuf)
    ids = client.wait_channels(args.topics)
    client.subscribe(ids.values())
    print("subscribed", flush=True)
    while not select.select([sys.stdin], [], [], 0)[0]:
        client.pump(0.1)
    client.drain(idle_s=1.0)
    print(
        json.dumps({"received": {t: len(client.by_channel(c)) for t, c in ids.items()}}), flush=True
    )
    client.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
