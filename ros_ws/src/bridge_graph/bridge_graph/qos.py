"""QoS profiles that more than one node uses for the same topic (rclpy).

The per-sample topics' profiles belong to the nodes that publish them (the plant's GRAPH_QOS and
COMMAND_QOS); what is here is shared by a publisher and its subscribers in other packages.
"""

from __future__ import annotations

from typing import Any

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from bridge_graph.contract import COMMAND_LEASE_S

#: The tendons' law topics (bridge_msgs/TendonLaw): latched, so that a late subscriber (a
#: monitor, a recorder) still receives each tendon's current law.
LAW_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: A recorder's progress (contract.RECORDER_PROGRESS_TOPIC): only the latest report counts.
RECORDER_PROGRESS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE
)

#: A node's report that it is ready for the first sample, which a lockstep plant waits for
#: (contract.RECORDER_MATCHED_TOPIC, contract.SUPERVISOR_REACHABLE_TOPIC): latched, so that a
#: plant started later still gets the latest report.
READINESS_REPORT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def command_liveliness(lease: bool) -> dict[str, Any]:
    """QoSProfile keywords for the ram commands' liveliness, the same on the tendons' writers and
    the plant's readers: automatic with a lease of COMMAND_LEASE_S (the contract), or the rmw's
    default, no lease, where `lease` is false (contract.COMMAND_LEASE_PARAMETER)."""
    if not lease:
        return {}
    return {
        "liveliness": LivelinessPolicy.AUTOMATIC,
        "liveliness_lease_duration": Duration(seconds=COMMAND_LEASE_S),
    }
