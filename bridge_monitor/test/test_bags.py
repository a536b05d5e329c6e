"""Bags without ROS: write/read round trip, splitting, no overwrite, errors, kill recovery."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from bridge_graph import contract
from bridge_graph.contract import (
    CLOCK_TOPIC,
    DECK_TOPIC,
    DIAGNOSTICS_TOPIC,
    MONITOR_STATUS_TOPIC,
    WIND_TOPIC,
    anchorage_topic,
    command_topic,
)
from bridge_monitor import bag_info, bag_reader, bag_recovery, bag_types, bag_writer

PKG_ROOT = Path(__file__).resolve().parents[1]
ANCHORAGE = "bridge_msgs/msg/AnchorageState"
STATUS = "bridge_msgs/msg/MonitorStatus"


def anchorage(k: int) -> dict:
    return {
        "header": {"stamp": 1.0 + k * 1e-3, "frame_id": "anchorage_a_left"},
        "cable_id": "a_left",
        "displacement_m": -0.001 * k,
        "velocity_mps": 0.5,
        "acceleration_mps2": 1.5,
        "stay_tension_n": 2.77e6 + k,
        "slack": k % 2 == 1,
    }


def write_sample_bag(path: Path, n: int = 200, **kwargs: object) -> None:
    with bag_writer.BagWriter(path, **kwargs) as w:
        for k in range(n):
            t = 1_000_000_000 + k * 10_000_000  # 100 Hz from t = 1 s
            w.write_message(anchorage_topic("a_left"), ANCHORAGE, t, anchorage(k))
            w.write_message(CLOCK_TOPIC, "rosgraph_msgs/msg/Clock", t, {"clock": t})


def test_round_trip_values_and_metadata(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    write_sample_bag(bag, 50)
    with bag_writer.BagWriter(tmp_path / "status") as w:
        w.write_message(
            MONITOR_STATUS_TOPIC,
            STATUS,
            5,
            {
                "cable_ids": ["a_left", "b_left"],
                "tendon_mean_power_w": np.array([1.5, -2.5]),
                "polynomial_coefficients": [1.0, 0.2, 30.0],
                "level": 1,
                "message": "warn",
            },
        )
    meta = (bag / "metadata.yaml").read_text()
    assert "version: 9" in meta and "storage_identifier: mcap" in meta
    msgs = bag_reader.read_messages(bag, [anchorage_topic("a_left")])
    assert len(msgs) == 50
    topic, t, msg = msgs[7]
    assert (topic, t) == (anchorage_topic("a_left"), 1_070_000_000)
    assert bag_types.to_dict(msg) == {
        **anchorage(7),
        "header": {"stamp": {"sec": 1, "nanosec": 7_000_000}, "frame_id": "anchorage_a_left"},
    }
    ((_, _, status),) = bag_reader.read_messages(tmp_path / "status")
    assert status.cable_ids == ["a_left", "b_left"]
    assert status.tendon_mean_power_w.tolist() == [1.5, -2.5]
    assert status.polynomial_coefficients.tolist() == [1.0, 0.2, 30.0]
    assert (status.level, status.message, status.zw_margin) == (1, "warn", 0.0)
    summary = bag_reader.summarize(bag)
    assert summary.message_count == 100
    assert (summary.start_ns, summary.end_ns) == (1_000_000_000, 1_490_000_000)
    assert {t.name: (t.msgtype, t.count) for t in summary.topics} == {
        anchorage_topic("a_left"): (ANCHORAGE, 50),
        CLOCK_TOPIC: ("rosgraph_msgs/msg/Clock", 50),
    }


@pytest.mark.ros
def test_type_hash_matches_the_built_interface() -> None:
    """rosbags' RIHS01 hash of each bridge_msgs type equals the one rosidl generated."""
    prefix = next(
        (
            Path(p)
            for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
            if (Path(p) / "share" / "bridge_msgs" / "msg").is_dir()
        ),
        None,
    )
    assert prefix is not None, "bridge_msgs is not built (no ament prefix with its share/)"
    store = bag_types.typestore()
    jsons = sorted((prefix / "share" / "bridge_msgs" / "msg").glob("*.json"))
    sources = Path(__file__).resolve().parents[2].glob("bridge_msgs/msg/*.msg")
    assert len(jsons) == len(list(sources))
    for path in jsons:
        data = json.loads(path.read_text())
        expected = data["type_hashes"][0]["hash_string"]
        assert store.hash_rihs01(f"bridge_msgs/msg/{path.stem}") == expected, path.stem


def test_build_message_rejects_unknown_fields_and_types() -> None:
    with pytest.raises(bag_types.BagError, match="no field"):
        bag_types.build_message(ANCHORAGE, {"cable": "a_left"})
    with pytest.raises(bag_types.BagError, match="unknown message type"):
        bag_types.build_message("nowhere_msgs/msg/Nothing", {})


def test_split_by_size_and_duration(tmp_path: Path) -> None:
    write_sample_bag(tmp_path / "by_size", 400, max_bag_size_bytes=16_000)
    write_sample_bag(tmp_path / "by_time", 400, max_bag_duration_s=1.0)
    for name in ("by_size", "by_time"):
        bag = tmp_path / name
        files = sorted(bag.glob("*.mcap"))
        assert len(files) > 1, name
        assert bag_reader.summarize(bag).files == [f"{name}_{k}.mcap" for k in range(len(files))]
        msgs = list(bag_reader.iter_messages(bag))
        assert len(msgs) == 800
        assert [m.timestamp_ns for m in msgs] == sorted(m.timestamp_ns for m in msgs)
    # 400 samples at 100 Hz = 3.99 s of bag time, split every 1 s: 4 files.
    assert len(list((tmp_path / "by_time").glob("*.mcap"))) == 4
    with Reader(tmp_path / "by_time") as reader:  # rosbags itself reads the split bag
        assert sum(1 for _ in reader.messages()) == 800


def test_never_overwrites(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    write_sample_bag(bag, 3)
    before = (bag / "run_0.mcap").read_bytes()
    with pytest.raises(bag_writer.BagExistsError, match="exists already"):
        bag_writer.BagWriter(bag)
    (tmp_path / "empty_dir").mkdir()
    with pytest.raises(bag_writer.BagExistsError):
        bag_writer.BagWriter(tmp_path / "empty_dir")
    assert (bag / "run_0.mcap").read_bytes() == before


def test_clear_errors_for_missing_truncated_corrupt(tmp_path: Path) -> None:
    with pytest.raises(bag_types.BagError, match="no bag at"):
        bag_reader.summarize(tmp_path / "missing")
    bag = tmp_path / "run"
    write_sample_bag(bag, 100)
    data = (bag / "run_0.mcap").read_bytes()
    (bag / "run_0.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(bag_types.BagError, match="truncated or corrupt"):
        list(bag_reader.iter_messages(bag))
    (bag / "run_0.mcap").write_bytes(b"garbage!" + data[8:])
    with pytest.raises(bag_types.BagError, match="truncated or corrupt"):
        bag_reader.summarize(bag)
    (bag / "run_0.mcap").write_bytes(data)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [this is not\n")
    with pytest.raises(bag_types.BagError, match="truncated or corrupt"):
        bag_reader.summarize(bag)


KILLED_WRITER = textwrap.dedent("""\
    import sys, time
    sys.path.insert(0, sys.argv[2])
    from bridge_graph.contract import WIND_TOPIC
    from bridge_monitor import bag_writer
    w = bag_writer.BagWriter(sys.argv[1], chunk_size_bytes=4096, chunk_interval_s=0.05,
                         max_bag_size_bytes=int(sys.argv[3]))
    w.open()
    k = 0
    while True:
        w.write_message(WIND_TOPIC, "bridge_msgs/msg/WindState", 10**9 + k * 10**7,
                        {"mean_speed_mps": 45.0, "u_fluctuation_mps": float(k)})
        k += 1
        if k == 3000:
            w.flush(force=True)
            print("flushed", k, flush=True)
        if k > 3000:
            time.sleep(0.001)
    """)


@pytest.mark.parametrize("split_bytes", [0, 50_000])
def test_hard_kill_leaves_a_recoverable_prefix(tmp_path: Path, split_bytes: int) -> None:
    bag = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-c", KILLED_WRITER, str(bag), str(PKG_ROOT), str(split_bytes)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        assert line.startswith("flushed"), line
        time.sleep(0.3)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert not (bag / "metadata.yaml").exists()
    assert (len(list(bag.glob("*.mcap"))) > 1) == bool(split_bytes)
    with pytest.raises(bag_types.BagError, match="ros2 bag reindex"):
        bag_reader.summarize(bag)
    summary = bag_recovery.recover_bag(bag)
    assert summary.message_count >= 3000
    values = [
        bag_types.to_dict(msg)["u_fluctuation_mps"] for _, _, msg in bag_reader.read_messages(bag)
    ]
    assert values == [float(k) for k in range(len(values))]  # an unbroken prefix
    with Reader(bag) as reader:
        assert sum(1 for _ in reader.messages()) == summary.message_count
    # A finished bag recovers to itself.
    assert bag_recovery.recover_bag(bag).message_count == summary.message_count


def test_bag_info_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "run"
    write_sample_bag(bag, 20)
    assert bag_info.main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert "Storage id:        mcap" in out
    assert "Duration:          0.190000000s" in out
    assert (
        "Topic: /bridge/anchorage/a_left | Type: bridge_msgs/msg/AnchorageState | Count: 20" in out
    )
    assert bag_info.main([str(bag), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["message_count"] == 40 and info["duration_s"] == pytest.approx(0.19)
    assert bag_info.main([str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no bag at" in err


def test_simulator_writes_the_graph_topics_without_ros(tmp_path: Path) -> None:
    bag = tmp_path / "sim"
    with bag_writer.BagWriter(bag) as w:
        for k in range(3):
            t = 0.01 * k
            bag_writer.write_graph_message(w, CLOCK_TOPIC, t, {})
            for cable in contract.CABLES:
                bag_writer.write_graph_message(
                    w,
                    anchorage_topic(cable),
                    t,
                    {"cable_id": cable, "displacement_m": -0.01 * k},
                )
                bag_writer.write_graph_message(
                    w,
                    command_topic(cable),
                    t,
                    {"cable_id": cable, "ram_displacement_m": 0.001 * k, "mode": 1},
                )
            bag_writer.write_graph_message(w, DECK_TOPIC, t, {"z_left_m": 0.02})
            bag_writer.write_graph_message(w, WIND_TOPIC, t, {"mean_speed_mps": 45.0})
            bag_writer.write_graph_message(
                w,
                MONITOR_STATUS_TOPIC,
                t,
                {"cable_ids": list(contract.CABLES), "tendon_mean_power_w": [1.0, 2.0, 3.0, 4.0]},
            )
            bag_writer.write_graph_message(
                w,
                DIAGNOSTICS_TOPIC,
                t,
                {
                    "status": [
                        {"level": 1, "name": "plant", "values": [{"key": "step", "value": str(k)}]}
                    ]
                },
            )
    summary = bag_reader.summarize(bag)
    assert {t.name: t.msgtype for t in summary.topics} == {
        CLOCK_TOPIC: "rosgraph_msgs/msg/Clock",
        **{anchorage_topic(c): ANCHORAGE for c in contract.CABLES},
        **{command_topic(c): "bridge_msgs/msg/TendonCommand" for c in contract.CABLES},
        DECK_TOPIC: "bridge_msgs/msg/DeckState",
        WIND_TOPIC: "bridge_msgs/msg/WindState",
        MONITOR_STATUS_TOPIC: STATUS,
        DIAGNOSTICS_TOPIC: "diagnostic_msgs/msg/DiagnosticArray",
    }
    assert all(t.count == 3 for t in summary.topics)
    msgs = bag_reader.read_messages(bag)
    by_topic = {}
    for topic, t_ns, msg in msgs:
        by_topic.setdefault(topic, []).append((t_ns, msg))
    t_ns, cmd = by_topic[command_topic("b_right")][2]
    assert t_ns == 20_000_000 and (cmd.header.stamp.sec, cmd.header.stamp.nanosec) == (0, t_ns)
    assert cmd.header.frame_id == "tendon_b_right" and cmd.ram_displacement_m == 0.002
    assert by_topic[CLOCK_TOPIC][1][1].clock.nanosec == 10_000_000
    assert by_topic[anchorage_topic("a_left")][0][1].header.frame_id == "anchorage_a_left"
    diag = by_topic[DIAGNOSTICS_TOPIC][2][1]
    assert diag.status[0].values[0].value == "2" and diag.status[0].level == 1
    with pytest.raises(bag_types.BagError, match="not one of the graph's topics"):
        bag_types.graph_topic_type("/bridge/anchorage/c_left")
