"""The graph's /diagnostics in a recorded bag."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from bridge_graph import contract


def _statuses(bag: Path) -> Iterator[tuple[int, str, dict[str, str]]]:
    """(log time ns, status name, values) of every /diagnostics status in the bag, in order."""
    from bridge_monitor.bag_reader import iter_messages
    from bridge_monitor.bag_types import deserialize, typestore

    store = typestore()
    for m in iter_messages(bag, [contract.DIAGNOSTICS_TOPIC]):
        for st in deserialize(m.msgtype, m.data, store).status:
            yield m.timestamp_ns, st.name, {kv.key: kv.value for kv in st.values}


def last_diagnostics(bag: Path) -> dict[str, dict[str, str]]:
    """The values of the last /diagnostics status of each status name in the bag."""
    return {name: values for _t, name, values in _statuses(bag)}


def diagnostics_series(bag: Path, name_prefix: str) -> list[tuple[int, dict[str, str]]]:
    """(log time ns, values) of every /diagnostics status in the bag whose name starts with
    name_prefix, in the bag's order."""
    return [(t, values) for t, name, values in _statuses(bag) if name.startswith(name_prefix)]
