"""Check and recover a bag's storage at the record level: a killed recorder's bag made readable.

rosbags' reader needs a finished MCAP file (summary + footer) and ``metadata.yaml``, which only a
proper close writes. :func:`recover_bag` (``ros2 bag reindex BAG`` here) reads each unfinished
file record by record with the mcap library's stream reader up to the first incomplete record,
rewrites it as a finished file and writes ``metadata.yaml``. :func:`check_bag` reads every
record of a bag, checking the chunks' CRCs, before it is played.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader, get_chunk_data_stream
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
)
from rosbags.rosbag2.metadata import parse_qos

from bridge_monitor.bag_reader import (
    BagSummary,
    bag_metadata,
    iter_messages,
    open_reader,
    storage_files,
    summarize,
)
from bridge_monitor.bag_types import BagError, ensure_type, one_line, typestore
from bridge_monitor.bag_writer import (
    BAG_VERSION,
    CHUNK_SIZE_BYTES,
    MCAP_MAGIC,
    BagTopic,
    BagWriter,
    FileStats,
    McapFile,
    write_metadata,
)


def check_bag(path: str | os.PathLike[str]) -> None:
    """Read every record of every storage file, checking chunk CRCs; BagError if damaged.

    MCAP files are read with the mcap library's stream reader (CRCs checked where the writer
    set them: ours and rosbag2's do); other storage (sqlite3) is read message by message.
    """
    path = Path(path)
    open_reader(path).close()
    if bag_metadata(path).get("storage_identifier") != "mcap":  # e.g. sqlite3 (rosbag2)
        for _ in iter_messages(path):
            pass
        return
    for file in storage_files(path):
        try:
            with file.open("rb") as fh:
                # Chunks whole (not parsed message by message): their CRC covers the content.
                for record in StreamReader(fh, validate_crcs=True, emit_chunks=True).records:
                    if isinstance(record, Chunk):
                        get_chunk_data_stream(record, validate_crc=True)
        except Exception as exc:
            raise BagError(f"bag {path} is corrupt ({file.name}): {one_line(exc)}") from None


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
    with path.open("rb") as fh:
        try:
            yield from StreamReader(fh, validate_crcs=True).records
        except Exception:  # noqa: S110 - an incomplete last record ends the readable prefix
            return


def recover_bag(path: str | os.PathLike[str]) -> BagSummary:
    """Make a bag whose recorder was killed readable: finish its MCAP files, write metadata.

    Unfinished files are rewritten, streaming, with every message up to the last complete
    chunk (the original is replaced only after the rewrite succeeded); finished files are kept.
    Returns the summary of the recovered bag. Raises BagError if nothing can be recovered.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f"no bag folder at {path}")
    files = sorted(path.glob("*.mcap"), key=_split_index)
    if not files:
        raise BagError(f"no .mcap files in {path}")
    writer = BagWriter.for_existing(path)
    for mcap_path in files:
        finished = _is_finished(mcap_path)
        out = None
        tmp = mcap_path.with_suffix(".mcap.recovering")
        if not finished:
            tmp.unlink(missing_ok=True)
            out = McapFile(tmp, CHUNK_SIZE_BYTES)
        schemas: dict[int, Any] = {}
        topic_of: dict[int, str] = {}  # channel id in this file -> topic
        in_out: set[str] = set()  # topics declared in the rewritten file
        stats = FileStats(mcap_path.name)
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
                    writer.topics[record.topic] = BagTopic(conn, qos_text)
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
            out.close(BAG_VERSION, writer.metadata_text([stats]))
            tmp.replace(mcap_path)
    if not writer.message_count:
        raise BagError(f"nothing recoverable in {path}: no complete chunk was written")
    write_metadata(path, writer.metadata(writer.files))
    return summarize(path)


def _split_index(p: Path) -> tuple[int, str]:
    stem = p.stem.rsplit("_", 1)
    return (int(stem[1]) if len(stem) == 2 and stem[1].isdigit() else 0, p.name)


def _digest(msgtype: str) -> str:
    store = typestore()
    return store.hash_rihs01(msgtype) if ensure_type(msgtype, store) else ""
