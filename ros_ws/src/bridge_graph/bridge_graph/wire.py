"""The graph's messages as bytes: the message definitions and the CDR codec (rosbags).

No rclpy import: the bag modules, the in-process simulator and the nodes' data path share it.

- :func:`typestore` is rosbags' ROS 2 Jazzy typestore plus bridge_msgs (from its .msg files:
  the ament index first, then the source tree), built once; :func:`ensure_type` adds any other
  interface package's type found on AMENT_PREFIX_PATH.
- :class:`Decoder` turns the CDR bytes of one message type into a rosbags message object: a
  dataclass with the same field names, nesting and Python types (float, int, bool, str) as the
  rclpy message, so code that reads fields takes either. The data path's raw subscriptions
  (bridge_graph.subscriptions) use it: rosbags decodes an AnchorageState in about 4 us, where
  rclpy builds its message object (its Header, its Time) in 10 (BENCHMARKS.md, "The data
  path's messages as bytes"). It learns its first message's layout (its strings) and
  unpacks the next messages of that layout with struct (FixedCdr.decoder): 0.9 us against
  3.2 for an AnchorageState (tests/benchmarks/bench_wire.py).
- :class:`FixedCdr` packs the messages of a type whose strings are fixed (a topic's frame id
  and cable id: bridge_graph.contract.fixed_strings) from their numbers, with struct: the plant
  and the tendons publish their messages as these bytes, and bridge_bringup.sim_bag writes a
  simulated run's bag with them, a block of samples at a time (``pack_rows``).
- Bytes that are not a whole message of the type in plain CDR (either byte order) raise
  :class:`WireError`; :attr:`WireError.foreign_encoding` is true when only the encapsulation
  (e.g. XCDR2) is not plain CDR, which rclpy's own deserializer may still read.
"""

from __future__ import annotations

import functools
import operator
import os
import struct
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from bridge_graph import contract

#: The two encapsulation ids of plain CDR (big and little endian), the first two bytes.
PLAIN_CDR = (b"\x00\x00", b"\x00\x01")


class WireError(Exception):
    """Bytes that are not a message of the expected type, or a type without a definition."""

    def __init__(self, message: str, foreign_encoding: bool = False) -> None:
        super().__init__(message)
        self.foreign_encoding = foreign_encoding


def _bridge_msgs_dirs() -> list[Path]:
    """Folders holding bridge_msgs/msg/*.msg: the ament index first, then the source tree."""
    dirs = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share" / "bridge_msgs" / "msg")
    # the source tree: <repo>/bridge_msgs/msg beside <repo>/ros_ws/src/bridge_graph
    dirs.append(Path(__file__).resolve().parents[4] / "bridge_msgs" / "msg")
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
    """The ROS 2 Jazzy typestore plus bridge_msgs (from its .msg files), built once; WireError
    if bridge_msgs' definitions are not found."""
    store = get_typestore(Stores.ROS2_JAZZY)
    dirs = _bridge_msgs_dirs()
    if not dirs:
        raise WireError(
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


def _nested_types(desc: tuple[Any, ...]) -> list[str]:
    nodetype, arg = desc
    if nodetype == Nodetype.NAME:
        return [arg]
    if nodetype in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return _nested_types(arg[0])
    return []


def msgtype_of(msg_class: type) -> str:
    """'pkg/msg/Name' of a generated message class (e.g. bridge_msgs.msg.AnchorageState)."""
    return f"{msg_class.__module__.split('.')[0]}/msg/{msg_class.__name__}"


class Decoder:
    """CDR bytes (with their 4-byte encapsulation header) -> a rosbags message of one type."""

    def __init__(
        self, msgtype: str, store: Typestore | None = None, learn_layout: bool = True
    ) -> None:
        store = store or typestore()
        if not ensure_type(msgtype, store):
            raise WireError(f"no definition of {msgtype} (not on AMENT_PREFIX_PATH)")
        self.msgtype = msgtype
        self._decode = store.deserialize_cdr
        #: the first message's layout (FixedCdr.decoder), once learned; None: every message
        #: goes through rosbags' deserializer
        self.layout: Callable[[bytes | memoryview], Any | None] | None = None
        self._learn = learn_layout and store is typestore()

    def __call__(self, data: bytes | memoryview) -> Any:
        """The message; WireError if data is not one whole message of the type."""
        if self.layout is not None:
            msg = self.layout(data)
            if msg is not None:
                return msg
        try:
            msg = self._decode(data, self.msgtype)
        except SerdeError as exc:
            head = bytes(data[:2])
            if len(data) >= 4 and head not in PLAIN_CDR:
                raise WireError(
                    f"{self.msgtype}: encapsulation {head.hex()} is not plain CDR",
                    foreign_encoding=True,
                ) from exc
            raise WireError(f"{self.msgtype}: {len(data)} bytes do not decode: {exc}") from exc
        if self._learn:
            self._learn_layout(msg, len(data))
        return msg

    def _learn_layout(self, msg: Any, size: int) -> None:
        """Take the first decoded message's strings as the layout of the ones to come (a
        publisher's frame id and names do not change): a FixedCdr of them decodes the bytes of
        that layout with struct (BENCHMARKS.md, "The data path's messages decoded by their
        layout"); a type with sequences or arrays has none."""
        self._learn = False
        strings: dict[str, str] = {}

        def collect(obj: Any, msgtype: str, prefix: str) -> None:
            for name, (nodetype, arg) in typestore().fielddefs[msgtype][1]:
                if nodetype == Nodetype.NAME:
                    assert isinstance(arg, str)  # a NAME field's argument is the type's name
                    collect(getattr(obj, name), arg, f"{prefix}{name}.")
                elif nodetype == Nodetype.BASE and arg[0] == "string":
                    strings[f"{prefix}{name}"] = getattr(obj, name)

        try:
            collect(msg, self.msgtype, "")
            packer = FixedCdr(self.msgtype, strings)
        except (ValueError, WireError, UnicodeError, AssertionError):
            return  # not a fixed layout (sequences, arrays): rosbags decodes every message
        if packer.size == size:
            self.layout = packer.decoder()


#: struct codes of the ROS 2 base types that are numbers or booleans.
STRUCT_CODES = {
    "bool": "?",
    "byte": "B",
    "char": "B",
    "uint8": "B",
    "int8": "b",
    "uint16": "H",
    "int16": "h",
    "uint32": "I",
    "int32": "i",
    "uint64": "Q",
    "int64": "q",
    "float32": "f",
    "float64": "d",
}


class FixedCdr:
    """CDR (little endian) packer of one message type whose strings are fixed.

    strings: every string field's value by dotted path (e.g. {'header.frame_id': 'wind'}); the
    other fields (numbers and bools, by dotted path in definition order: `fields`) are given to
    `pack` positionally. Sequences are not supported. At construction the layout is checked
    against rosbags' codec: a probe packed here decodes to its own values and re-encodes to the
    same bytes. The plant and the tendons publish their messages so (bytes, not rclpy message
    objects), and bridge_bringup.sim_bag writes a simulated run's bag so.
    """

    def __init__(self, msgtype: str, strings: Mapping[str, str]) -> None:
        self.msgtype = msgtype
        self._store = typestore()
        if not ensure_type(msgtype, self._store):
            raise WireError(f"no definition of {msgtype} (not on AMENT_PREFIX_PATH)")
        fmt = ["<4s"]  # encapsulation header: CDR little endian
        self._args: list[Any] = [b"\x00\x01\x00\x00"]
        self._slots: list[int] = []
        self.fields: list[str] = []
        self._types: list[str] = []
        self._offsets: list[int] = []  # each field's byte offset in the message
        self._string_slots: list[int] = []  # where each string's length and bytes go in _args
        self._pos = 0  # offset from the start of the CDR payload (after the 4 bytes)
        self._strings = dict(strings)
        self._used: set[str] = set()
        self._walk(msgtype, "", fmt)
        unused = set(self._strings) - self._used
        if unused:
            raise ValueError(f"{msgtype} has no string field(s) {sorted(unused)}")
        self._struct = struct.Struct("".join(fmt))
        #: bytes of one message
        self.size = self._struct.size
        self._template = np.frombuffer(
            self.pack(*(False if t == "bool" else 0 for t in self._types)), dtype=np.uint8
        )
        self._check()

    def _align(self, size: int, fmt: list[str]) -> None:
        pad = -self._pos % size
        if pad:
            fmt.append(f"{pad}x")
            self._pos += pad

    def _walk(self, msgtype: str, prefix: str, fmt: list[str]) -> None:
        _, fields = self._store.fielddefs[msgtype]
        for name, (nodetype, arg) in fields:
            path = f"{prefix}{name}"
            if nodetype == Nodetype.NAME:
                assert isinstance(arg, str)  # a NAME field's argument is the type's name
                self._walk(arg, path + ".", fmt)
            elif nodetype == Nodetype.BASE and arg[0] == "string":
                if path not in self._strings:
                    raise ValueError(f"{msgtype}: string field {path} needs a fixed value")
                data = self._strings[path].encode() + b"\x00"
                self._used.add(path)
                self._align(4, fmt)
                fmt.append(f"I{len(data)}s")
                self._string_slots += [len(self._args), len(self._args) + 1]
                self._args += [len(data), data]
                self._pos += 4 + len(data)
            elif nodetype == Nodetype.BASE and arg[0] in STRUCT_CODES:
                code = STRUCT_CODES[arg[0]]
                size = struct.calcsize(code)
                self._align(min(size, 8), fmt)
                fmt.append(code)
                self._slots.append(len(self._args))
                self._args.append(None)
                self._offsets.append(4 + self._pos)
                self.fields.append(path)
                self._types.append(arg[0])
                self._pos += size
            else:
                raise ValueError(f"{msgtype}: field {path} is not fixed-size")

    def expect_fields(self, fields: Sequence[str]) -> FixedCdr:
        """self, if `fields` are the packer's fields in their order (what a caller passes to
        pack positionally); ValueError naming both otherwise (a changed message definition)."""
        if list(fields) != self.fields:
            raise ValueError(f"{self.msgtype}: fields are {self.fields}, not {list(fields)}")
        return self

    def pack(self, *values: Any) -> bytes:
        """CDR bytes of the message with the non-string fields `values` (order of `fields`)."""
        args = self._args.copy()
        for i, v in zip(self._slots, values, strict=True):
            args[i] = v
        return self._struct.pack(*args)

    def decoder(self) -> Callable[[bytes | memoryview], Any | None]:
        """A decoder of this layout: the message (rosbags' classes, equal to what its
        deserializer gives) of bytes that are one message packed so (this size, CDR little
        endian, these strings), None for any other bytes (which the caller decodes in full)."""
        size, unpack = self.size, self._struct.unpack
        fixed = operator.itemgetter(0, *self._string_slots)  # the head and the strings
        expected = fixed(tuple(self._args))
        build = self._builder()

        def decode(data: bytes | memoryview) -> Any | None:
            if len(data) != size:
                return None
            values = unpack(data)
            return build(values) if fixed(values) == expected else None

        return decode

    def _builder(self) -> Callable[[tuple[Any, ...]], Any]:
        """values (a tuple as the struct unpacks) -> the message: one generated expression of
        rosbags' message classes, the numbers taken from their slots, the strings fixed."""
        classes: dict[str, type] = {}
        numbers = iter(self._slots)
        strings = iter(self._args[i] for i in self._string_slots[1::2])

        def expression(msgtype: str) -> str:
            name = f"C{len(classes)}"
            classes[name] = self._store.types[msgtype]
            parts = []
            for _, (nodetype, arg) in self._store.fielddefs[msgtype][1]:
                if nodetype == Nodetype.NAME:
                    assert isinstance(arg, str)  # a NAME field's argument is the type's name
                    parts.append(expression(arg))
                elif arg[0] == "string":
                    parts.append(repr(next(strings)[:-1].decode()))
                else:
                    parts.append(f"v[{next(numbers)}]")
            return f"{name}({', '.join(parts)})"

        build: Callable[[tuple[Any, ...]], Any] = eval(  # noqa: S307 (generated from the type)
            f"lambda v: {expression(self.msgtype)}", classes
        )
        return build

    def pack_rows(self, *columns: np.ndarray | float) -> np.ndarray:
        """The CDR bytes of n messages at once, a uint8 array (n, size) whose row i is
        `pack(columns[0][i], columns[1][i], ...)`: one array (or a scalar for all rows) per
        field of `fields`, converted to the field's type as struct does (numbers of
        integer fields must be whole)."""
        n = max((np.size(c) for c in columns if np.ndim(c)), default=1)
        out = np.tile(self._template, (n, 1))
        for off, t, col in zip(self._offsets, self._types, columns, strict=True):
            dt = np.dtype("<" + STRUCT_CODES[t]) if t != "bool" else np.dtype(np.uint8)
            values = np.broadcast_to(np.asarray(col), (n,))
            if t == "bool":
                values = values.astype(bool)
            cells = np.ascontiguousarray(values, dtype=dt).view(np.uint8).reshape(n, dt.itemsize)
            out[:, off : off + dt.itemsize] = cells
        return out

    def _check(self) -> None:
        probe: list[Any] = []
        for i, t in enumerate(self._types):
            probe.append(True if t == "bool" else 0.5 + i if t.startswith("float") else 1 + i)
        packed = self.pack(*probe)
        rows = self.pack_rows(*(np.array([v]) for v in probe))
        decoded = self._store.deserialize_cdr(packed, self.msgtype)
        again = bytes(self._store.serialize_cdr(decoded, self.msgtype))
        values = []
        for path in self.fields:
            obj = decoded
            for part in path.split("."):
                obj = getattr(obj, part)
            values.append(obj)
        if not (packed == again == rows.tobytes() and values == probe):  # pragma: no cover
            raise AssertionError(f"FixedCdr layout of {self.msgtype} differs from rosbags'")


def topic_packer(topic: str, fields: Sequence[str] | None = None) -> FixedCdr:
    """The FixedCdr of one of the graph's per-sample topics (its type and its fixed strings:
    contract.fixed_strings), checked to take `fields` in that order if given."""
    msgtype = contract.topic_type(topic)
    if msgtype is None:
        raise WireError(f"{topic} is not one of the graph's topics")
    packer = FixedCdr(msgtype, contract.fixed_strings(topic))
    return packer if fields is None else packer.expect_fields(fields)
