"""Write rosbag2 bags (metadata.yaml + MCAP storage) with rosbags, without rclpy.

A bag is a folder ``NAME/`` holding ``metadata.yaml`` (rosbag2 format version 9, ROS 2 Jazzy) and
one or more MCAP files ``NAME_0.mcap``, ``NAME_1.mcap``, ... (rosbag2's split naming) with every
message definition embedded (schema encoding ``ros2msg``): the layout ``ros2 bag play``, Foxglove
and the mcap tools open (tested with rosbags' Reader and the mcap library's ROS 2 decoder; no
rosbag2 install exists here to try ``ros2 bag play`` itself).

:class:`BagWriter` takes raw CDR bytes (what a ``raw=True`` subscription delivers) or message
objects / plain dicts (the in-process simulator: :func:`write_graph_message` writes the graph's
topics from plain numbers, no rclpy needed). It splits by size or duration and refuses to
overwrite. A chunk is closed at ``chunk_size_bytes``, or once it is ``chunk_interval_s`` old
(wall time: at the next write, or at :meth:`BagWriter.flush`, which the recorder calls on a
timer), and flushed to the OS with a CRC, so a hard-killed recorder loses at most the last open
chunk (bridge_monitor.bag_recovery makes the rest readable).

A full disk (or any other write error) loses no more than that either: the writer keeps
``RESERVE_BYTES`` of disk in reserve in the bag folder (``.space_reserve``); on a write error
it frees the reserve, cuts the file back to its last complete chunk, writes the summary and
metadata.yaml for what the file holds, and raises :class:`BagWriteError`, whose message says so
in one line. A closed writer refuses further writes.

Time stamps are nanoseconds (int); durations in the API are seconds unless named ``_ns``.
"""

from __future__ import annotations

import contextlib
import os
import struct
import time
import zlib
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from io import BytesIO, StringIO
from pathlib import Path
from typing import Any, cast

import numpy as np
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk, write_record, write_string
from rosbags.typesys.store import Typestore
from ruamel.yaml import YAML

from bridge_graph import contract
from bridge_monitor.bag_types import (
    BagError,
    ensure_type,
    graph_topic_type,
    header,
    serialize,
    time_from_s,
    typestore,
)

#: rosbag2 metadata version written (9 = Jazzy; Humble reads only up to 8).
BAG_VERSION = 9
#: Default chunk size, bytes: the most a hard kill can lose at high message rates.
CHUNK_SIZE_BYTES = 256 * 1024
#: Default longest wall time a chunk stays open, s: the most a hard kill can lose at low rates.
CHUNK_INTERVAL_S = 1.0
MCAP_MAGIC = b"\x89MCAP0\r\n"
#: Disk kept free in the bag folder while recording, bytes: room for the summary (schemas,
#: channels, about 60 bytes of chunk index per chunk) and metadata.yaml when the disk fills.
RESERVE_BYTES = 1024 * 1024
RESERVE_NAME = ".space_reserve"


class BagWriteError(BagError):
    """Writing failed (disk full, I/O error); the bag was closed with what it holds."""


class BagExistsError(BagError):
    """The output bag path exists already; bags are never overwritten."""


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


class McapFile(McapWriter):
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
        self.bio.flush()
        self._commit()

    def _commit(self) -> None:
        """Remember what the file holds now that it reached the OS (the point a rollback cuts
        back to): its length, message counts per channel, first and last stamp."""
        self.committed_bytes = self.bio.tell()
        self.committed_stats = dict(self.channel_stats)
        self.committed_times = (self.message_start_time, self.message_end_time)
        self.committed_chunks = len(self.chunks)

    def rollback(self) -> int:
        """After a failed write: cut the file back to its last complete chunk, forget the
        messages after it, and reopen it for the summary. Returns the messages forgotten."""
        fd = os.dup(self.bio.fileno())
        with contextlib.suppress(OSError):
            self.bio.close()  # its buffer cannot reach the disk: dropped with the file object
        os.ftruncate(fd, self.committed_bytes)
        self.bio = os.fdopen(fd, "wb")  # no truncation: the fd is already open
        self.bio.seek(self.committed_bytes)
        forgotten = sum(self.channel_stats.values()) - sum(self.committed_stats.values())
        self.channel_stats = {c: self.committed_stats.get(c, 0) for c in self.channel_stats}
        self.message_start_time, self.message_end_time = self.committed_times
        del self.chunks[self.committed_chunks :]
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        self.count = sum(self.channel_stats.values())
        return forgotten

    def close_without_summary(self) -> None:
        """Close a file whose summary could not be written: its complete chunks stay (what
        bag_recovery reads)."""
        fd = os.dup(self.bio.fileno())
        with contextlib.suppress(OSError):
            self.bio.close()
        os.ftruncate(fd, self.committed_bytes)
        os.close(fd)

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
            entries = [
                m.astype("<u8").tobytes()  # a block's (log time, offset) rows
                if isinstance(m, np.ndarray)
                else struct.pack("<QQ", *m)
                for m in msgs
            ]
            rec = BytesIO()
            size = sum(len(e) for e in entries)
            rec.write(struct.pack("<HI", cid, size))
            for entry in entries:
                rec.write(entry)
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
        self.bio.flush()  # the chunk and its message index reach the OS: they survive a kill
        self.chunks.append(rec)
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        self.chunk_opened = time.monotonic()
        self._commit()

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
        # the Message record (op 0x05) write_record gives: op, length, channel id, sequence 0,
        # log and publish time, data; in one pack
        chunk.bio.write(
            MESSAGE_RECORD_HEAD.pack(
                0x05,
                _RECORD_LENGTH_BEYOND_DATA + len(data),
                connection.id,
                0,
                timestamp,
                timestamp,
            )
        )
        chunk.bio.write(data)
        if chunk.bio.tell() >= self.chunk_size_bytes:
            self.close_chunk()

    def write_records(
        self, cids: np.ndarray, log_ns: np.ndarray, records: np.ndarray, ends: np.ndarray
    ) -> None:
        """Write many complete message records at once: the bytes and the chunking that
        `write` gives them one by one (a chunk closes after the record that takes it to
        chunk_size_bytes). cids, log_ns: each record's channel id and log time (ns);
        records: the records' bytes back to back (uint8); ends: each record's end offset in
        `records` (bytes)."""
        n = int(cids.size)
        if n == 0:
            return
        self.message_start_time = min(int(log_ns.min()), self.message_start_time)
        self.message_end_time = max(int(log_ns.max()), self.message_end_time)
        ids, counts = np.unique(cids, return_counts=True)
        for cid, count in zip(ids.tolist(), counts.tolist(), strict=True):
            self.channel_stats[cid] += count
        self.count += n
        starts = np.empty(n, dtype=np.int64)
        starts[0] = 0
        starts[1:] = ends[:-1]
        a = 0
        while a < n:
            chunk = self.chunk
            base = chunk.bio.tell()
            # the first record whose end takes the chunk to its size closes it
            b = int(np.searchsorted(ends, self.chunk_size_bytes - base + starts[a], "left"))
            b = min(b + 1, n)
            ts = log_ns[a:b]
            chunk.message_start_time = min(int(ts.min()), chunk.message_start_time)
            chunk.message_end_time = max(int(ts.max()), chunk.message_end_time)
            offs = base + starts[a:b] - starts[a]
            sel = cids[a:b]
            _, first = np.unique(sel, return_index=True)
            for cid in sel[np.sort(first)].tolist():  # in order of first appearance
                mask = sel == cid
                index = np.column_stack([ts[mask], offs[mask]])
                chunk.msgs[cid].append(cast(Any, index))  # rows, not one (time, offset)
            chunk.bio.write(records[starts[a] : ends[b - 1]].data)
            if chunk.bio.tell() >= self.chunk_size_bytes:
                self.close_chunk()
            a = b

    def pending(self) -> bool:
        return bool(self.chunk.msgs)

    def size_bytes(self) -> int:
        return self.bio.tell() + self.chunk.bio.tell()


@dataclass
class BagTopic:
    """A topic of a bag being written: its connection, QoS (metadata YAML) and message count."""

    connection: Connection
    qos_text: str
    count: int = 0


@dataclass
class FileStats:
    """A storage file of a bag being written: name, first and last stamp (ns), message count."""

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
        path: str | os.PathLike[str],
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
        self.max_bag_duration_ns = contract.s_to_stamp_ns(max_bag_duration_s)
        self.chunk_size_bytes = int(chunk_size_bytes)
        self.chunk_interval_s = float(chunk_interval_s)
        self.store = store or typestore()
        self.topics: dict[str, BagTopic] = {}
        self.files: list[FileStats] = []
        self._file: McapFile | None = None
        #: rosbag2's custom_data of metadata.yaml (string to string), written at close
        self.custom_data: dict[str, str] = {}
        #: why the bag was closed early (a write error), or None
        self.failure: str | None = None
        self._closed_counts: dict[str, int] = {}  # per topic, in the files already closed
        self._yaml = YAML(typ="safe")
        self._yaml.default_flow_style = False

    @classmethod
    def for_existing(cls, path: str | os.PathLike[str]) -> BagWriter:
        """A writer's topic and metadata bookkeeping for a bag folder that exists (no file is
        opened): what recovery fills in from the files it reads."""
        writer = cls.__new__(cls)
        writer.path = Path(path)
        writer._init_state()
        return writer

    # context manager
    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def is_open(self) -> bool:
        """Whether the bag takes messages (opened, not closed, no write error)."""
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
        try:
            reserve_disk(self.path / RESERVE_NAME, RESERVE_BYTES)
            self._open_file()
        except OSError as exc:
            raise BagWriteError(
                f"cannot write bag {self.path}: {exc.strerror or exc} (need at least "
                f"{RESERVE_BYTES // 1024} KiB free)"
            ) from None

    def _open_file(self) -> None:
        name = f"{self.path.name}_{len(self.files)}.mcap"
        self._file = McapFile(self.path / name, self.chunk_size_bytes)
        self.files.append(FileStats(name))
        self._committed_file = FileStats(name)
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
        self.topics[topic] = BagTopic(connection, stream.getvalue().strip())
        if all(t.connection.msgtype != msgtype for t in list(self.topics.values())[:-1]):
            self._file.add_msgtype(connection)
        self._file.add_connection(connection, self.topics[topic].qos_text)

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Write one message's CDR bytes, received (or sampled) at timestamp_ns.

        Raises BagWriteError (the bag closed with what it holds) when the disk refuses."""
        if self._file is None:
            raise BagError(self.failure or "bag is not open")
        try:
            self._write(topic, timestamp_ns, data)
        except OSError as exc:
            self._fail(exc)

    def _write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        assert self._file is not None  # write() checked
        entry = self.topics.get(topic)
        if entry is None:
            raise BagError(f"topic {topic} was not added")
        stats = self.files[-1]
        if stats.count and (
            (self.max_bag_duration_ns and timestamp_ns - stats.start_ns >= self.max_bag_duration_ns)
            or (self.max_bag_size_bytes and self._file.size_bytes() >= self.max_bag_size_bytes)
        ):
            self._close_file()
            try:
                self._open_file()
            except OSError as exc:
                with contextlib.suppress(OSError):
                    write_metadata(self.path, self.metadata(self.files))
                self.failure = (
                    f"writing bag {self.path} failed ({exc.strerror or exc}): could not start "
                    f"its file {len(self.files)}; closed it with the {self.message_count} "
                    "messages of the files before"
                )
                raise BagWriteError(self.failure) from None
            stats = self.files[-1]
        timestamp_ns = int(timestamp_ns)
        entry.count += 1
        stats.count += 1
        stats.start_ns = min(stats.start_ns, timestamp_ns)
        stats.end_ns = max(stats.end_ns, timestamp_ns)
        chunks = len(self._file.chunks)
        self._file.write(entry.connection, timestamp_ns, data)
        if time.monotonic() - self._file.chunk_opened >= self.chunk_interval_s:
            self._file.close_chunk()
        if len(self._file.chunks) != chunks:
            self._committed_file = FileStats(stats.path, stats.start_ns, stats.end_ns, stats.count)

    def write_rows(
        self, topics: Sequence[str], timestamps_ns: np.ndarray, payloads: Sequence[np.ndarray]
    ) -> None:
        """Write n rows of messages at once: row i holds one message on each of `topics`, in
        that order, all logged at timestamps_ns[i] (int64 ns); payloads[j] is a uint8 array
        (n, size_j) of the CDR bytes of topic j's messages (fixed size per topic).

        The file is byte for byte what `write` called for each message in the same order
        gives, chunk boundaries included, except that a chunk older than chunk_interval_s is
        closed only after the rows (the wall-time bound is checked once per call). With a
        split limit set, the messages go through `write` one by one. Raises BagWriteError as
        write() does."""
        if self._file is None:
            raise BagError(self.failure or "bag is not open")
        ts = np.asarray(timestamps_ns, dtype=np.int64)
        n, k = int(ts.size), len(topics)
        if len(payloads) != k or any(p.shape[0] != n for p in payloads):
            raise BagError("write_rows: one payload array of n rows per topic")
        if n == 0:
            return
        if self.max_bag_size_bytes or self.max_bag_duration_ns:
            for i in range(n):
                for topic, p in zip(topics, payloads, strict=True):
                    self.write(topic, int(ts[i]), p[i].tobytes())
            return
        entries = []
        for topic in topics:
            entry = self.topics.get(topic)
            if entry is None:
                raise BagError(f"topic {topic} was not added")
            entries.append(entry)
        records = message_record_rows(
            [e.connection.id for e in entries], ts, [np.asarray(p, np.uint8) for p in payloads]
        )
        sizes = np.array([_RECORD_HEADER + p.shape[1] for p in payloads], dtype=np.int64)
        ends = np.cumsum(np.tile(sizes, n))
        cids = np.tile(np.array([e.connection.id for e in entries], dtype=np.int64), n)
        log = np.repeat(ts, k)
        try:
            chunks = len(self._file.chunks)
            self._file.write_records(cids, log, records.reshape(-1), ends)
            for entry in entries:
                entry.count += n
            stats = self.files[-1]
            stats.count += n * k
            stats.start_ns = min(stats.start_ns, int(ts.min()))
            stats.end_ns = max(stats.end_ns, int(ts.max()))
            if time.monotonic() - self._file.chunk_opened >= self.chunk_interval_s:
                self._file.close_chunk()
            if len(self._file.chunks) != chunks:
                self._committed_file = FileStats(
                    stats.path, stats.start_ns, stats.end_ns, stats.count
                )
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        """A write failed: close the bag with its complete chunks, then raise BagWriteError."""
        assert self._file is not None  # called from a write
        file = self._file
        with contextlib.suppress(OSError):
            (self.path / RESERVE_NAME).unlink()
        forgotten = file.rollback()
        self.files[-1] = self._committed_file
        by_id = {t.connection.id: t for t in self.topics.values()}
        for cid, count in file.channel_stats.items():
            topic = by_id[cid]
            topic.count = self._closed_counts.get(topic.connection.topic, 0) + count
        held = self.message_count
        why = exc.strerror or str(exc)
        try:
            self.close()
            closed = f"closed it with the {held} messages of its complete chunks"
        except OSError:
            with contextlib.suppress(OSError):
                file.close_without_summary()
            self._file = None
            closed = (
                f"could not close it ({held} messages in complete chunks): free some space, "
                f"then run: ros2 bag reindex {self.path}"
            )
        self.failure = (
            f"writing bag {self.path} failed ({why}): {closed}; the last {forgotten} messages "
            "(its open chunk) are lost"
        )
        raise BagWriteError(self.failure) from None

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
        """Close the open chunk if it is older than chunk_interval_s (or force): kill-safe.

        Raises BagWriteError as write() does."""
        if (
            self._file is not None
            and self._file.pending()
            and (force or time.monotonic() - self._file.chunk_opened >= self.chunk_interval_s)
        ):
            try:
                self._file.close_chunk()
            except OSError as exc:
                self._fail(exc)
            stats = self.files[-1]
            self._committed_file = FileStats(stats.path, stats.start_ns, stats.end_ns, stats.count)

    def metadata(self, files: list[FileStats]) -> dict[str, Any]:
        """The rosbag2_bagfile_information of files (each file's own, or the bag's)."""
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
                        "offered_qos_profiles": dump_qos_v9(_offered_qos(t.connection)),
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
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": "jazzy",
        }

    def metadata_text(self, files: list[FileStats]) -> str:
        """metadata(files) as YAML text (what an MCAP file's metadata record holds)."""
        stream = StringIO()
        self._yaml.dump(self.metadata(files), stream)
        return stream.getvalue().strip()

    def _close_file(self) -> None:
        assert self._file is not None
        self._file.close(BAG_VERSION, self.metadata_text([self.files[-1]]))
        self._file = None
        for t in self.topics.values():
            self._closed_counts[t.connection.topic] = t.count

    def close(self) -> None:
        """Finish the MCAP file (summary, footer) and write metadata.yaml. Idempotent."""
        if self._file is None:
            return
        self._close_file()
        write_metadata(self.path, self.metadata(self.files))
        with contextlib.suppress(OSError):
            (self.path / RESERVE_NAME).unlink()


#: An MCAP message record before its data: opcode (1), record length (8), channel id (2),
#: sequence (4), log time (8), publish time (8); 31 bytes.
MESSAGE_RECORD_HEAD = struct.Struct("<BQHIQQ")
_RECORD_HEADER = MESSAGE_RECORD_HEAD.size
#: What a message record's length field counts besides the data: the head after the opcode
#: and the length itself (22 bytes).
_RECORD_LENGTH_BEYOND_DATA = _RECORD_HEADER - 9


def message_record_rows(
    channel_ids: Sequence[int], timestamps_ns: np.ndarray, payloads: Sequence[np.ndarray]
) -> np.ndarray:
    """MCAP message records (opcode 0x05) of n rows of messages, as rosbags' McapWriter writes
    them (sequence 0, publish time = log time): a uint8 array (n, row bytes) whose row i is
    the records of payloads[0][i], payloads[1][i], ... on channel_ids, logged at
    timestamps_ns[i]."""
    n = int(timestamps_ns.size)
    sizes = [int(p.shape[1]) for p in payloads]
    row = np.zeros((n, sum(sizes) + _RECORD_HEADER * len(sizes)), dtype=np.uint8)
    stamps = np.ascontiguousarray(timestamps_ns, dtype="<u8").view(np.uint8).reshape(n, 8)
    at = 0
    for cid, size, data in zip(channel_ids, sizes, payloads, strict=True):
        head = struct.pack("<BQHI", 0x05, _RECORD_LENGTH_BEYOND_DATA + size, cid, 0)
        row[:, at : at + 15] = np.frombuffer(head, dtype=np.uint8)
        row[:, at + 15 : at + 23] = stamps
        row[:, at + 23 : at + 31] = stamps
        row[:, at + 31 : at + 31 + size] = data
        at += _RECORD_HEADER + size
    return row


def _offered_qos(connection: Connection) -> list[Qos]:
    """The offered QoS profiles of one of this writer's (rosbag2) connections."""
    ext = connection.ext
    assert isinstance(ext, ConnectionExtRosbag2)  # BagWriter.add_topic makes only these
    return ext.offered_qos_profiles


def reserve_disk(path: Path, size_bytes: int) -> None:
    """Hold size_bytes of disk in a file (allocated, not sparse) until it is deleted."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        try:
            os.posix_fallocate(fd, 0, size_bytes)
        except OSError as exc:
            if exc.errno not in (95, 22):  # EOPNOTSUPP, EINVAL: a file system without it
                raise
            os.write(fd, bytes(size_bytes))
    finally:
        os.close(fd)


def write_metadata(bag: Path, info: dict[str, Any]) -> None:
    """Write bag/metadata.yaml atomically (tmp file + rename)."""
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    stream = StringIO()
    yaml.dump({"rosbag2_bagfile_information": info}, stream)
    tmp = bag / "metadata.yaml.tmp"
    tmp.write_text(stream.getvalue(), "utf8")
    tmp.replace(bag / "metadata.yaml")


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
    if topic == contract.CLOCK_TOPIC:
        values.setdefault("clock", time_from_s(t_s))
    else:  # every other graph message has a header
        values.setdefault("header", header(t_s, contract.frame_of(topic)))
    writer.write_message(topic, msgtype, contract.s_to_stamp_ns(t_s), values)
