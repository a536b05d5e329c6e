"""Message types of the bags: the typestore, messages from dicts, CDR (de)serialization.

The typestore is bridge_graph.wire's: rosbags' ROS 2 Jazzy store plus bridge_msgs (from its .msg
files: the ament index first, then the source tree) and any interface package found on
AMENT_PREFIX_PATH, so that bags are written and read without rclpy. :func:`build_message` makes
rosbags message objects from plain dicts (what the in-process simulator has); :func:`serialize`
and :func:`deserialize` turn them into CDR bytes and back; :func:`graph_topic_type` gives a graph
topic's type (from bridge_graph.contract). :class:`BagError` is the error of every bag module.

Time stamps are nanoseconds (int) or seconds (float), as named.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

from bridge_graph import contract, wire
from bridge_graph.wire import ensure_type as ensure_type  # the bag modules take it from here


class BagError(Exception):
    """A user-facing bag problem (missing, truncated, corrupt, exists already): one clear line."""


def one_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type's name when it has none)."""
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def typestore() -> Typestore:
    """The ROS 2 Jazzy typestore plus bridge_msgs, built once (bridge_graph.wire); BagError if
    bridge_msgs' definitions are not found."""
    try:
        return wire.typestore()
    except wire.WireError as exc:
        raise BagError(str(exc)) from exc


_DEFAULTS = {"bool": False, "string": "", "wstring": "", "float32": 0.0, "float64": 0.0}
#: numpy dtype of each ROS 2 base type that is a number or a boolean.
NUMPY_DTYPES = {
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
    sec, nanosec = contract.split_stamp(t_ns)
    return {"sec": sec, "nanosec": nanosec}


def time_from_s(t_s: float) -> dict[str, int]:
    """builtin_interfaces/Time fields of a time in seconds (rounded to the nanosecond)."""
    return time_from_ns(contract.s_to_stamp_ns(t_s))


def graph_topic_type(topic: str) -> str:
    """The message type of one of the graph's topics (bridge_graph.contract); BagError if the
    topic is not one of them."""
    msgtype = contract.topic_type(topic)
    if msgtype is None:
        raise BagError(f"{topic} is not one of the graph's topics")
    return msgtype


def header(t_s: float, frame_id: str) -> dict[str, Any]:
    """A std_msgs/Header as a dict for build_message: stamp t_s (s), frame_id."""
    return {"stamp": time_from_s(t_s), "frame_id": frame_id}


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


def _field_value(desc: tuple[Any, ...], value: Any, store: Typestore) -> Any:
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
    if subtype == Nodetype.BASE and subarg[0] in NUMPY_DTYPES:
        arr: np.ndarray = np.asarray([] if value is None else value, dtype=NUMPY_DTYPES[subarg[0]])
        if nodetype == Nodetype.ARRAY and value is None:
            arr = np.zeros(size, dtype=NUMPY_DTYPES[subarg[0]])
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
