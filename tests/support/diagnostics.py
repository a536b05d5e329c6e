"""The graph's /diagnostics in a recorded bag."""

from __future__ import annotations

from pathlib import Path

from bridge_graph import contract


def last_diagnostics(bag: Path) -> dict[str, dict[str, str]]:
    """The values of the last /diagnostics status of each status name in the bag."""
    from bridge_monitor.bag_reader import iter_messages
    from bridge_monitor.bag_types import deserialize, typestore

    store = typestore()
    last: dict[str, dict[str, str]] = {}
    for m in iter_messages(bag, [contract.DIAGNOSTICS_TOPIC]):
        for st in deserialize(m.msgtype, m.data, store).status:
            last[st.name] = {kv.key: kv.value for kv in st.values}
    return last


def diagnostics_series(bag: Path, name_prefix: str) -> list[tuple[int, dict[str, str]]]:
    """(log time ns, values) of every /diagnostics status in the bag whose name starts with
    name_prefix, in the bag's order."""
    from bridge_monitor.bag_reader import iter_messages
    from bridge_monitor.bag_types import deserialize, typestore

    store = typestore()
    out: list[tuple[int, dict[str, str]]] = []
    for m in iter_messages(bag, [contract.DIAGNOSTICS_TOPIC]):
        for st in deserialize(m.msgtype, m.data, store).status:
            if st.name.startswith(name_prefix):
                out.append((m.timestamp_ns, {kv.key: kv.value for kv in st.values}))
    return out
