"""A plain-socket UDP ping-pong: the network's floor beside the graph's latency, over the same
links (tests/support/realtime_hosts.py, tests/benchmarks/bench_across_hosts.py).

    python udp_pingpong.py echo [--bind ADDRESS]           # prints "port N", echoes until SIGINT
    python udp_pingpong.py ping ADDRESS PORT --out OUT.json [--count N | --rate HZ] [--size B]

`echo` binds a UDP socket (an ephemeral port; the first line of its output names it) and sends
every datagram back to its sender. `ping` sends datagrams of `--size` bytes (a sequence number,
then padding) to ADDRESS:PORT with one in flight, and times each round trip with
time.monotonic() (one clock for every process of the machine, namespaces included): `--count`
round trips back to back after `--warmup` unrecorded ones, or, with `--rate`, one every 1/HZ s
until SIGINT or SIGTERM (beside a running graph). A round trip not answered within
`--timeout` s is lost; an answer that comes later is dropped by its sequence number. OUT.json:
{"sent_at_s": [...], "rtt_s": [...], "lost": n} (the answered ones, in order), written at the
end.

Plain Python sockets, blocking: the floor for a Python process, which the graph's nodes are.
"""

from __future__ import annotations

import argparse
import json
import signal
import socket
import struct
import sys
import time
from pathlib import Path
from types import FrameType

#: The datagram's header: the sequence number (unsigned 64 bits, network order).
HEADER = struct.Struct("!Q")
#: Default datagram size, bytes: about an AnchorageState sample in its RTPS message.
SIZE_BYTES = 128


def echo(bind: str) -> int:
    """Echo every datagram to its sender until SIGINT or SIGTERM."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((bind, 0))
    print(f"port {sock.getsockname()[1]}", flush=True)
    _stop_on_signals()
    try:
        while True:
            data, peer = sock.recvfrom(65536)
            sock.sendto(data, peer)
    except KeyboardInterrupt:
        return 0
    finally:
        sock.close()


def ping(
    address: str,
    port: int,
    out: Path,
    count: int,
    warmup: int,
    rate_hz: float,
    size: int,
    timeout_s: float,
) -> int:
    """Round trips to address:port (see the module docstring); writes `out`."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.connect((address, port))
    sent_at: list[float] = []
    rtt: list[float] = []
    lost = 0
    pad = b"\0" * max(0, size - HEADER.size)
    _stop_on_signals()
    try:
        seq = 0
        period = 1.0 / rate_hz if rate_hz > 0 else 0.0
        next_at = time.monotonic()
        while rate_hz > 0 or seq < warmup + count:
            if period:  # paced; after a stall, on from now (no burst to catch up)
                next_at = max(next_at + period, time.monotonic())
                time.sleep(max(0.0, next_at - time.monotonic()))
            seq += 1
            t0 = time.monotonic()
            sock.send(HEADER.pack(seq) + pad)
            answered = _wait_for(sock, seq, t0 + timeout_s)
            if answered is None:
                lost += 1
            elif period or seq > warmup:
                sent_at.append(t0)
                rtt.append(answered - t0)
    except KeyboardInterrupt:
        pass
    finally:
        sock.close()
        out.write_text(json.dumps({"sent_at_s": sent_at, "rtt_s": rtt, "lost": lost}))
    return 0


def _wait_for(sock: socket.socket, seq: int, deadline: float) -> float | None:
    """time.monotonic() when the answer to `seq` came, or None at the deadline."""
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        sock.settimeout(left)
        try:
            data = sock.recv(65536)
        except TimeoutError:
            return None
        if len(data) >= HEADER.size and HEADER.unpack_from(data)[0] == seq:
            return time.monotonic()


def _stop_on_signals() -> None:
    """SIGTERM as SIGINT: both end the loop with KeyboardInterrupt (so the results are kept)."""

    def _interrupt(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="udp_pingpong", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="role", required=True)
    e = sub.add_parser("echo", help="echo datagrams back")
    e.add_argument("--bind", default="0.0.0.0", help="address to bind (default every one)")
    q = sub.add_parser("ping", help="time round trips")
    q.add_argument("address")
    q.add_argument("port", type=int)
    q.add_argument("--out", type=Path, required=True, help="results (JSON)")
    q.add_argument("--count", type=int, default=2000, help="round trips back to back (2000)")
    q.add_argument("--warmup", type=int, default=200, help="unrecorded ones first (200)")
    q.add_argument("--rate", type=float, default=0.0, help="one every 1/HZ s until SIGINT")
    q.add_argument("--size", type=int, default=SIZE_BYTES, help=f"bytes ({SIZE_BYTES})")
    q.add_argument("--timeout", type=float, default=1.0, help="a round trip is lost after (1 s)")
    args = p.parse_args(argv)
    if args.role == "echo":
        return echo(args.bind)
    return ping(
        args.address,
        args.port,
        args.out,
        args.count,
        args.warmup,
        args.rate,
        args.size,
        args.timeout,
    )


if __name__ == "__main__":
    sys.exit(main())
