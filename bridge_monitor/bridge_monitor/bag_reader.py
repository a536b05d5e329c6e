"""Read rosbag2 bags (metadata.yaml + MCAP or sqlite3 storage) with rosbags, without rclpy.

:func:`open_reader` opens a bag with a one-line :class:`BagError` for a missing, unfinished,
truncated or corrupt one; :func:`summarize` is what ``ros2 bag info`` shows; :func:`iter_messages`
gives the raw messages (CDR bytes) in time order and :func:`read_messages` decodes them.

Bags written by other tools: rosbags reads each storage file through its per-file reader (the
bag-level reader drops the messages of a file whose channel QoS or type hash differ from
metadata.yaml's, as in rosbag2's own test bags). Before a message is yielded, each MCAP file's
message count as its summary's Statistics record (and, for a one-file bag, metadata.yaml)
claims is compared with what rosbags' index of the file reaches (its chunk index's per-channel
counts, which are empty for chunks without message indexes); a file rosbags would read short is
announced in one line on stderr with both counts and read with the mcap library instead, so no
message is published twice. A file that still yields fewer messages than claimed once rosbags
has read it is announced the same way and its missing messages follow from the mcap library.

Time stamps are nanoseconds (int); offsets in the API are seconds.
"""

from __future__ import annotations

import heapq
import os
import sys
from array import array
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from rosbags.interfaces import ConnectionExtRosbag2, Qos
from rosbags.rosbag2 import Reader
from ruamel.yaml import YAML
from zstandard import ZstdDecompressor

from bridge_graph.contract import s_to_stamp_ns, stamp_to_s
from bridge_monitor.bag_types import BagError, deserialize, one_line, typestore


@dataclass(frozen=True)
class BagMessage:
    """One message of a bag: topic, type 'pkg/msg/Name', time stamp (ns), CDR bytes."""

    topic: str
    msgtype: str
    timestamp_ns: int
    data: bytes


@dataclass
class TopicSummary:
    name: str
    msgtype: str
    count: int
    qos: list[Qos] = field(default_factory=list)


@dataclass
class BagSummary:
    """What `ros2 bag info` shows: files, size, storage, times (ns), per-topic counts."""

    path: Path
    files: list[str]
    size_bytes: int
    storage_id: str
    ros_distro: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: list[TopicSummary]

    @property
    def duration_s(self) -> float:
        return stamp_to_s(self.end_ns - self.start_ns) if self.message_count else 0.0


def _check_bag_path(path: Path) -> None:
    if not path.exists():
        raise BagError(f"no bag at {path}")
    if not path.is_dir():
        raise BagError(f"{path} is not a bag folder (a rosbag2 bag is a folder with metadata.yaml)")
    if not (path / "metadata.yaml").is_file():
        if any(path.glob("*.mcap")):
            raise BagError(
                f"bag {path} has no metadata.yaml: the recording did not finish "
                f"(killed?); recover what was written with: ros2 bag reindex {path}"
            )
        raise BagError(f"{path} is not a bag: no metadata.yaml")


def open_reader(path: str | os.PathLike[str]) -> Reader:
    """An opened rosbags Reader; missing, truncated or corrupt bags raise BagError."""
    path = Path(path)
    _check_bag_path(path)
    reader = Reader(path)
    try:
        reader.open()
    except Exception as exc:  # rosbags raises ReaderError, YAML and struct errors
        raise BagError(f"bag {path} is truncated or corrupt: {one_line(exc)}") from None
    return reader


def bag_metadata(path: Path) -> dict[str, Any]:
    """The rosbag2_bagfile_information of a bag's metadata.yaml (after open_reader checked it)."""
    result: dict[str, Any] = YAML(typ="safe").load((path / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    return result


def storage_files(path: Path, metadata: dict[str, Any] | None = None) -> list[Path]:
    """The storage files metadata.yaml lists (call after open_reader has checked it); pass
    `metadata` (bag_metadata) when it has been read already."""
    info = bag_metadata(path) if metadata is None else metadata
    return [path / Path(f).name for f in info["relative_file_paths"]]


def summarize(path: str | os.PathLike[str]) -> BagSummary:
    """The summary of a bag (from its storage files, checked by rosbags)."""
    path = Path(path)
    reader = open_reader(path)
    try:
        counts: dict[str, TopicSummary] = {}
        for conn in reader.connections:
            entry = counts.setdefault(conn.topic, TopicSummary(conn.topic, conn.msgtype, 0))
            entry.count += conn.msgcount
            if isinstance(conn.ext, ConnectionExtRosbag2):
                entry.qos = list(conn.ext.offered_qos_profiles)
        info = bag_metadata(path)
        files = [f.name for f in storage_files(path, info)]
        count = reader.message_count
        return BagSummary(
            path=path,
            files=files,
            size_bytes=sum((path / f).stat().st_size for f in files),
            storage_id=str(info.get("storage_identifier", "")),
            ros_distro=str(info.get("ros_distro", "") or ""),
            # rosbags reports end_time one ns past the last message
            start_ns=reader.start_time if count else 0,
            end_ns=reader.end_time - 1 if count else 0,
            message_count=reader.message_count,
            topics=list(counts.values()),
        )
    finally:
        reader.close()


def warn(text: str) -> None:
    """A reader's warning: one line on stderr."""
    print(f"warning: {text}", file=sys.stderr, flush=True)


@dataclass
class _FilePlan:
    """How one storage file of a bag is read, decided before any of its messages is yielded."""

    name: str  # the file's name in the bag
    storage: Any  # rosbags' reader of the file (opened by the bag's Reader)
    claimed: dict[str, int] | None  # per topic, what the file's summary (or metadata) claims
    source: str  # where the claim comes from, for the warning
    reachable: dict[str, int]  # per topic, what rosbags' index of the file reaches


def _claimed(storage: Any, metadata: dict[str, Any], one_file: bool) -> tuple[dict[str, int], str]:
    """Per topic, the messages an MCAP file's Statistics record (read by the mcap library)
    and, for a one-file bag, metadata.yaml claim it holds: the larger of the two."""
    counts: dict[str, int] = {}
    sources = []
    with Path(storage.path).open("rb") as fh:
        summary = make_reader(fh).get_summary()
    if summary is not None and summary.statistics is not None:
        for cid, n in summary.statistics.channel_message_counts.items():
            if cid in summary.channels:
                topic = summary.channels[cid].topic
                counts[topic] = counts.get(topic, 0) + n
        sources.append("MCAP statistics")
    if one_file:
        for entry in metadata.get("topics_with_message_count") or []:
            topic = entry["topic_metadata"]["name"]
            if int(entry["message_count"]) > counts.get(topic, 0):
                counts[topic] = int(entry["message_count"])
        sources.append("metadata.yaml")
    return counts, " and ".join(sources)


def _reachable(storage: Any) -> dict[str, int]:
    """Per topic, the messages rosbags' reader of a file reaches: with a chunk index, the
    per-channel counts it derives from the chunks' message indexes (it skips a chunk with
    none); without one it scans the whole file."""
    topic_of = {c.id: c.topic for c in storage.connections}
    counts: dict[str, int] = {}
    chunks = getattr(storage, "chunks", None)
    if chunks:
        for chunk in chunks:
            for cid, n in chunk.channel_count.items():
                if cid in topic_of:
                    counts[topic_of[cid]] = counts.get(topic_of[cid], 0) + n
    else:
        for c in storage.connections:
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
    return counts


def _plans(path: Path, reader: Reader) -> list[_FilePlan]:
    """One plan per storage file, in metadata.yaml's order."""
    storages = list(reader.storage.storages)  # type: ignore[attr-defined]  # rosbags' per-file readers
    metadata = bag_metadata(path)
    plans = []
    for file, storage in zip(storage_files(path, metadata), storages, strict=True):
        claimed: dict[str, int] | None = None
        source = ""
        if metadata.get("storage_identifier") == "mcap":
            try:
                claimed, source = _claimed(storage, metadata, len(storages) == 1)
            except Exception:  # noqa: BLE001 - no readable summary: nothing claimed
                claimed = None
        plans.append(_FilePlan(file.name, storage, claimed, source, _reachable(storage)))
    return plans


def _total(counts: dict[str, int] | None, wanted: set[str] | None) -> int:
    return sum(n for t, n in (counts or {}).items() if wanted is None or t in wanted)


def _mcap_messages(
    plan: _FilePlan, wanted: set[str] | None, start: int | None, skip: Counter[tuple[str, int]]
) -> Iterator[BagMessage]:
    """A file's messages read with the mcap library, in log-time order, except those in skip
    (topic, time stamp) already delivered."""
    msgtypes = {c.topic: c.msgtype for c in plan.storage.connections}
    with Path(plan.storage.path).open("rb") as fh:
        messages = make_reader(fh).iter_messages(
            topics=None if wanted is None else sorted(wanted), starting_at=start
        )
        for schema, channel, message in messages:
            key = (channel.topic, message.log_time)
            if skip[key]:
                skip[key] -= 1
                continue
            msgtype = schema.name if schema is not None else msgtypes.get(channel.topic, "")
            yield BagMessage(channel.topic, msgtype, message.log_time, bytes(message.data))


def _file_messages(
    path: Path, plan: _FilePlan, wanted: set[str] | None, start: int | None, decompress: bool
) -> Iterator[BagMessage]:
    """One storage file's messages in time order: with rosbags, or with the mcap library where
    rosbags would read it short (see the module's docstring)."""
    claimed = _total(plan.claimed, wanted)
    reachable = _total(plan.reachable, wanted)
    if plan.claimed is not None and reachable < claimed:
        warn(
            f"bag {path}: rosbags reaches {reachable} of the {claimed} messages {plan.source} "
            f"claim for {plan.name}; reading that file with the mcap library"
        )
        yield from _mcap_messages(plan, wanted, start, Counter())
        return
    conns = [c for c in plan.storage.connections if wanted is None or c.topic in wanted]
    if not conns:
        return
    check = plan.claimed is not None and start is None
    stamps: dict[str, array[int]] = {}
    count = 0
    for conn, timestamp, data in plan.storage.messages(conns, start, None):
        # rosbag2's compression_mode 'message': each message zstd-compressed on its own
        raw = ZstdDecompressor().decompress(bytes(data)) if decompress else bytes(data)
        if check:
            stamps.setdefault(conn.topic, array("q")).append(timestamp)
        count += 1
        yield BagMessage(conn.topic, conn.msgtype, timestamp, raw)
    if check and count < claimed:
        warn(
            f"bag {path}: rosbags read {count} of the {claimed} messages {plan.source} claim "
            f"for {plan.name}; reading the rest with the mcap library"
        )
        skip = Counter((t, ts) for t, arr in stamps.items() for ts in arr)
        yield from _mcap_messages(plan, wanted, start, skip)


def messages_of(
    path: Path, reader: Reader, topics: Iterable[str] | None = None, start_offset_s: float = 0.0
) -> Iterator[BagMessage]:
    """The messages of a bag opened with open_reader (the caller closes it), in time order.

    Each storage file is read as the module's docstring says; the files are merged by time.
    Raises BagError when the bag is corrupt (also part-way through).
    """
    wanted = None if topics is None else set(topics)
    start = reader.start_time + s_to_stamp_ns(start_offset_s) if start_offset_s else None
    decompress = reader.compression_mode == "message"
    try:
        files = [_file_messages(path, p, wanted, start, decompress) for p in _plans(path, reader)]
        if len(files) == 1:  # one file (the usual bag): already in time order
            yield from files[0]
        else:
            yield from heapq.merge(*files, key=lambda m: m.timestamp_ns)
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f"bag {path} is corrupt: {one_line(exc)}") from None


def iter_messages(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None, start_offset_s: float = 0.0
) -> Iterator[BagMessage]:
    """The bag's messages in time order, optionally only some topics and from an offset (s).

    Raises BagError when the bag is missing, truncated or corrupt (also part-way through).
    """
    path = Path(path)
    reader = open_reader(path)
    try:
        yield from messages_of(path, reader, topics, start_offset_s)
    finally:
        reader.close()


def read_messages(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None, decode: bool = True
) -> list[tuple[str, int, Any]]:
    """All (topic, timestamp_ns, message) of a bag; message is a rosbags object if decode."""
    store = typestore()
    return [
        (m.topic, m.timestamp_ns, deserialize(m.msgtype, m.data, store) if decode else m.data)
        for m in iter_messages(path, topics)
    ]
