"""The graph's clock as a node sees it: the clock every time a node logs or reports is given on.

Graph time is the clock of the plant's sample stamps: seconds since sample 0 (in lockstep it is
also /clock; in realtime the plant stamps sample k with k / rate_hz too). A node that is not
the plant knows it from the stamps it receives: the latest sample's stamp, plus the time its
own clock (the node's ROS clock: /clock under use_sim_time, else the host's system clock) has
advanced since that sample arrived. Before the first sample the graph time is 0 (the run has
not started). The prefix that rcutils writes before a log line is the host's system clock; the
times inside the messages, the diagnostics' header stamps and their values are graph time.
"""

from __future__ import annotations

import struct

from bridge_graph.contract import NS_PER_S


class GraphClock:
    """Graph time (s) from the stamps a node receives and its own clock's readings (s)."""

    def __init__(self) -> None:
        #: graph time minus the node's clock at the latest sample, s (None: no sample yet)
        self.offset_s: float | None = None

    def observe(self, stamp_s: float, now_s: float) -> None:
        """A sample stamped stamp_s (graph time, s) arrived at now_s (the node's clock, s)."""
        self.offset_s = stamp_s - now_s

    def now(self, now_s: float) -> float:
        """Graph time (s) at the node's clock reading now_s (s); 0 before the first sample."""
        return 0.0 if self.offset_s is None else max(0.0, now_s + self.offset_s)

    @property
    def started(self) -> bool:
        """Whether a sample was seen (before it, graph time is 0 by definition)."""
        return self.offset_s is not None


def header_stamp_ns(cdr: bytes) -> int | None:
    """The header stamp (ns) of a serialized message whose first field is a std_msgs/Header
    (every sample topic of the graph), read from its CDR bytes without decoding the rest; None
    if the bytes are too short or not CDR."""
    if len(cdr) < 12 or cdr[0] != 0 or cdr[1] not in (0, 1):
        return None
    order = "<" if cdr[1] == 1 else ">"  # CDR_LE / CDR_BE encapsulation
    sec, nanosec = struct.unpack_from(order + "iI", cdr, 4)
    return sec * NS_PER_S + nanosec
