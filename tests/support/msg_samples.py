"""Messages with every field set to a non-default value, built by introspection.

The same function runs in the publishing and in the receiving process, so a receiver can check
that what arrived equals what was sent, field by field, for every bridge_msgs type.
"""

from __future__ import annotations

import importlib
from typing import Any

MESSAGE_TYPES = ["AnchorageState", "TendonCommand", "DeckState", "WindState", "MonitorStatus"]


def message_class(name: str) -> type:
    return getattr(importlib.import_module("bridge_msgs.msg"), name)


def _value(type_str: str, field: str, seed: int) -> Any:
    """A non-default value for one field of a rosidl type string."""
    if type_str.startswith("sequence<"):
        inner = type_str[len("sequence<") : -1].split(",")[0]
        return [_value(inner, field, seed + k) for k in range(3)]
    if "[" in type_str:  # fixed-size array, e.g. double[4]
        inner, size = type_str[:-1].split("[")
        return [_value(inner, field, seed + k) for k in range(int(size))]
    if type_str in ("double", "float"):
        return 0.5 + seed * 1.25
    if type_str == "boolean":
        return True
    if type_str == "octet":  # rosidl's byte maps to Python bytes
        return bytes([(seed % 3) + 1])
    if type_str in ("uint8", "char", "int8"):
        return (seed % 3) + 1
    if type_str.startswith(("int", "uint")):
        return seed + 7
    if type_str.startswith("string"):
        return f"{field}_{seed}"
    pkg, _, name = type_str.partition("/")
    cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
    return fill(cls(), seed + 11)


def fill(msg: Any, seed: int = 1) -> Any:
    """Set every field of msg (recursively) to a value different from its default."""
    for k, (field, type_str) in enumerate(msg.get_fields_and_field_types().items()):
        setattr(msg, field, _value(type_str, field, seed + 3 * k))
    return msg


def sample(name: str) -> Any:
    return fill(message_class(name)())
