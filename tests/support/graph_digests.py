"""Per-topic digests of a bag's message payloads: the fingerprint of a run's behaviour.

A topic's digest is the SHA-256 of its messages' serialized (CDR) payloads, in log order, and its
message count. Two lockstep runs with the same seed and settings give equal digests on every
topic whose content depends on simulated time only. Reads the MCAP file directly (the `mcap`
library), so it does not depend on the project's own bag modules.

    python tests/support/graph_digests.py BAG_DIR [BAG_DIR ...]   # print the digests as JSON
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

from mcap.reader import make_reader


def bag_digests(bag_dir: Path, align: int = 1) -> dict[str, dict[str, object]]:
    """{topic: {"count": n, "sha256": hex}} over every .mcap file of bag_dir (in name order).

    align: each payload is first zero-padded to a multiple of `align` bytes. With 4, a bag of
    the in-process simulator (bridge_bringup.sim_bag, which writes each message's CDR bytes
    unpadded) and a recorded one (Fast DDS pads every serialized message to a multiple of 4
    bytes) digest alike when their messages' bytes are the same.
    """
    hashes: dict[str, hashlib._Hash] = {}
    counts: dict[str, int] = {}
    for path in sorted(Path(bag_dir).glob("*.mcap")):
        with path.open("rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                t = channel.topic
                hashes.setdefault(t, hashlib.sha256()).update(padded(message.data, align))
                counts[t] = counts.get(t, 0) + 1
    return {t: {"count": counts[t], "sha256": hashes[t].hexdigest()} for t in sorted(hashes)}


def padded(data: bytes, align: int) -> bytes:
    """`data` zero-padded to a multiple of `align` bytes."""
    return data + bytes(-len(data) % align)


def topic_payloads(bag_dir: Path, topic: str, align: int = 1) -> list[bytes]:
    """The serialized messages of one topic of the bag, in log order (padded as bag_digests
    pads them)."""
    out: list[bytes] = []
    for path in sorted(Path(bag_dir).glob("*.mcap")):
        with path.open("rb") as f:
            reader = make_reader(f)
            for _s, _c, message in reader.iter_messages(topics=[topic], log_time_order=True):
                out.append(padded(message.data, align))
    return out


if __name__ == "__main__":
    print(json.dumps({d: bag_digests(Path(d)) for d in sys.argv[1:]}, indent=1))
