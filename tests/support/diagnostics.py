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
