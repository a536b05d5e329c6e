"""Read rosbag2 bags (metadata.yaml + MCAP or sqlite3 storage) with rosbags, without rclpy.

:func:`open_reader` opens a bag with a one-line :class:`BagError` for a missing, unfinished,
truncated or corrupt one; :func:`summarize` is what ``ros2 bag info`` shows; :func:`iter_messages`
gives the raw messages (CDR bytes) in time order and :func:`read_messages` decodes them.

Time stamps are nanoseconds (int); offsets in the API are seconds.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rosbags.interfaces import ConnectionExtRosbag2, Qos
from rosbags.rosbag2 import Reader
from ruamel.yaml import YAML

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


def storage_files(path: Path) -> list[Path]:
    """The storage files metadata.yaml lists (call after open_reader has checked it)."""
    return [path / Path(f).name for f in bag_metadata(path)["relative_file_paths"]]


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
        files = [f.name for f in storage_files(path)]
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


def iter_messages(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None, start_offset_s: float = 0.0
) -> Iterator[BagMessage]:
    """The bag's messages in time order, optionally only some topics and from an offset (s).

    Raises BagError when the bag is missing, truncated or corrupt (also part-way through).
    """
    path = Path(path)
    reader = open_reader(path)
    try:
        wanted = None if topics is None else set(topics)
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        start = reader.start_time + s_to_stamp_ns(start_offset_s) if start_offset_s else None
        if not conns:
            return
        try:
            for conn, timestamp, data in reader.messages(connections=conns, start=start):
                yield BagMessage(conn.topic, conn.msgtype, timestamp, bytes(data))
        except BagError:
            raise
        except Exception as exc:
            raise BagError(f"bag {path} is corrupt: {one_line(exc)}") from None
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
