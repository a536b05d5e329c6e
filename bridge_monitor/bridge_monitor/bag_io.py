"""Write and read rosbag2 bags (metadata.yaml + MCAP storage) with rosbags, without rclpy.

A bag is a folder ``NAME/`` holding ``metadata.yaml`` (rosbag2 format version 9, ROS 2 Jazzy) and
one or more MCAP files ``NAME_0.mcap``, ``NAME_1.mcap``, ... (rosbag2's split naming) with every
message definition embedded (schema encoding ``ros2msg``): the layout ``ros2 bag play``, Foxglove
and the mcap tools open (tested with rosbags' Reader and the mcap library's ROS 2 decoder; no
rosbag2 install exists here to try ``ros2 bag play`` itself).

Writing: :class:`BagWriter` takes raw CDR bytes (what a ``raw=True`` subscription delivers) or
message objects / plain dicts (the in-process simulator: :func:`build_message` makes rosbags
message objects from dicts, and :func:`write_graph_message` writes the graph's topics from plain
numbers, no rclpy needed). It splits by size or duration and refuses to overwrite. A chunk is
closed at ``chunk_size_bytes``, or once it is ``chunk_interval_s`` old (wall time: at the next
write, or at :meth:`BagWriter.flush`, which the recorder calls on a timer), and flushed to the
OS with a CRC, so a hard-killed recorder loses at most the last open chunk.

Hard kill: rosbags' reader needs a finished MCAP file (summary + footer) and ``metadata.yaml``,
which only a proper close writes. :func:`recover_bag` (``ros2 bag reindex BAG`` here) reads each
unfinished file record by record with the mcap library's stream reader up to the first incomplete
record, rewrites it as a finished file and writes ``metadata.yaml``.

Time stamps are nanoseconds (int); durations in the API are seconds unless named ``_ns``.
"""

from __future__ import annotations

import argparse
import functools
import os
import struct
import time
import zlib
from collections import defaultdict
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from io import BytesIO, StringIO
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk, write_record, write_string
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore
from ruamel.yaml import YAML

#: rosbag2 metadata version written (9 = Jazzy; Humble reads only up to 8).
BAG_VERSION = 9
#: Default chunk size, bytes: the most a hard kill can lose at high message rates.
CHUNK_SIZE_BYTES = 256 * 1024
#: Default longest wall time a chunk stays open, s: the most a hard kill can lose at low rates.
CHUNK_INTERVAL_S = 1.0
MCAP_MAGIC = b"\x89MCAP0\r\n"


class BagError(Exception):
    """A user-facing bag problem (missing, truncated, corrupt, exists already): one clear line."""


class BagExistsError(BagError):
    """The output bag path exists already; bags are never overwritten."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse for the bag commands: a usage mistake is one line on stderr, exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# --------------------------------------------------------------------------------------------
# Types


def _bridge_msgs_dirs() -> list[Path]:
    """Folders holding bridge_msgs/msg/*.msg: the ament index first, then the source tree."""
    dirs = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share" / "bridge_msgs" / "msg")
    dirs.append(Path(__file__).resolve().parents[2] / "bridge_msgs" / "msg")
    return [d for d in dirs if d.is_dir() and any(d.glob("*.msg"))]


def _find_msg_file(msgtype: str) -> Path | None:
    """share/<pkg>/msg/<Name>.msg of an interface package on AMENT_PREFIX_PATH."""
    pkg, _, name = msgtype.split("/")
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix and (p := Path(prefix) / "share" / pkg / "msg" / f"{name}.msg").is_file():
            return p
    if pkg == "bridge_msgs":
        for d in _bridge_msgs_dirs():
            if (p := d / f"{name}.msg").is_file():
                return p
    return None


@functools.cache
def typestore() -> Typestore:
    """The ROS 2 Jazzy typestore plus bridge_msgs (from its .msg files), built once."""
    store = get_typestore(Stores.ROS2_JAZZY)
    dirs = _bridge_msgs_dirs()
    if not dirs:
        raise BagError(
            "bridge_msgs message definitions not found (AMENT_PREFIX_PATH share/ "
            "bridge_msgs/msg or the source tree's bridge_msgs/msg)"
        )
    types: dict[str, Any] = {}
    for path in sorted(dirs[0].glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"bridge_msgs/msg/{path.stem}"))
    store.register(types)
    return store


def ensure_type(msgtype: str, store: Typestore | None = None) -> bool:
    """Make msgtype ('pkg/msg/Name') known to the typestore, from the ament index if needed.

    Returns False when no definition is found (the type cannot be recorded with its definition).
    """
    store = store or typestore()
    if msgtype in store.fielddefs:
        return True
    path = _find_msg_file(msgtype)
    if path is None:
        return False
    types = get_types_from_msg(path.read_text(), msgtype)
    store.register(types)
    # Dependencies of the new type (nested messages) may be missing too.
    _, fields = store.fielddefs[msgtype]
    for _, desc in fields:
        for sub in _nested_types(desc):
            if not ensure_type(sub, store):
                return False
    return True


def _nested_types(desc: tuple) -> list[str]:
    nodetype, arg = desc
    if nodetype == Nodetype.NAME:
        return [arg]
    if nodetype in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return _nested_types(arg[0])
    return []


_DEFAULTS = {"bool": False, "string": "", "wstring": "", "float32": 0.0, "float64": 0.0}
_NUMPY = {
    "bool": np.bool_,
    "int8": np.int8,
    "uint8": np.uint8,
    "byte": np.uint8,
    "char": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}


def time_from_ns(t_ns: int) -> dict[str, int]:
    """builtin_interfaces/Time fields of a time in ns: {'sec': s, 'nanosec': ns}."""
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def time_from_s(t_s: float) -> dict[str, int]:
    """builtin_interfaces/Time fields of a time in seconds (rounded to the nanosecond)."""
    return time_from_ns(round(t_s * 1e9))


def build_message(
    msgtype: str, values: Mapping[str, Any] | None = None, store: Typestore | None = None
) -> Any:
    """A rosbags message object of msgtype from a dict of field values (missing = default).

    Nested messages are dicts (or message objects); a builtin_interfaces/Time may also be given as
    a float in seconds or an int in nanoseconds. Sequences of numbers may be lists or arrays.
    Raises BagError on unknown types or fields.
    """
    store = store or typestore()
    if not ensure_type(msgtype, store):
        raise BagError(f"unknown message type {msgtype}")
    cls = store.types[msgtype]
    if values is not None and not isinstance(values, Mapping):
        if isinstance(values, cls):
            return values
        if msgtype == "builtin_interfaces/msg/Time" and isinstance(values, int | float):
            tv = time_from_ns(values) if isinstance(values, int) else time_from_s(values)
            return cls(**tv)
        raise BagError(f"{msgtype}: expected a dict of fields, got {type(values).__name__}")
    values = dict(values or {})
    _, fields = store.fielddefs[msgtype]
    kwargs = {}
    for name, desc in fields:
        kwargs[name] = _field_value(desc, values.pop(name, None), store)
    if values:
        raise BagError(f"{msgtype} has no field(s) {', '.join(sorted(values))}")
    return cls(**kwargs)


def _field_value(desc: tuple, value: Any, store: Typestore) -> Any:
    nodetype, arg = desc
    if nodetype == Nodetype.BASE:
        basetype = arg[0]
        if value is None:
            return _DEFAULTS.get(basetype, 0)
        if basetype in ("string", "wstring"):
            return str(value)
        if basetype == "bool":
            return bool(value)
        if basetype.startswith("float"):
            return float(value)
        return int(value)
    if nodetype == Nodetype.NAME:
        return build_message(arg, value, store)
    # ARRAY (fixed size) or SEQUENCE
    (subtype, subarg), size = arg
    if subtype == Nodetype.BASE and subarg[0] in _NUMPY:
        arr = np.asarray([] if value is None else value, dtype=_NUMPY[subarg[0]])
        if nodetype == Nodetype.ARRAY and value is None:
            arr = np.zeros(size, dtype=_NUMPY[subarg[0]])
        return arr
    items = [] if value is None else list(value)
    if nodetype == Nodetype.ARRAY and value is None:
        items = [None] * size
    return [_field_value((subtype, subarg), v, store) for v in items]


def serialize(msgtype: str, msg: Any, store: Typestore | None = None) -> bytes:
    """CDR bytes of a message given as a rosbags object or a dict of fields."""
    store = store or typestore()
    obj = build_message(msgtype, msg, store)
    return bytes(store.serialize_cdr(obj, msgtype))


def deserialize(msgtype: str, data: bytes, store: Typestore | None = None) -> Any:
    """A rosbags message object from CDR bytes (raises BagError if the type is unknown)."""
    store = store or typestore()
    if not ensure_type(msgtype, store):
        raise BagError(f"unknown message type {msgtype}")
    return store.deserialize_cdr(data, msgtype)


def to_dict(msg: Any) -> Any:
    """A rosbags message object as plain dicts/lists/numbers (arrays become lists)."""
    msgtype = getattr(msg, "__msgtype__", None)
    if msgtype is not None:  # fields only, not the constants
        return {name: to_dict(getattr(msg, name)) for name, _ in typestore().fielddefs[msgtype][1]}
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    if isinstance(msg, list | tuple):
        return [to_dict(v) for v in msg]
    return msg


def make_qos(reliable: bool = True, transient_local: bool = False, depth: int = 1000) -> Qos:
    """A rosbags Qos record (what metadata.yaml stores as offered_qos_profiles)."""
    never = QosTime(9223372036, 854775807)  # rmw's infinite duration, as rosbag2 writes it
    return Qos(
        QosHistory.KEEP_LAST,
        depth,
        QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        never,
        never,
        QosLiveliness.AUTOMATIC,
        never,
        False,
    )


# --------------------------------------------------------------------------------------------
# Writing


class _McapFile(McapWriter):
    """rosbags' MCAP storage writer with a chosen file name, chunk size and flushed chunks."""

    def __init__(self, path: Path, chunk_size_bytes: int) -> None:
        # Same as McapWriter.__init__ (rosbags 0.11.9) but with the file path given.
        self.path = path
        self.bio = self.path.open("xb")
        self.bio.write(MCAP_MAGIC)
        rec = BytesIO()
        write_string(rec, "ros2")
        write_string(rec, "bridge_monitor (rosbags)")
        write_record(self.bio, 0x01, rec)
        self.schemas = []
        self.channels = []
        self.chunks = []
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        self.compression = ""
        self.compressor = lambda x: x
        self.message_start_time = 2**63 - 1
        self.message_end_time = 0
        self.channel_stats = {}
        self.chunk_size_bytes = chunk_size_bytes
        self.chunk_opened = time.monotonic()
        self.count = 0

    def close_chunk(self) -> None:
        """McapWriter.close_chunk (rosbags 0.11.9) plus a CRC of the chunk and a flush."""
        chunk = self.chunk
        data = chunk.bio.getvalue()
        rec = BytesIO()
        rec.write(
            struct.pack(
                "<QQQI",
                chunk.message_start_time,
                chunk.message_end_time,
                len(data),
                zlib.crc32(data),
            )
        )  # the CRC lets readers spot damage
        write_string(rec, self.compression)
        rec.write(struct.pack("<Q", len(data)))
        rec.write(data)
        chunk_start = self.bio.tell()
        write_record(self.bio, 0x06, rec)
        chunk_end = self.bio.tell()
        offsets: list[tuple[int, int]] = []
        for cid, msgs in chunk.msgs.items():
            offsets.append((cid, self.bio.tell()))
            rec = BytesIO()
            rec.write(struct.pack("<HI", cid, len(msgs) * 16))
            for ts, offset in msgs:
                rec.write(struct.pack("<QQ", ts, offset))
            write_record(self.bio, 0x07, rec)
        rec = BytesIO()
        rec.write(
            struct.pack(
                "<QQQQI",
                chunk.message_start_time,
                chunk.message_end_time,
                chunk_start,
                chunk_end - chunk_start,
                len(offsets) * 10,
            )
        )
        for cid, offset in offsets:
            rec.write(struct.pack("<HQ", cid, offset))
        rec.write(struct.pack("<Q", self.bio.tell() - chunk_end))
        write_string(rec, self.compression)
        rec.write(struct.pack("<QQ", len(data), len(data)))
        self.chunks.append(rec)
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        self.bio.flush()  # the chunk and its message index reach the OS: they survive a kill
        self.chunk_opened = time.monotonic()

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """McapWriter.write (rosbags 0.11.9) with our chunk size instead of its 1 MiB."""
        self.message_start_time = min(timestamp, self.message_start_time)
        self.message_end_time = max(timestamp, self.message_end_time)
        self.channel_stats[connection.id] += 1
        self.count += 1
        chunk = self.chunk
        chunk.message_start_time = min(timestamp, chunk.message_start_time)
        chunk.message_end_time = max(timestamp, chunk.message_end_time)
        chunk.msgs[connection.id].append((timestamp, chunk.bio.tell()))
        rec = BytesIO()
        rec.write(connection.id.to_bytes(2, "little"))
        rec.write(b"\0\0\0\0")
        rec.write(timestamp.to_bytes(8, "little") * 2)
        rec.write(data)
        write_record(chunk.bio, 0x05, rec)
        if chunk.bio.tell() >= self.chunk_size_bytes:
            self.close_chunk()

    def pending(self) -> bool:
        return bool(self.chunk.msgs)

    def size_bytes(self) -> int:
        return self.bio.tell() + self.chunk.bio.tell()


@dataclass
class _Topic:
    connection: Connection
    qos_text: str
    count: int = 0


@dataclass
class _FileStats:
    path: str
    start_ns: int = 2**63 - 1
    end_ns: int = 0
    count: int = 0


class BagWriter:
    """Write a rosbag2 bag (metadata.yaml v9 + MCAP) from raw CDR bytes or messages.

    Use as a context manager, or call :meth:`open` ... :meth:`close`. Parameters: ``path`` the bag
    folder (must not exist); ``max_bag_size_bytes`` / ``max_bag_duration_s`` split into a new
    file when the current one reaches that size (bytes) or spans that much bag time (s), 0 = no
    split; ``chunk_size_bytes`` and ``chunk_interval_s`` bound what a hard kill can lose.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        max_bag_size_bytes: int = 0,
        max_bag_duration_s: float = 0.0,
        chunk_size_bytes: int = CHUNK_SIZE_BYTES,
        chunk_interval_s: float = CHUNK_INTERVAL_S,
        store: Typestore | None = None,
    ) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagExistsError(
                f"output bag {self.path} exists already; not overwriting "
                "(choose another name or delete it)"
            )
        if max_bag_size_bytes < 0 or max_bag_duration_s < 0:
            raise BagError("split limits must be >= 0")
        self._init_state(
            max_bag_size_bytes, max_bag_duration_s, chunk_size_bytes, chunk_interval_s, store
        )

    def _init_state(
        self,
        max_bag_size_bytes: int = 0,
        max_bag_duration_s: float = 0.0,
        chunk_size_bytes: int = CHUNK_SIZE_BYTES,
        chunk_interval_s: float = CHUNK_INTERVAL_S,
        store: Typestore | None = None,
    ) -> None:
        self.max_bag_size_bytes = int(max_bag_size_bytes)
        self.max_bag_duration_ns = round(max_bag_duration_s * 1e9)
        self.chunk_size_bytes = int(chunk_size_bytes)
        self.chunk_interval_s = float(chunk_interval_s)
        self.store = store or typestore()
        self.topics: dict[str, _Topic] = {}
        self.files: list[_FileStats] = []
        self._file: _McapFile | None = None
        self._yaml = YAML(typ="safe")
        self._yaml.default_flow_style = False

    # context manager
    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def is_open(self) -> bool:
        return self._file is not None

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def open(self) -> None:
        """Create the bag folder and its first MCAP file."""
        try:
            self.path.mkdir(parents=True)
        except FileExistsError:
            raise BagExistsError(
                f"output bag {self.path} exists already; not overwriting"
            ) from None
        self._open_file()

    def _open_file(self) -> None:
        name = f"{self.path.name}_{len(self.files)}.mcap"
        self._file = _McapFile(self.path / name, self.chunk_size_bytes)
        self.files.append(_FileStats(name))
        added: set[str] = set()
        for topic in self.topics.values():
            if topic.connection.msgtype not in added:
                self._file.add_msgtype(topic.connection)
                added.add(topic.connection.msgtype)
            self._file.add_connection(topic.connection, topic.qos_text)

    def add_topic(
        self,
        topic: str,
        msgtype: str,
        qos: Sequence[Qos] = (),
        msgdef: str | None = None,
        rihs01: str | None = None,
    ) -> None:
        """Declare a topic (type 'pkg/msg/Name'); its definition is embedded in the bag.

        The definition comes from msgdef (ros2msg text) if given, else from the typestore (the
        Jazzy types, bridge_msgs, and any package found on AMENT_PREFIX_PATH).
        """
        if self._file is None:
            raise BagError("bag is not open")
        if topic in self.topics:
            if self.topics[topic].connection.msgtype != msgtype:
                raise BagError(
                    f"topic {topic} already recorded with type "
                    f"{self.topics[topic].connection.msgtype}, not {msgtype}"
                )
            return
        if msgdef is None or rihs01 is None:
            if not ensure_type(msgtype, self.store):
                raise BagError(f"no message definition found for {msgtype}")
            msgdef = self.store.generate_msgdef(msgtype, ros_version=2)[0]
            rihs01 = self.store.hash_rihs01(msgtype)
        connection = Connection(
            id=len(self.topics) + 1,
            topic=topic,
            msgtype=msgtype,
            msgdef=MessageDefinition(MessageDefinitionFormat.MSG, msgdef),
            digest=rihs01,
            msgcount=0,
            ext=ConnectionExtRosbag2("cdr", list(qos)),
            owner=self,
        )
        stream = StringIO()
        self._yaml.dump(dump_qos_v9(list(qos)), stream)
        self.topics[topic] = _Topic(connection, stream.getvalue().strip())
        if all(t.connection.msgtype != msgtype for t in list(self.topics.values())[:-1]):
            self._file.add_msgtype(connection)
        self._file.add_connection(connection, self.topics[topic].qos_text)

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Write one message's CDR bytes, received (or sampled) at timestamp_ns."""
        if self._file is None:
            raise BagError("bag is not open")
        entry = self.topics.get(topic)
        if entry is None:
            raise BagError(f"topic {topic} was not added")
        stats = self.files[-1]
        if stats.count and (
            (self.max_bag_duration_ns and timestamp_ns - stats.start_ns >= self.max_bag_duration_ns)
            or (self.max_bag_size_bytes and self._file.size_bytes() >= self.max_bag_size_bytes)
        ):
            self._close_file()
            self._open_file()
            stats = self.files[-1]
        timestamp_ns = int(timestamp_ns)
        self._file.write(entry.connection, timestamp_ns, data)
        entry.count += 1
        stats.count += 1
        stats.start_ns = min(stats.start_ns, timestamp_ns)
        stats.end_ns = max(stats.end_ns, timestamp_ns)
        if time.monotonic() - self._file.chunk_opened >= self.chunk_interval_s:
            self._file.close_chunk()

    def write_message(
        self,
        topic: str,
        msgtype: str,
        timestamp_ns: int,
        msg: Any,
        qos: Sequence[Qos] | None = None,
    ) -> None:
        """Serialize msg (rosbags object or dict of fields) and write it; adds the topic."""
        if topic not in self.topics:
            self.add_topic(topic, msgtype, [make_qos()] if qos is None else qos)
        self.write(topic, timestamp_ns, serialize(msgtype, msg, self.store))

    def flush(self, force: bool = False) -> None:
        """Close the open chunk if it is older than chunk_interval_s (or force): kill-safe."""
        if (
            self._file is not None
            and self._file.pending()
            and (force or time.monotonic() - self._file.chunk_opened >= self.chunk_interval_s)
        ):
            self._file.close_chunk()

    def _metadata(self, files: list[_FileStats]) -> dict:
        counted = [f for f in files if f.count]
        start = min((f.start_ns for f in counted), default=0)
        end = max((f.end_ns for f in counted), default=0)
        return {
            "version": BAG_VERSION,
            "storage_identifier": "mcap",
            "relative_file_paths": [f.path for f in files],
            "duration": {"nanoseconds": max(0, end - start)},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": sum(f.count for f in files),
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.connection.topic,
                        "type": t.connection.msgtype,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": dump_qos_v9(t.connection.ext.offered_qos_profiles),
                        "type_description_hash": t.connection.digest,
                    },
                    "message_count": t.count,
                }
                for t in self.topics.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "files": [
                {
                    "path": f.path,
                    "starting_time": {"nanoseconds_since_epoch": f.start_ns if f.count else 0},
                    "duration": {"nanoseconds": max(0, f.end_ns - f.start_ns)},
                    "message_count": f.count,
                }
                for f in files
            ],
            "custom_data": None,
            "ros_distro": "jazzy",
        }

    def _close_file(self) -> None:
        assert self._file is not None
        stream = StringIO()
        self._yaml.dump(self._metadata([self.files[-1]]), stream)
        self._file.close(BAG_VERSION, stream.getvalue().strip())
        self._file = None

    def close(self) -> None:
        """Finish the MCAP file (summary, footer) and write metadata.yaml. Idempotent."""
        if self._file is None:
            return
        self._close_file()
        write_metadata(self.path, self._metadata(self.files))


def write_metadata(bag: Path, info: dict) -> None:
    """Write bag/metadata.yaml atomically (tmp file + rename)."""
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    stream = StringIO()
    yaml.dump({"rosbag2_bagfile_information": info}, stream)
    tmp = bag / "metadata.yaml.tmp"
    tmp.write_text(stream.getvalue(), "utf8")
    tmp.replace(bag / "metadata.yaml")


# --------------------------------------------------------------------------------------------
# Reading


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
        return (self.end_ns - self.start_ns) / 1e9 if self.message_count else 0.0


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


def open_reader(path: str | os.PathLike) -> Reader:
    """An opened rosbags Reader; missing, truncated or corrupt bags raise BagError."""
    path = Path(path)
    _check_bag_path(path)
    reader = Reader(path)
    try:
        reader.open()
    except Exception as exc:  # rosbags raises ReaderError, YAML and struct errors
        raise BagError(f"bag {path} is truncated or corrupt: {_one_line(exc)}") from None
    return reader


def _bag_info_yaml(path: Path) -> dict:
    return YAML(typ="safe").load((path / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]


def _storage_files(path: Path) -> list[Path]:
    """The storage files metadata.yaml lists (call after open_reader has checked it)."""
    return [path / Path(f).name for f in _bag_info_yaml(path)["relative_file_paths"]]


def check_bag(path: str | os.PathLike) -> None:
    """Read every record of every storage file, checking chunk CRCs; BagError if damaged.

    MCAP files are read with the mcap library's stream reader (CRCs checked where the writer
    set them: ours and rosbag2's do); other storage (sqlite3) is read message by message.
    """
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, get_chunk_data_stream

    path = Path(path)
    open_reader(path).close()
    if _bag_info_yaml(path).get("storage_identifier") != "mcap":  # e.g. sqlite3 (rosbag2)
        for _ in iter_messages(path):
            pass
        return
    for file in _storage_files(path):
        try:
            with file.open("rb") as fh:
                # Chunks whole (not parsed message by message): their CRC covers the content.
                for record in StreamReader(fh, validate_crcs=True, emit_chunks=True).records:
                    if isinstance(record, Chunk):
                        get_chunk_data_stream(record, validate_crc=True)
        except Exception as exc:
            raise BagError(f"bag {path} is corrupt ({file.name}): {_one_line(exc)}") from None


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def summarize(path: str | os.PathLike) -> BagSummary:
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
        info = _bag_info_yaml(path)
        files = [f.name for f in _storage_files(path)]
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
    path: str | os.PathLike, topics: Iterable[str] | None = None, start_offset_s: float = 0.0
) -> Iterator[BagMessage]:
    """The bag's messages in time order, optionally only some topics and from an offset (s).

    Raises BagError when the bag is missing, truncated or corrupt (also part-way through).
    """
    path = Path(path)
    reader = open_reader(path)
    try:
        wanted = None if topics is None else set(topics)
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        start = reader.start_time + round(start_offset_s * 1e9) if start_offset_s else None
        if not conns:
            return
        try:
            for conn, timestamp, data in reader.messages(connections=conns, start=start):
                yield BagMessage(conn.topic, conn.msgtype, timestamp, bytes(data))
        except BagError:
            raise
        except Exception as exc:
            raise BagError(f"bag {path} is corrupt: {_one_line(exc)}") from None
    finally:
        reader.close()


def read_messages(
    path: str | os.PathLike, topics: Iterable[str] | None = None, decode: bool = True
) -> list[tuple[str, int, Any]]:
    """All (topic, timestamp_ns, message) of a bag; message is a rosbags object if decode."""
    store = typestore()
    return [
        (m.topic, m.timestamp_ns, deserialize(m.msgtype, m.data, store) if decode else m.data)
        for m in iter_messages(path, topics)
    ]


# --------------------------------------------------------------------------------------------
# Recovery after a hard kill


def _is_finished(path: Path) -> bool:
    """Whether an MCAP file ends with its footer's magic (a writer closed it)."""
    with path.open("rb") as fh:
        if fh.read(8) != MCAP_MAGIC:
            raise BagError(f"{path} is not an MCAP file")
        fh.seek(0, os.SEEK_END)
        if fh.tell() < 16:
            return False
        fh.seek(-8, os.SEEK_END)
        return fh.read(8) == MCAP_MAGIC


def _mcap_records(path: Path) -> Iterator[Any]:
    """The records of an MCAP file up to its first incomplete or damaged one (chunks whole)."""
    from mcap.stream_reader import StreamReader

    with path.open("rb") as fh:
        try:
            yield from StreamReader(fh, validate_crcs=True).records
        except Exception:  # noqa: S110 - an incomplete last record ends the readable prefix
            return


def recover_bag(path: str | os.PathLike) -> BagSummary:
    """Make a bag whose recorder was killed readable: finish its MCAP files, write metadata.

    Unfinished files are rewritten, streaming, with every message up to the last complete
    chunk (the original is replaced only after the rewrite succeeded); finished files are kept.
    Returns the summary of the recovered bag. Raises BagError if nothing can be recovered.
    """
    from mcap.records import Channel, Message, Schema

    path = Path(path)
    if not path.is_dir():
        raise BagError(f"no bag folder at {path}")
    files = sorted(path.glob("*.mcap"), key=_split_index)
    if not files:
        raise BagError(f"no .mcap files in {path}")
    writer = BagWriter.__new__(BagWriter)  # its topic and metadata bookkeeping, no new folder
    writer.path = path
    writer._init_state()
    for mcap_path in files:
        finished = _is_finished(mcap_path)
        out = None
        tmp = mcap_path.with_suffix(".mcap.recovering")
        if not finished:
            tmp.unlink(missing_ok=True)
            out = _McapFile(tmp, CHUNK_SIZE_BYTES)
        schemas: dict[int, Any] = {}
        topic_of: dict[int, str] = {}  # channel id in this file -> topic
        in_out: set[str] = set()  # topics declared in the rewritten file
        stats = _FileStats(mcap_path.name)
        for record in _mcap_records(mcap_path):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                schema = schemas.get(record.schema_id)
                if schema is None:
                    continue
                topic_of[record.id] = record.topic
                if record.topic not in writer.topics:
                    qos_text = record.metadata.get("offered_qos_profiles", "")
                    conn = Connection(
                        id=len(writer.topics) + 1,
                        topic=record.topic,
                        msgtype=schema.name,
                        msgdef=MessageDefinition(MessageDefinitionFormat.MSG, schema.data.decode()),
                        digest=_digest(schema.name),
                        msgcount=0,
                        ext=ConnectionExtRosbag2(
                            record.message_encoding or "cdr",
                            parse_qos(qos_text) if qos_text else [],
                        ),
                        owner=writer,
                    )
                    writer.topics[record.topic] = _Topic(conn, qos_text)
            elif isinstance(record, Message) and record.channel_id in topic_of:
                topic = writer.topics[topic_of[record.channel_id]]
                if out is not None:
                    if topic.connection.topic not in in_out:
                        if all(
                            topic.connection.msgtype != writer.topics[t].connection.msgtype
                            for t in in_out
                        ):
                            out.add_msgtype(topic.connection)
                        out.add_connection(topic.connection, topic.qos_text)
                        in_out.add(topic.connection.topic)
                    out.write(topic.connection, record.log_time, record.data)
                topic.count += 1
                stats.count += 1
                stats.start_ns = min(stats.start_ns, record.log_time)
                stats.end_ns = max(stats.end_ns, record.log_time)
        writer.files.append(stats)
        if out is not None:
            stream = StringIO()
            writer._yaml.dump(writer._metadata([stats]), stream)
            out.close(BAG_VERSION, stream.getvalue().strip())
            tmp.replace(mcap_path)
    if not writer.message_count:
        raise BagError(f"nothing recoverable in {path}: no complete chunk was written")
    write_metadata(path, writer._metadata(writer.files))
    return summarize(path)


def _split_index(p: Path) -> tuple[int, str]:
    stem = p.stem.rsplit("_", 1)
    return (int(stem[1]) if len(stem) == 2 and stem[1].isdigit() else 0, p.name)


def _digest(msgtype: str) -> str:
    store = typestore()
    return store.hash_rihs01(msgtype) if ensure_type(msgtype, store) else ""


# --------------------------------------------------------------------------------------------
# The graph's topics (DESIGN section 4), for writers without ROS (the in-process simulator)

#: Message type of each of the graph's topics; `<cable>` is a_left, a_right, b_left or b_right.
GRAPH_TOPIC_TYPES = {
    "/bridge/anchorage/<cable>": "bridge_msgs/msg/AnchorageState",
    "/bridge/tendon/<cable>/command": "bridge_msgs/msg/TendonCommand",
    "/bridge/tendon/<cable>/law": "bridge_msgs/msg/TendonLaw",
    "/bridge/deck/midspan": "bridge_msgs/msg/DeckState",
    "/bridge/wind": "bridge_msgs/msg/WindState",
    "/bridge/monitor/status": "bridge_msgs/msg/MonitorStatus",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/clock": "rosgraph_msgs/msg/Clock",
}
CABLE_IDS = ("a_left", "a_right", "b_left", "b_right")
#: Graph topics published latched (transient-local durability): a recorder subscribes to
#: them the same way, so that it still gets what was published before it subscribed.
LATCHED_TOPIC_PATTERNS = frozenset({"/bridge/tendon/<cable>/law"})


def graph_topic_type(topic: str) -> str:
    """The message type of one of the graph's topics (DESIGN section 4); BagError otherwise."""
    for pattern, msgtype in GRAPH_TOPIC_TYPES.items():
        if "<cable>" not in pattern:
            if topic == pattern:
                return msgtype
            continue
        head, tail = pattern.split("<cable>")
        if (
            topic.startswith(head)
            and topic.endswith(tail)
            and topic[len(head) : len(topic) - len(tail)] in CABLE_IDS
        ):
            return msgtype
    raise BagError(f"{topic} is not one of the graph's topics")


def header(t_s: float, frame_id: str) -> dict[str, Any]:
    """A std_msgs/Header as a dict for build_message: stamp t_s (s), frame_id."""
    return {"stamp": time_from_s(t_s), "frame_id": frame_id}


def write_graph_message(
    writer: BagWriter,
    topic: str,
    t_s: float,
    fields: Mapping[str, Any],
) -> None:
    """Write one graph message from plain numbers, stamped with bag time t_s (s).

    fields are the message's fields as a dict (a 'header' is made from t_s and the topic's usual
    frame id when absent). The graph's topics are reliable with a deep keep-last history, as the
    nodes publish them. Example: ``write_graph_message(w, "/bridge/wind", 1.25,
    {"height_m": 16.0, "mean_speed_mps": 45.0, "u_fluctuation_mps": 1.2})``.
    """
    msgtype = graph_topic_type(topic)
    values = dict(fields)
    if msgtype.startswith("bridge_msgs/") or msgtype == "diagnostic_msgs/msg/DiagnosticArray":
        values.setdefault("header", header(t_s, _frame_id(topic)))
    elif msgtype == "rosgraph_msgs/msg/Clock":
        values.setdefault("clock", time_from_s(t_s))
    writer.write_message(topic, msgtype, round(t_s * 1e9), values)


def _frame_id(topic: str) -> str:
    """Frame ids of bridge_msgs (the .msg files): anchorage_<cable>, tendon_<cable>, ..."""
    parts = topic.strip("/").split("/")
    if parts[:2] == ["bridge", "anchorage"]:
        return f"anchorage_{parts[2]}"
    if parts[:2] == ["bridge", "tendon"]:
        return f"tendon_{parts[2]}"
    return {
        "/bridge/deck/midspan": "deck_midspan",
        "/bridge/wind": "wind",
        "/bridge/monitor/status": "bridge",
    }.get(topic, "")
