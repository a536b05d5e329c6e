"""The graph's topics of a bag as typed per-topic arrays, read in one pass.

:func:`read_graph_bag` reads the graph's data topics (bridge_graph.contract's, /clock aside)
that a bag records with the contract's message type. Each becomes a :class:`TopicArrays`, in bag
order: the header stamps and the bag times (ns, int64) and every scalar field of the message
type (numbers and booleans, under their field names, each with its own dtype). The low-rate
topics whose messages carry strings and sequences (monitor status, diagnostics, tendon laws)
keep their decoded messages as well. bridge-report (report_data) and bridge-identify read bags
with it.
"""

from __future__ import annotations

import operator
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

from bridge_graph import contract
from bridge_monitor import bag_reader, bag_types

#: Topics read: the graph's, but /clock (it carries only the time).
DATA_PATTERNS = frozenset(p for p in contract.TOPIC_TYPES if p != contract.CLOCK_TOPIC)
#: Topics whose decoded messages are kept beside their arrays (low rate; strings, sequences).
KEPT_PATTERNS = frozenset(
    {contract.MONITOR_STATUS_TOPIC, contract.DIAGNOSTICS_TOPIC, contract.LAW_PATTERN}
)
#: Messages between two progress calls.
PROGRESS_EVERY = 2000


@dataclass(frozen=True)
class TopicArrays:
    """The messages of one topic as columns, in bag order.

    stamp_ns: header stamps (ns, int64); log_ns: bag times (ns, int64); fields: every scalar
    field of the message type by name (its own dtype: float64, uint8, bool, ...); messages: the
    decoded messages (rosbags objects) of the topics in KEPT_PATTERNS, else empty.
    """

    stamp_ns: np.ndarray
    log_ns: np.ndarray
    fields: dict[str, np.ndarray]
    messages: Sequence[Any] = ()

    def __len__(self) -> int:
        return int(self.stamp_ns.size)

    @property
    def t_s(self) -> np.ndarray:
        """Header stamps, s."""
        return self.stamp_ns / contract.NS_PER_S

    def col(self, name: str) -> np.ndarray:
        """A field as float64 (booleans 0/1)."""
        return np.asarray(self.fields[name], dtype=float)

    def col_or_nan(self, name: str) -> np.ndarray:
        """col(name), or NaN for every message where the bag's type has no such field (a bag
        recorded before the field was added)."""
        if name not in self.fields:
            return np.full(len(self), np.nan)
        return self.col(name)


@dataclass
class GraphBag:
    """A bag's graph topics as arrays, with the counts and types of all its topics."""

    path: Path
    #: messages and message type of every topic of the bag (graph topic or not)
    topic_counts: dict[str, int] = field(default_factory=dict)
    topic_types: dict[str, str] = field(default_factory=dict)
    #: the graph topics read, by their names in the contract (present in the bag with the
    #: contract's type), also when the graph ran under a namespace
    topics: dict[str, TopicArrays] = field(default_factory=dict)
    #: the ROS namespace the graph ran under ("" for the root): its topics are /NAME/bridge/...
    namespace: str = ""

    def topic(self, name: str) -> TopicArrays:
        """The arrays of a graph topic; empty (with the type's fields) if the bag lacks it."""
        if name in self.topics:
            return self.topics[name]
        msgtype = contract.topic_type(name)
        if msgtype is None:
            raise KeyError(f"{name} is not one of the graph's topics")
        return _Columns(_scalar_fields(bag_types.typestore(), msgtype), False).arrays()


def _scalar_fields(store: Typestore, msgtype: str) -> dict[str, type]:
    """Name -> numpy dtype of the scalar number and boolean fields of msgtype."""
    out = {}
    for name, (nodetype, arg) in store.fielddefs[msgtype][1]:
        if nodetype == Nodetype.BASE and arg[0] in bag_types.NUMPY_DTYPES:
            out[name] = bag_types.NUMPY_DTYPES[arg[0]]
    return out


class _Columns:
    """Rows of one topic being read (stamps, bag times, scalar fields, kept messages)."""

    def __init__(self, dtypes: dict[str, type], keep: bool) -> None:
        self.dtypes = dtypes
        self.keep = keep
        self.stamps: list[int] = []
        self.logs: list[int] = []
        self.rows: list[tuple[Any, ...]] = []
        self.messages: list[Any] = []
        names = tuple(dtypes)
        # (attrgetter of several names gives a tuple; of one, the value itself)
        self.values: Callable[[Any], tuple[Any, ...]] = (
            operator.attrgetter(*names)
            if len(names) > 1
            else lambda msg: tuple(getattr(msg, n) for n in names)
        )

    def add(self, log_ns: int, msg: Any) -> None:
        self.stamps.append(contract.time_ns(msg.header.stamp))
        self.logs.append(log_ns)
        self.rows.append(self.values(msg))
        if self.keep:
            self.messages.append(msg)

    def arrays(self) -> TopicArrays:
        columns = list(zip(*self.rows, strict=True)) if self.rows else [()] * len(self.dtypes)
        return TopicArrays(
            np.asarray(self.stamps, dtype=np.int64),
            np.asarray(self.logs, dtype=np.int64),
            {
                name: np.asarray(col, dtype=dtype)
                for (name, dtype), col in zip(self.dtypes.items(), columns, strict=True)
            },
            self.messages,
        )


def read_graph_bag(
    path: str | os.PathLike[str], progress: Callable[[int, int], None] | None = None
) -> GraphBag:
    """Read the graph's data topics of a bag in one pass; progress(done, total) every
    PROGRESS_EVERY messages and at the end. Raises BagError (one line) for a missing,
    unfinished, truncated or corrupt bag."""
    path = Path(path)
    reader = bag_reader.open_reader(path)  # one open: rosbags parses every topic's QoS YAML
    try:
        graph = GraphBag(path)
        for conn in reader.connections:
            graph.topic_counts[conn.topic] = graph.topic_counts.get(conn.topic, 0) + conn.msgcount
            graph.topic_types[conn.topic] = conn.msgtype
        graph.namespace, names = _graph_names(path, reader.connections)
        conns = [c for c in reader.connections if c.topic in names]
        store = bag_types.typestore()
        columns = {
            c.topic: _Columns(
                _scalar_fields(store, c.msgtype),
                contract.pattern_of(names[c.topic]) in KEPT_PATTERNS,
            )
            for c in conns
        }
        total = sum(c.msgcount for c in conns)
        messages = bag_reader.messages_of(path, reader, columns)
        for done, m in enumerate(messages, 1):
            if progress is not None and done % PROGRESS_EVERY == 0:
                progress(done, total)
            columns[m.topic].add(m.timestamp_ns, bag_types.deserialize(m.msgtype, m.data, store))
    except bag_types.BagError:
        raise
    except (AttributeError, TypeError) as exc:  # a message without the fields of its type
        raise bag_types.BagError(f"bag {path}: unexpected message content ({exc})") from None
    except Exception as exc:  # rosbags raises several types for damaged storage
        raise bag_types.BagError(f"bag {path} is corrupt: {bag_types.one_line(exc)}") from None
    finally:
        reader.close()
    graph.topics = {names[topic]: cols.arrays() for topic, cols in columns.items()}
    if progress is not None:
        progress(total, total)
    return graph


def _graph_names(path: Path, connections: Any) -> tuple[str, dict[str, str]]:
    """(namespace, {bag topic: its name in the contract}) of the graph's data topics of a bag
    (with the contract's types); BagError if they come from several namespaces."""
    found: dict[str, dict[str, str]] = {}
    for c in connections:
        split = contract.split_namespace(c.topic)
        if split is None:
            continue
        namespace, name = split
        if contract.pattern_of(name) in DATA_PATTERNS and contract.topic_type(name) == c.msgtype:
            found.setdefault(namespace, {})[c.topic] = name
    if len(found) > 1:
        listed = ", ".join(ns or "/" for ns in sorted(found))
        raise bag_types.BagError(
            f"bag {path} holds the graph topics of several namespaces ({listed}); record one "
            "bridge per bag (bridge-run --namespace NAME records only its own)"
        )
    return next(iter(found.items()), ("", {}))
