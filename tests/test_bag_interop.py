"""Bags made by the project open in third-party readers without the project's code.

A bag holding every bridge_msgs type (every field non-default, tests/support/msg_samples.py) and
the standard types the graph uses is written the way the recorder writes (rclpy's CDR bytes into
bag_writer.BagWriter), split over several files. A separate Python process in isolated mode (-I: no
PYTHONPATH, so neither the workspace's packages nor bridge_msgs are importable; it checks) opens
it with rosbags' Reader (types from the definitions embedded in the bag only) and with the mcap
library's reader + mcap_ros2's decoder, and prints every decoded message as JSON; each must equal
what was written, field by field.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest
from rclpy.serialization import serialize_message

from bridge_graph.contract import CLOCK_TOPIC, DIAGNOSTICS_TOPIC
from bridge_monitor import bag_writer
from support.msg_samples import MESSAGE_TYPES, fill, sample

pytestmark = pytest.mark.ros

CHECK = textwrap.dedent("""\
    import importlib.util, json, sys
    from pathlib import Path

    for mod in ("bridge_msgs", "bridge_monitor", "bridge_plant", "bridge_controller", "support"):
        assert importlib.util.find_spec(mod) is None, f"{mod} is importable: not isolated"

    def plain(v):
        if hasattr(v, "tolist"):
            return v.tolist()
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if hasattr(v, "__dataclass_fields__"):
            return {k: plain(getattr(v, k)) for k in v.__dataclass_fields__
                    if k != "__msgtype__" and not k.isupper()}
        if hasattr(v, "__slots__"):
            return {k: plain(getattr(v, k)) for k in v.__slots__}
        return v

    bag = Path(sys.argv[1])
    out = {"rosbags": {}, "mcap": {}, "mcap_schemas": {}}

    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.EMPTY)
    with Reader(bag) as reader:
        types = {}
        for conn in reader.connections:
            types.update(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        store.register(types)
        for conn, _, data in reader.messages():
            msg = store.deserialize_cdr(data, conn.msgtype)
            out["rosbags"].setdefault(conn.topic, []).append(plain(msg))

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    for path in sorted(bag.glob("*.mcap")):
        with path.open("rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for schema, channel, _, msg in reader.iter_decoded_messages():
                out["mcap"].setdefault(channel.topic, []).append(plain(msg))
                out["mcap_schemas"][channel.topic] = [schema.name, schema.encoding]
    print(json.dumps(out))
    """)


def as_plain(msg: Any) -> Any:
    """An rclpy message as JSON-like data (fields only, arrays as lists)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: as_plain(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, list | tuple) or hasattr(msg, "tolist"):
        return [as_plain(v) for v in (msg.tolist() if hasattr(msg, "tolist") else msg)]
    if isinstance(msg, bytes) and len(msg) == 1:  # rosidl byte: readers give the number
        return msg[0]
    return msg


def same(a: Any, b: Any) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b and type(a) is type(b)
    return a == b


def written_messages() -> dict[str, tuple[str, list[Any]]]:
    """topic -> (type, [rclpy messages]) for every bridge_msgs type and the standard types."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu

    topics: dict[str, tuple[str, list[Any]]] = {}
    for name in MESSAGE_TYPES:
        msgs = []
        for k in range(3):
            msg = sample(name)
            msg.header.stamp.sec = 100 + k
            msgs.append(msg)
        topics[f"/bridge/interop/{name}"] = (f"bridge_msgs/msg/{name}", msgs)
    topics[DIAGNOSTICS_TOPIC] = ("diagnostic_msgs/msg/DiagnosticArray", [fill(DiagnosticArray())])
    topics[CLOCK_TOPIC] = ("rosgraph_msgs/msg/Clock", [fill(Clock(), 5)])
    topics["/bridge/imu/a_left"] = ("sensor_msgs/msg/Imu", [fill(Imu(), 7)])
    return topics


def test_bags_decode_in_rosbags_and_mcap_without_project_code(tmp_path: Path) -> None:
    topics = written_messages()
    bag = tmp_path / "interop"
    with bag_writer.BagWriter(bag, max_bag_size_bytes=3000) as writer:
        t_ns = 1_000_000_000
        for topic, (msgtype, msgs) in topics.items():
            writer.add_topic(topic, msgtype, [bag_writer.make_qos()])
            for msg in msgs:
                writer.write(topic, t_ns, serialize_message(msg))
                t_ns += 1_000_000
    assert len(list(bag.glob("*.mcap"))) > 1  # several split files
    (tmp_path / "check.py").write_text(CHECK)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run(
        [sys.executable, "-I", str(tmp_path / "check.py"), str(bag)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    decoded = json.loads(proc.stdout)
    for reader in ("rosbags", "mcap"):
        assert decoded[reader].keys() == topics.keys(), reader
        for topic, (_, msgs) in topics.items():
            expected = [as_plain(m) for m in msgs]
            assert same(decoded[reader][topic], expected), (reader, topic)
    for topic, (msgtype, _) in topics.items():
        assert decoded["mcap_schemas"][topic] == [msgtype, "ros2msg"]
