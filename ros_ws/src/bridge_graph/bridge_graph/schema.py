"""Parameter schemas: one table per node from which its declarations, defaults and checks come.

A node's schema lists every parameter it declares: name, default (whose type is the parameter's
type), meaning with units, an inclusive numeric range, the allowed strings, whether it is read
only (fixed once the node is up) and, for the values a scenario derives from its bridge and
rate, which derived quantity fills it in (`derived`, a field of
`bridge_plant.derived.DerivedParameters`). The node declares its parameters from the schema
(`bridge_graph.ros_params.declare`), the in-process simulator builds its models through it, and
the scenario loader checks a scenario's parameters against it before anything starts, so a
parameter means the same thing, with the same default, on every route.

Plain Python: no ROS import.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

#: Parameters every ROS 2 node has (rclpy declares them): allowed for any node.
BUILTIN_PARAMETERS: tuple[str, ...] = ("use_sim_time",)


class SchemaError(ValueError):
    """A parameter name or value a node does not take; the message says which and why."""


@dataclass(frozen=True)
class Param:
    """One parameter of a node (see the module docstring). `range` is inclusive (lo, hi)."""

    name: str
    default: Any
    description: str
    range: tuple[float, float] | None = None
    choices: tuple[Any, ...] | None = None
    read_only: bool = False
    derived: str | None = None
    #: Applied to a value before it is checked and used (e.g. YAML's `off` read as false).
    coerce: Callable[[Any], Any] | None = None

    @property
    def kind(self) -> type:
        """The parameter's Python type: bool, int, float, str or list."""
        return type(self.default)

    def normalized(self, value: Any) -> Any:
        """value after `coerce` (unchanged when the parameter has none)."""
        return value if self.coerce is None else self.coerce(value)

    def check(self, value: Any, node: str = "") -> None:
        """Raise SchemaError with one clear line if value is not valid for this parameter."""
        where = f"{node}: " if node else ""
        value = self.normalized(value)
        kind = self.kind
        if kind is float:
            ok = isinstance(value, int | float) and not isinstance(value, bool)
        elif kind is int:
            ok = isinstance(value, int) and not isinstance(value, bool)
        else:
            ok = isinstance(value, kind)
        if not ok:
            raise SchemaError(
                f"{where}{self.name}={value!r}: expected {_kind_name(kind)} ({self.description})"
            )
        if self.choices is not None and value not in self.choices:
            raise SchemaError(
                f"{where}{self.name}={value!r}: expected one of "
                + ", ".join(map(repr, self.choices))
            )
        if self.range is not None and kind in (int, float):
            lo, hi = self.range
            if not (math.isfinite(value) and lo <= value <= hi):
                raise SchemaError(
                    f"{where}{self.name}={value!r}: expected a number in [{lo:g}, {hi:g}]"
                )


def _kind_name(kind: type) -> str:
    return {
        bool: "true or false",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "a list",
    }.get(kind, kind.__name__)


@dataclass(frozen=True)
class NodeSchema:
    """The parameters of one node. `node` names it in messages (e.g. 'tendon')."""

    node: str
    params: tuple[Param, ...]
    by_name: dict[str, Param] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"schema {self.node}: parameters declared twice: {', '.join(dup)}")
        object.__setattr__(self, "by_name", {p.name: p for p in self.params})

    def __contains__(self, name: object) -> bool:
        return name in self.by_name

    def __iter__(self) -> Iterator[Param]:
        return iter(self.params)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def defaults(self) -> dict[str, Any]:
        """Every parameter at its default."""
        return {p.name: p.default for p in self.params}

    def default(self, name: str) -> Any:
        return self.spec(name).default

    def nearest(self, name: str, n: int = 3) -> list[str]:
        """The valid names closest to a misspelt one (difflib similarity)."""
        return difflib.get_close_matches(name, self.names, n=n, cutoff=0.6)

    def spec(self, name: str) -> Param:
        """The parameter called name; SchemaError naming the nearest valid names otherwise."""
        try:
            return self.by_name[name]
        except KeyError:
            raise SchemaError(self.unknown_message(name)) from None

    def unknown_message(self, name: str) -> str:
        near = self.nearest(name)
        hint = f"; did you mean {' or '.join(map(repr, near))}?" if near else ""
        return f"{self.node} has no parameter {name!r}{hint}"

    def check(self, name: str, value: Any) -> None:
        """Raise SchemaError if name is unknown or value is not valid for it."""
        self.spec(name).check(value, self.node)

    def check_all(self, values: Mapping[str, Any], allow_builtin: bool = True) -> None:
        """Check every (name, value) pair; ROS's own parameters pass when allow_builtin."""
        for name, value in values.items():
            if allow_builtin and name in BUILTIN_PARAMETERS:
                continue
            self.check(name, value)

    def merged(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """The defaults updated with values (checked first)."""
        self.check_all(values, allow_builtin=False)
        return {**self.defaults(), **values}

    def derived_names(self) -> dict[str, str]:
        """{parameter: derived quantity} of the parameters a scenario derives from its bridge."""
        return {p.name: p.derived for p in self.params if p.derived is not None}
