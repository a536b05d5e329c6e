"""A node's ROS parameters from its schema: descriptors, declaration, and run-time checks.

The adapter between `bridge_graph.schema` and rclpy: every node of the graph declares its
parameters with `declare` (descriptor with the meaning, units, range and read-only flag), reads
them back checked against the schema, and refuses a parameter it does not have
(`reject_unknown`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
)

from bridge_graph.schema import BUILTIN_PARAMETERS, NodeSchema, Param, SchemaError


def descriptor(p: Param) -> ParameterDescriptor:
    """The ROS parameter descriptor of one schema entry."""
    desc = ParameterDescriptor(description=p.description, read_only=p.read_only)
    # a coerced parameter takes what YAML reads (e.g. `off` read as false) and is checked after
    desc.dynamic_typing = p.coerce is not None
    if p.choices is not None:
        desc.additional_constraints = "one of: " + ", ".join(repr(c) for c in p.choices)
    if p.range is not None and p.kind is int:
        lo, hi = p.range
        desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
    elif p.range is not None and p.kind is float:
        lo, hi = p.range
        desc.floating_point_range = [
            FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
        ]
    return desc


def declare(
    node: Any,
    schema: NodeSchema,
    check: bool = True,
    names: Iterable[str] | None = None,
    defaults: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Declare the parameters of schema (or those in names) on node; return their values.

    With check, the values are checked against the schema (SchemaError names the first bad
    one); a lifecycle node that reports bad values at configure time passes check=False.
    defaults replaces the schema's default of some parameters for this declaration (a value
    that depends on another parameter, e.g. the plant's noise values on its noise preset).
    Declaring the whole schema (names None) also refuses parameters it does not have
    (reject_unknown); a node that declares in parts calls reject_unknown itself.
    """
    chosen = [p for p in schema if names is None or p.name in set(names)]
    for p in chosen:
        default = p.default if defaults is None else defaults.get(p.name, p.default)
        node.declare_parameter(p.name, default, descriptor(p))
    got = values(node, chosen)
    if names is None:
        reject_unknown(node, schema)
    if check:
        schema.check_all(got, allow_builtin=False)
    return got


def reject_unknown(node: Any, schema: NodeSchema) -> None:
    """SchemaError naming the nearest valid names when the node was given a parameter its schema
    does not have (a `-p` on its command line, a parameter file, a node group's overrides):
    ROS would ignore it silently."""
    given = getattr(node, "_parameter_overrides", {})  # what rclpy was given for this node
    for name in given:
        if name in schema or name in BUILTIN_PARAMETERS or name.startswith("qos_overrides."):
            continue
        raise SchemaError(schema.unknown_message(name))


def values(node: Any, params: Iterable[Param]) -> dict[str, Any]:
    """The node's current values of these parameters (coerced where the schema says)."""
    return {p.name: p.normalized(node.get_parameter(p.name).value) for p in params}
