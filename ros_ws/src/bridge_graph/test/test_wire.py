"""The data path's codec (bridge_graph.wire) against rclpy's own serialization, and the
decoded raw subscriptions (bridge_graph.subscriptions) on both executors."""

from __future__ import annotations

import functools
import importlib
import math
import time
from typing import Any

import numpy as np
import pytest

from bridge_graph import contract, spinning, wire

pytestmark = pytest.mark.ros

#: The types the nodes take decoded (subscribe_decoded): the per-sample topics' types and a
#: tendon's IMU input.
DATA_PATH_TYPES = sorted(
    {str(contract.topic_type(t)) for t in (contract.DECK_TOPIC, contract.WIND_TOPIC)}
    | {
        str(contract.topic_type(f(c)))
        for f in (contract.anchorage_topic, contract.command_topic)
        for c in contract.CABLES
    }
    | {"sensor_msgs/msg/Imu"}
)


def _message_class(msgtype: str) -> type:
    pkg, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _fill(msg: Any, seed: list[int]) -> Any:
    """Give every field of an rclpy message a distinct value (nested messages too)."""
    for name, kind in msg.get_fields_and_field_types().items():
        seed[0] += 1
        value = getattr(msg, name)
        if hasattr(value, "get_fields_and_field_types"):
            _fill(value, seed)
        elif kind == "string":
            setattr(msg, name, f"s{seed[0]}")
        elif kind == "boolean":
            setattr(msg, name, seed[0] % 2 == 1)
        elif kind in ("double", "float"):
            setattr(msg, name, seed[0] + 0.25)
        elif kind.startswith("double[") or kind.startswith("float["):
            setattr(msg, name, np.arange(len(value), dtype=float) + seed[0])
        elif kind.startswith(("int", "uint", "octet", "byte", "char")) and "[" not in kind:
            setattr(msg, name, seed[0] % 100)
        elif "sequence" in kind:
            continue  # left empty: the data path's types have none
        else:
            raise AssertionError(f"field {name} of type {kind} not filled")
    return msg


def _assert_same(rclpy_msg: Any, decoded: Any, path: str = "") -> None:
    for name in rclpy_msg.get_fields_and_field_types():
        want, got = getattr(rclpy_msg, name), getattr(decoded, name)
        if hasattr(want, "get_fields_and_field_types"):
            _assert_same(want, got, f"{path}{name}.")
        elif isinstance(want, np.ndarray | list) and not isinstance(want, str):
            assert np.array_equal(np.asarray(want), np.asarray(got)), f"{path}{name}"
        else:
            assert want == got and type(want) is type(got), f"{path}{name}: {want!r} {got!r}"


@pytest.mark.parametrize("msgtype", DATA_PATH_TYPES)
def test_decoding_gives_the_fields_rclpy_serialized(msgtype: str) -> None:
    from rclpy.serialization import serialize_message

    cls = _message_class(msgtype)
    assert wire.msgtype_of(cls) == msgtype
    msg = _fill(cls(), [0])
    decoded = wire.Decoder(msgtype)(serialize_message(msg))
    _assert_same(msg, decoded)


def test_big_endian_cdr_decodes_and_other_bytes_are_refused() -> None:
    from rclpy.serialization import serialize_message

    from bridge_msgs.msg import AnchorageState

    msgtype = wire.msgtype_of(AnchorageState)
    decode = wire.Decoder(msgtype)
    original = _fill(AnchorageState(), [0])
    little = serialize_message(original)
    store = wire.typestore()
    big = bytes(store.serialize_cdr(decode(little), msgtype, little_endian=False))
    assert big[:2] == b"\x00\x00" and big != little
    _assert_same(original, decode(big))
    for bad in (little[:20], little + b"\x00" * 16, b"", b"\x01"):
        with pytest.raises(wire.WireError) as err:
            decode(bad)
        assert not err.value.foreign_encoding, bad
    with pytest.raises(wire.WireError, match="not plain CDR") as err:
        decode(b"\x00\x07" + little[2:])  # XCDR2's encapsulation id
    assert err.value.foreign_encoding
    with pytest.raises(wire.WireError, match="no definition"):
        wire.Decoder("bridge_msgs/msg/NoSuchMessage")


def _probe(msg_class: type, subscribe_decoded: Any) -> tuple[Any, Any, list[Any], Any, Any]:
    """A node of its own context with a decoded subscription (its callback appends to a list)
    and a publisher of the same topic: (context, node, heard, subscription, publisher)."""
    import rclpy

    context = rclpy.Context()
    spinning.init([], context=context)
    node = rclpy.create_node("decoded_probe", context=context)
    heard: list[Any] = []
    sub = subscribe_decoded(node, msg_class, "decoded_probe", heard.append, 10)
    return context, node, heard, sub, node.create_publisher(msg_class, "decoded_probe", 10)


@pytest.mark.parametrize("kind", spinning.EXECUTORS)
def test_a_decoded_subscription_drops_what_does_not_decode_and_goes_on(kind: str) -> None:
    """A publisher of the right type name that sends bytes which are not a message: the
    subscriber's callback never sees them, the count says so, and the next good message comes."""

    from bridge_graph.subscriptions import subscribe_decoded
    from bridge_msgs.msg import AnchorageState

    context, node, heard, sub, pub = _probe(AnchorageState, subscribe_decoded)
    executor = spinning.make_executor(kind, context=context)
    executor.add_node(node)
    good = AnchorageState(cable_id="a_left", displacement_m=0.125, slack=True)
    good.header.stamp.sec, good.header.stamp.nanosec = 7, 5_000_000
    sent = [good, b"\x00\x01\x00\x00\xff", good]
    try:
        end = time.monotonic() + 5.0
        while sub.get_publisher_count() == 0 and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        for item in sent:
            pub.publish(item)
            for _ in range(5):
                executor.spin_once(timeout_sec=0.05)
        while len(heard) < 2 and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    finally:
        spinning.close(executor, [node], context=context)
    assert len(heard) == 2, heard
    for msg in heard:
        assert (msg.cable_id, msg.displacement_m, msg.slack) == ("a_left", 0.125, True)
        assert contract.time_ns(msg.header.stamp) == 7_005_000_000
        assert not math.isnan(msg.velocity_mps)
    assert sub.undecodable.count == 1
    assert "do not decode" in sub.undecodable.last_reason


def test_take_decoded_takes_what_is_queued_without_an_executor_turn() -> None:
    """The realtime plant's way of taking its rams' commands at each tick."""
    import rclpy

    from bridge_graph.subscriptions import subscribe_decoded, take_decoded
    from bridge_msgs.msg import TendonCommand

    context, node, heard, sub, pub = _probe(TendonCommand, subscribe_decoded)
    try:
        end = time.monotonic() + 5.0
        while sub.get_publisher_count() == 0 and time.monotonic() < end:
            time.sleep(0.01)
        for item in (TendonCommand(mode=1), b"\x00\x01\x00\x00", TendonCommand(mode=2)):
            pub.publish(item)
        taken: list[Any] = []
        while len(taken) < 2 and time.monotonic() < end:
            time.sleep(0.02)
            taken += list(take_decoded(sub))
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert [m.mode for m in taken] == [1, 2] and heard == []
    assert sub.undecodable.count == 1


def _owner(msg: Any, path: str) -> tuple[Any, str]:
    """The (nested) message that holds a dotted field path's last field, and its name."""
    *parents, name = path.split(".")
    return functools.reduce(getattr, parents, msg), name


@pytest.mark.parametrize(
    "topic",
    [
        contract.CLOCK_TOPIC,
        contract.anchorage_topic("b_right"),
        contract.DECK_TOPIC,
        contract.WIND_TOPIC,
        contract.command_topic("a_left"),
    ],
)
def test_a_topic_packers_bytes_are_rclpys_serialization_of_the_message(topic: str) -> None:
    """What the plant and the tendons publish (bytes packed by topic_packer) is what rclpy would
    have published for the same message: the same length and the same message, byte for byte
    but for the alignment padding, which rclpy's serializer leaves as its buffer had it (seen:
    0x55, 0x7f) and FixedCdr writes as zeros, as rosbags' serializer does."""
    import random

    from rclpy.serialization import serialize_message

    rng = random.Random(7)
    packer = wire.topic_packer(topic)
    cls = _message_class(packer.msgtype)
    for _ in range(20):
        msg = cls()
        for path, value in contract.fixed_strings(topic).items():
            obj, name = _owner(msg, path)
            setattr(obj, name, value)
        values: list[Any] = []
        for path in packer.fields:
            obj, name = _owner(msg, path)
            kind = obj.get_fields_and_field_types()[name]
            if kind == "boolean":
                v: Any = rng.random() < 0.5
            elif kind == "double":
                v = rng.uniform(-1e6, 1e6)
            elif kind == "int32":
                v = rng.randrange(0, 2**31)
            elif kind == "uint32":
                v = rng.randrange(0, 10**9)
            else:
                v = rng.randrange(0, 4)  # uint8: a tendon mode
            setattr(obj, name, v)
            values.append(v)
        ours, theirs = packer.pack(*values), serialize_message(msg)
        decode = wire.Decoder(packer.msgtype)
        assert len(ours) == len(theirs) and decode(ours) == decode(theirs), topic
        store = wire.typestore()
        assert bytes(store.serialize_cdr(decode(theirs), packer.msgtype)) == ours, topic
    with pytest.raises(ValueError, match="fields are"):
        packer.expect_fields(list(reversed(packer.fields)))


@pytest.mark.parametrize(
    "topic",
    [
        contract.CLOCK_TOPIC,
        contract.anchorage_topic("a_right"),
        contract.DECK_TOPIC,
        contract.WIND_TOPIC,
        contract.command_topic("b_left"),
    ],
)
def test_a_learned_layout_decodes_as_rosbags_does_and_leaves_other_bytes_to_it(
    topic: str,
) -> None:
    """A Decoder takes its first message's strings as the layout of the next ones (struct, not
    rosbags' deserializer): on the graph's own bytes, on rclpy's serialization of random
    messages (padding as rclpy leaves it), on every byte of them changed, on other strings and
    on the other byte order, it gives what rosbags alone gives, or refuses what rosbags
    refuses."""
    import random

    from rclpy.serialization import serialize_message

    rng = random.Random(11)
    packer = wire.topic_packer(topic)
    cls = _message_class(packer.msgtype)
    learned, reference = wire.Decoder(packer.msgtype), wire.Decoder(packer.msgtype, None, False)

    def same(data: bytes) -> bool:
        try:
            want = repr(reference(data))  # repr: NaN equals NaN
        except wire.WireError:
            with pytest.raises(wire.WireError):
                learned(data)
            return False
        assert repr(learned(data)) == want
        return True

    own = packer.pack(*(0 if t != "bool" else False for t in packer._types))
    assert same(own) and learned.layout is not None and learned.layout(own) is not None
    store = wire.typestore()
    for _ in range(20):
        msg = _fill(cls(), [rng.randrange(1000)])
        for path, value in contract.fixed_strings(topic).items():
            obj, name = _owner(msg, path)
            setattr(obj, name, value)
        data = serialize_message(msg)
        assert same(data) and learned.layout(data) is not None  # the fast path
        for i in range(len(data)):
            changed = bytearray(data)
            changed[i] ^= 1 << rng.randrange(8)
            same(bytes(changed))
        big = bytes(store.serialize_cdr(reference(data), packer.msgtype, little_endian=False))
        assert same(big) and learned.layout(big) is None
    other = serialize_message(_fill(cls(), [3]))  # other strings (a remapped sensor's frame)
    assert same(other)
    assert (learned.layout(other) is None) == bool(contract.fixed_strings(topic))


def test_a_type_with_arrays_is_decoded_by_rosbags_alone() -> None:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    decode = wire.Decoder(wire.msgtype_of(Imu))
    msg = _fill(Imu(), [0])
    _assert_same(msg, decode(serialize_message(msg)))
    assert decode.layout is None
