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
  path's messages as bytes").
- Bytes that are not a whole message of the type in plain CDR (either byte order) raise
  :class:`WireError`; :attr:`WireError.foreign_encoding` is true when only the encapsulation
  (e.g. XCDR2) is not plain CDR, which rclpy's own deserializer may still read.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Any

from rosbags.interfaces import Nodetype
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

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

    def __init__(self, msgtype: str, store: Typestore | None = None) -> None:
        store = store or typestore()
        if not ensure_type(msgtype, store):
            raise WireError(f"no definition of {msgtype} (not on AMENT_PREFIX_PATH)")
        self.msgtype = msgtype
        self._decode = store.deserialize_cdr

    def __call__(self, data: bytes | memoryview) -> Any:
        """The message; WireError if data is not one whole message of the type."""
        try:
            return self._decode(data, self.msgtype)
        except SerdeError as exc:
            head = bytes(data[:2])
            if len(data) >= 4 and head not in PLAIN_CDR:
                raise WireError(
                    f"{self.msgtype}: encapsulation {head.hex()} is not plain CDR",
                    foreign_encoding=True,
                ) from exc
            raise WireError(f"{self.msgtype}: {len(data)} bytes do not decode: {exc}") from exc
