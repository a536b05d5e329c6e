"""The graph contract agrees with the messages it describes, and its topic helpers invert."""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticStatus

from bridge_graph import contract as g
from bridge_msgs.msg import TendonCommand


def test_topic_helpers_cover_every_cable_and_invert() -> None:
    topics = list(g.graph_topics())
    assert len(topics) == len(set(topics)) == 3 * len(g.CABLES) + 5
    for c in g.CABLES:
        assert g.cable_of(g.anchorage_topic(c), g.ANCHORAGE_PATTERN) == c
        assert g.cable_of(g.command_topic(c), g.COMMAND_PATTERN) == c
        assert g.cable_of(g.law_topic(c), g.COMMAND_PATTERN) is None
        assert g.topic_type(g.law_topic(c)) == "bridge_msgs/msg/TendonLaw"
        assert g.frame_of(g.command_topic(c)) == g.tendon_frame(c)
        assert g.law_topic_beside(g.command_topic(c)) == g.law_topic(c)
    assert g.topic_type("/bridge/anchorage/c_left") is None  # not a cable of this bridge
    assert g.topic_type("/chatter") is None
    assert g.frame_of(g.DECK_TOPIC) == g.DECK_FRAME
    assert all(
        t.startswith(g.NAMESPACE) for t in topics if t not in (g.CLOCK_TOPIC, g.DIAGNOSTICS_TOPIC)
    )


def test_side_signs() -> None:
    assert [g.side_sign(c) for c in g.CABLES] == [1.0, -1.0, 1.0, -1.0]
    with pytest.raises(ValueError, match="_left or _right"):
        g.side_sign("a_middle")


def test_stamps_round_trip() -> None:
    class T:
        sec, nanosec = g.split_stamp(g.sample_stamp_ns(12345, 100.0))

    assert g.time_ns(T) == 123_450_000_000
    assert g.time_s(T) == 123.45
    assert g.s_to_stamp_ns(123.45) == 123_450_000_000
    assert g.watts_to_hp(g.hp_to_watts(2.5)) == pytest.approx(2.5, rel=1e-15)


@pytest.mark.ros
def test_modes_and_levels_are_the_messages_constants() -> None:
    for value, name in g.MODE_NAMES.items():
        assert getattr(TendonCommand, f"MODE_{name}") == value
    for value, name in g.LEVEL_NAMES.items():
        assert getattr(DiagnosticStatus, name) == bytes([value])


def test_graph_topics_resolve_beneath_a_namespace_and_back() -> None:
    """Nodes name the graph's topics relatively, the ROS-wide ones absolutely; a namespace's
    remaps move those beneath it; split_namespace inverts namespaced for every topic."""
    for topic in g.graph_topics():
        name = g.node_topic(topic)
        assert name == (topic if topic in g.ROS_WIDE_TOPICS else topic[1:])
        for ns in ("", "/north", "/site/b2"):
            assert g.split_namespace(g.namespaced(topic, ns)) == (ns, topic)
    assert g.node_topic(g.NAMESPACE) == "bridge"  # the recorder's default prefix
    assert g.node_topic("/sensors/imu") == "/sensors/imu"  # a remapped input stays absolute
    assert g.split_namespace("/north/chatter") is None
    assert g.namespace_remaps("") == []
    assert g.namespace_remaps("north/") == [
        "-r", "__ns:=/north", "-r", "/clock:=/north/clock",
        "-r", "/diagnostics:=/north/diagnostics",
    ]  # fmt: skip


@pytest.mark.parametrize("bad", ["2nd", "north bridge", "a//b", "b-2", "/x/é"])
def test_a_namespace_that_ros_refuses_is_refused_with_the_rule(bad: str) -> None:
    with pytest.raises(ValueError, match="letters, digits and underscores"):
        g.check_namespace(bad)


@pytest.mark.ros
def test_the_namespace_rule_is_rclpys() -> None:
    from rclpy.exceptions import InvalidNamespaceException
    from rclpy.validate_namespace import validate_namespace

    for ns in ("/north", "/site/b_2", "/_x"):
        assert g.check_namespace(ns) == ns and validate_namespace(ns)
    for bad in ("/2nd", "/b-2", "/a b"):
        with pytest.raises(ValueError):
            g.check_namespace(bad)
        with pytest.raises(InvalidNamespaceException):
            validate_namespace(bad)
