"""The data path's subscriptions: raw, decoded by rosbags (bridge_graph.wire), not by rclpy.

rclpy turns each message it takes into a Python message object through the generated
constructors (the message's, its Header's, its Time's), which costs more than the take itself
(BENCHMARKS.md, "The data path's messages as bytes"). The plant (its rams' commands), the
tendons (their anchorage samples), the supervisor (the wind) and the monitor (every per-sample
topic) therefore subscribe with :func:`subscribe_decoded`: the subscription is raw, and its
callback gets the message decoded by rosbags, a dataclass with the fields of the rclpy message.

A message that does not decode (a rogue or broken publisher of the same type name) is dropped
and counted, never raised into the executor: the node goes on as if that message had not
come (for a ram: its command timeout and hold). It is logged at most once every
``UNDECODABLE_LOG_PERIOD_S`` per topic, with the count since the last line. Bytes in an
encapsulation other than plain CDR (e.g. XCDR2 from another DDS vendor) go to rclpy's own
deserializer instead.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription

from bridge_graph import wire

#: Wall seconds between two log lines about undecodable messages on one topic.
UNDECODABLE_LOG_PERIOD_S = 5.0


class UndecodableCount:
    """Messages of one topic that did not decode: how many, and the last reason."""

    def __init__(self, node: Node, topic: str) -> None:
        self._logger = node.get_logger()
        self.topic = topic
        self.count = 0
        self.last_reason = ""
        self._unlogged = 0
        self._logged_at = -float("inf")

    def add(self, reason: str) -> None:
        self.count += 1
        self._unlogged += 1
        self.last_reason = reason
        now = time.monotonic()
        if now - self._logged_at < UNDECODABLE_LOG_PERIOD_S:
            return
        n, self._unlogged, self._logged_at = self._unlogged, 0, now
        more = f" ({n} since the last line)" if n > 1 else ""
        self._logger.error(f"{self.topic}: message dropped, it does not decode{more}: {reason}")


def subscribe_decoded(
    node: Node,
    msg_class: type,
    topic: str,
    callback: Callable[[Any], None],
    qos: QoSProfile | int,
    **kwargs: Any,
) -> Subscription:
    """node.create_subscription(msg_class, topic, ..., raw=True) whose callback gets each
    message decoded (bridge_graph.wire.Decoder), or dropped and counted if it does not decode.
    kwargs go to create_subscription (event_callbacks, callback_group). The count is the
    returned subscription's ``undecodable`` (an UndecodableCount); `take_decoded` takes what is
    queued on it the same way."""
    decode = wire.Decoder(wire.msgtype_of(msg_class))
    # named as resolved once the subscription exists (an invalid name is refused there, with
    # rclpy's InvalidTopicNameException, which the nodes report)
    undecodable = UndecodableCount(node, topic)

    def decode_or_drop(data: bytes) -> Any | None:
        try:
            return decode(data)
        except wire.WireError as exc:
            if not exc.foreign_encoding:
                undecodable.add(str(exc))
                return None
            try:
                return deserialize_message(data, msg_class)
            except Exception as exc2:  # rclpy raises its own error types here
                undecodable.add(f"{exc} ({type(exc2).__name__}: {exc2})")
                return None

    def on_bytes(data: bytes) -> None:
        msg = decode_or_drop(data)
        if msg is not None:
            callback(msg)

    sub = node.create_subscription(msg_class, topic, on_bytes, qos, raw=True, **kwargs)
    undecodable.topic = sub.topic_name
    sub.undecodable = undecodable  # type: ignore[attr-defined]
    sub.decode_or_drop = decode_or_drop  # type: ignore[attr-defined]
    return sub


def take_decoded(sub: Subscription) -> Iterator[Any]:
    """The messages already queued on a subscribe_decoded subscription, oldest first, taken
    straight from it (no executor turn) and decoded as its callback gets them (what does not
    decode is dropped and counted)."""
    decode_or_drop = sub.decode_or_drop  # type: ignore[attr-defined]
    while True:
        with sub.handle:
            taken = sub.handle.take_message(sub.msg_type, True)
        if taken is None:
            return
        msg = decode_or_drop(taken[0])
        if msg is not None:
            yield msg
