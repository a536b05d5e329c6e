"""Bags the project did not write: MCAP files made with the mcap library's own writer.

The layouts are those rosbag2's writers produce: zstd and lz4 chunks, schema and channel
records repeated in the summary, statistics, several files listed in a rosbag2 metadata.yaml,
and channel QoS that differ from metadata.yaml's (as in rosbag2's own `talker` test bag, which
rosbags' bag-level reader then reads as empty). A file whose chunks carry no message index
(rosbags' index then reaches none of its messages) must be announced on stderr with both
counts and still be read in full, through the mcap library. The messages are real CDR of the
graph's AnchorageState and of std_msgs/String.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from io import StringIO
from pathlib import Path

import pytest
from mcap.writer import CompressionType, IndexType, Writer
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.metadata import dump_qos_v9
from ruamel.yaml import YAML

from bridge_graph.contract import anchorage_topic
from bridge_monitor import bag_info, bag_reader, bag_types, bag_writer

ANCHORAGE_TOPIC = anchorage_topic("a_left")
ANCHORAGE = "bridge_msgs/msg/AnchorageState"
STRING = "std_msgs/msg/String"
T0_NS = 1_700_000_000_000_000_000
PER_FILE = 12  # messages of each topic in each file
REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class FileLayout:
    compression: CompressionType
    index_types: IndexType = IndexType.ALL


def qos_text(transient_local: bool) -> str:
    """Offered QoS profiles as rosbag2 writes them: a YAML text."""
    stream = StringIO()
    qos = [bag_writer.make_qos(transient_local=transient_local)]
    YAML(typ="safe").dump(dump_qos_v9(qos), stream)
    return stream.getvalue()


def cdr(msgtype: str, k: int) -> bytes:
    """A message's CDR bytes, made with rosbags' serializer (not the project's writer)."""
    if msgtype == STRING:
        values = {"data": f"hello {k}"}
    else:
        values = {
            "header": {"stamp": k * 0.01, "frame_id": "anchorage_a_left"},
            "cable_id": "a_left",
            "displacement_m": -0.001 * k,
            "velocity_mps": 0.5,
            "acceleration_mps2": 1.5 + k,
            "stay_tension_n": 2.77e6 + k,
            "slack": k % 2 == 1,
        }
    store = bag_types.typestore()
    return bag_types.serialize(msgtype, bag_types.build_message(msgtype, values, store), store)


def write_foreign_bag(bag: Path, layouts: list[FileLayout]) -> list[bag_reader.BagMessage]:
    """A rosbag2 bag of len(layouts) MCAP files written by the mcap library; what it holds.

    The chunks are small (several a file), the summary repeats the schemas and channels, and
    the channels' QoS differ from the ones metadata.yaml lists for the chatter topic.
    """
    bag.mkdir()
    store = bag_types.typestore()
    topics = [(ANCHORAGE_TOPIC, ANCHORAGE), ("/chatter", STRING)]
    written: list[bag_reader.BagMessage] = []
    files = []
    for n, layout in enumerate(layouts):
        name = f"{bag.name}_{n}.mcap"
        with (bag / name).open("wb") as fh:
            writer = Writer(
                fh, chunk_size=400, compression=layout.compression, index_types=layout.index_types
            )
            writer.start(profile="ros2", library="a foreign writer")
            channels = {}
            for topic, msgtype in topics:
                text = store.generate_msgdef(msgtype, ros_version=2)[0]
                schema = writer.register_schema(msgtype, "ros2msg", text.encode())
                meta = {"offered_qos_profiles": qos_text(transient_local=topic == "/chatter")}
                channels[topic] = writer.register_channel(topic, "cdr", schema, meta)
            first = len(written)
            for k in range(n * PER_FILE, (n + 1) * PER_FILE):
                for j, (topic, msgtype) in enumerate(topics):
                    t_ns = T0_NS + k * 10_000_000 + j * 1000
                    data = cdr(msgtype, k)
                    writer.add_message(channels[topic], t_ns, data, t_ns)
                    written.append(bag_reader.BagMessage(topic, msgtype, t_ns, data))
            writer.finish()
        mine = written[first:]
        files.append(
            {
                "path": name,
                "starting_time": {"nanoseconds_since_epoch": mine[0].timestamp_ns},
                "duration": {"nanoseconds": mine[-1].timestamp_ns - mine[0].timestamp_ns},
                "message_count": len(mine),
            }
        )
    info = {
        "version": 9,
        "storage_identifier": "mcap",
        "relative_file_paths": [f["path"] for f in files],
        "duration": {"nanoseconds": written[-1].timestamp_ns - written[0].timestamp_ns},
        "starting_time": {"nanoseconds_since_epoch": written[0].timestamp_ns},
        "message_count": len(written),
        "topics_with_message_count": [
            {
                "message_count": sum(m.topic == topic for m in written),
                "topic_metadata": {
                    "name": topic,
                    "type": msgtype,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": qos_text(transient_local=False),
                    "type_description_hash": "",
                },
            }
            for topic, msgtype in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "files": files,
        "custom_data": {},
        "ros_distro": "jazzy",
    }
    with (bag / "metadata.yaml").open("w") as fh:
        YAML().dump({"rosbag2_bagfile_information": info}, fh)
    return written


def test_zstd_and_lz4_files_read_in_full_with_topics_times_and_bytes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "foreign"
    zstd, lz4 = FileLayout(CompressionType.ZSTD), FileLayout(CompressionType.LZ4)
    written = write_foreign_bag(bag, [zstd, lz4, zstd])
    with Reader(bag) as reader:  # the layout rosbags' bag-level reader reads short
        assert sum(1 for _ in reader.messages()) < len(written)

    assert list(bag_reader.iter_messages(bag)) == written
    assert "warning" not in capsys.readouterr().err  # rosbags read every file itself

    summary = bag_reader.summarize(bag)
    assert summary.message_count == len(written)
    assert {t.name: t.count for t in summary.topics} == {ANCHORAGE_TOPIC: 36, "/chatter": 36}
    assert summary.files == [f"foreign_{n}.mcap" for n in range(3)]

    chatter = [m for m in written if m.topic == "/chatter"]
    assert list(bag_reader.iter_messages(bag, ["/chatter"])) == chatter
    offset = list(bag_reader.iter_messages(bag, start_offset_s=0.2))
    assert offset == [m for m in written if m.timestamp_ns >= T0_NS + 200_000_000]
    decoded = bag_reader.read_messages(bag, [ANCHORAGE_TOPIC])
    assert [msg.acceleration_mps2 for _, _, msg in decoded] == [1.5 + k for k in range(36)]


def test_a_file_rosbags_reads_short_is_announced_and_read_with_mcap(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "noindex"
    no_message_index = FileLayout(CompressionType.LZ4, IndexType.CHUNK)
    written = write_foreign_bag(bag, [FileLayout(CompressionType.ZSTD), no_message_index])

    assert list(bag_reader.iter_messages(bag)) == written
    err = capsys.readouterr().err.splitlines()
    assert err == [
        f"warning: bag {bag}: rosbags reaches 0 of the 24 messages MCAP statistics claim for "
        "noindex_1.mcap; reading that file with the mcap library"
    ]
    # The decision is made before anything is yielded: filter and offset hold on both paths.
    chatter = list(bag_reader.iter_messages(bag, ["/chatter"], start_offset_s=0.1))
    assert chatter == [
        m for m in written if m.topic == "/chatter" and m.timestamp_ns >= T0_NS + 100_000_000
    ]
    assert "reaches 0 of the 12 messages" in capsys.readouterr().err


def test_a_file_read_short_after_the_fact_gets_its_missing_messages_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    bag = tmp_path / "late"
    written = write_foreign_bag(
        bag, [FileLayout(CompressionType.ZSTD), FileLayout(CompressionType.ZSTD, IndexType.CHUNK)]
    )
    # Suppose the pre-count were wrong: rosbags yields nothing of the second file.
    monkeypatch.setattr(bag_reader, "_reachable", lambda storage: {"/chatter": 10**6})

    read = list(bag_reader.iter_messages(bag))
    assert sorted(read, key=lambda m: m.timestamp_ns) == written  # each message once
    assert capsys.readouterr().err.splitlines() == [
        f"warning: bag {bag}: rosbags read 0 of the 24 messages MCAP statistics claim for "
        "late_1.mcap; reading the rest with the mcap library"
    ]


def test_bag_info_of_a_foreign_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "info"
    write_foreign_bag(bag, [FileLayout(CompressionType.LZ4), FileLayout(CompressionType.ZSTD)])
    assert bag_info.main([str(bag), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["message_count"] == 48
    assert {t["name"]: t["count"] for t in summary["topics"]} == {
        ANCHORAGE_TOPIC: 24,
        "/chatter": 24,
    }


@pytest.mark.ros
def test_ros2_bag_play_publishes_every_message_of_a_foreign_bag(tmp_path: Path) -> None:
    bag = tmp_path / "play"
    write_foreign_bag(
        bag, [FileLayout(CompressionType.ZSTD), FileLayout(CompressionType.LZ4, IndexType.CHUNK)]
    )
    proc = subprocess.run(
        [sys.executable, "-m", "bridge_monitor.player_node", str(bag), "--rate", "0"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )
    assert proc.returncode == 0, proc.stderr
    assert f"Published 48 messages from '{bag}'" in proc.stdout
    assert "rosbags reaches 0 of the 24 messages" in proc.stderr
