"""Graph time as a node sees it, and the stamp read from a sample's CDR bytes."""

from __future__ import annotations

import pytest

from bridge_graph.contract import split_stamp
from bridge_graph.graph_clock import GraphClock, header_stamp_ns


def test_graph_time_follows_the_latest_sample_on_the_nodes_clock() -> None:
    clock = GraphClock()
    assert clock.now(1.7e9) == 0.0 and not clock.started  # before the first sample
    clock.observe(12.5, 1.7e9)  # sample stamped 12.5 s arrives at host time 1.7e9 s
    assert clock.started
    assert clock.now(1.7e9 + 2.0) == pytest.approx(14.5, abs=1e-6)
    clock.observe(13.0, 1.7e9 + 2.0)  # a late sample: the latest one sets the offset
    assert clock.now(1.7e9 + 2.0) == pytest.approx(13.0, abs=1e-6)
    assert GraphClock().now(-5.0) == 0.0


@pytest.mark.ros
def test_the_header_stamp_is_read_from_the_serialized_sample() -> None:
    from rclpy.serialization import serialize_message

    from bridge_msgs.msg import DeckState

    msg = DeckState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = split_stamp(123_456_789_012)
    msg.header.frame_id = "deck_midspan"
    msg.z_left_m = 0.25
    assert header_stamp_ns(serialize_message(msg)) == 123_456_789_012
    assert header_stamp_ns(b"\x00\x01\x00\x00") is None  # too short
    assert header_stamp_ns(b"\x07" * 16) is None  # not CDR
