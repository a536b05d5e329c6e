"""A full disk while recording: the bag is closed with its complete chunks, in one line.

The disk is a small tmpfs mounted for the test (root only; skipped with the reason where the
kernel refuses the mount)."""

from __future__ import annotations

import contextlib
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from bridge_monitor import bag_reader, bag_writer
from bridge_monitor.bag_types import BagError

TOPIC = "/bridge/wind"
FIELDS = {"height_m": 16.0, "mean_speed_mps": 45.0, "u_fluctuation_mps": 1.25}


@contextlib.contextmanager
def small_disk(size_kib: int) -> Iterator[Path]:
    """A tmpfs of size_kib KiB mounted on a fresh folder, unmounted at the end."""
    folder = Path(tempfile.mkdtemp(prefix="bridge_small_disk_"))
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size_kib}k", "tmpfs", str(folder)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        folder.rmdir()
        pytest.skip(f"cannot mount a small tmpfs here ({done.stderr.strip()}): needs root")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=False)
        folder.rmdir()


def fill_until_refused(writer: bag_writer.BagWriter, limit: int = 1_000_000) -> tuple[int, str]:
    """Write wind messages until the writer refuses; (messages offered, the refusal)."""
    for k in range(limit):
        try:
            bag_writer.write_graph_message(writer, TOPIC, k * 0.01, FIELDS)
        except bag_writer.BagWriteError as exc:
            return k + 1, str(exc)
    raise AssertionError(f"the disk never filled in {limit} messages")


def test_a_full_disk_closes_the_bag_with_its_complete_chunks() -> None:
    with small_disk(2048) as disk:
        bag = disk / "run"
        writer = bag_writer.BagWriter(bag, chunk_size_bytes=64 * 1024)
        writer.open()
        assert (bag / bag_writer.RESERVE_NAME).stat().st_size == bag_writer.RESERVE_BYTES
        offered, refusal = fill_until_refused(writer)
        assert "\n" not in refusal and "No space left on device" in refusal
        assert f"closed it with the {writer.message_count} messages" in refusal
        assert not (bag / bag_writer.RESERVE_NAME).exists()
        # what the refusal and the metadata say is what the bag holds, in order, complete
        summary = bag_reader.summarize(bag)
        assert summary.message_count == writer.message_count > 0
        stamps = [m.timestamp_ns for m in bag_reader.iter_messages(bag)]
        assert len(stamps) == writer.message_count
        assert stamps == [round(k * 0.01 * 1e9) for k in range(len(stamps))]
        lost = int(refusal.split("the last ")[1].split(" messages")[0])
        assert len(stamps) + lost == offered
        with pytest.raises(BagError, match="failed"):
            bag_writer.write_graph_message(writer, TOPIC, 1e6, FIELDS)


def test_no_room_for_the_reserve_is_refused_before_recording() -> None:
    with small_disk(512) as disk:
        writer = bag_writer.BagWriter(disk / "run")
        with pytest.raises(bag_writer.BagWriteError, match="need at least 1024 KiB free"):
            writer.open()


REPO = Path(__file__).resolve().parents[2]


def one_line_error(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip() and not ln.startswith("\r")]
    assert "Traceback" not in stderr, stderr
    errors = [ln for ln in lines if "error:" in ln]
    assert len(errors) == 1, stderr
    return errors[0]


def test_bridge_sim_bag_on_a_full_disk_says_so_in_one_line() -> None:
    with small_disk(3072) as disk:
        bag = disk / "sim"
        done = subprocess.run(
            [str(REPO / "ros_ws/bin/bridge-sim"), "--duration", "120", "--bag", str(bag)],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert done.returncode == 2, done.stderr
        line = one_line_error(done.stderr)
        assert "No space left on device" in line and "closed it with the" in line, line
        held = int(line.split("closed it with the ")[1].split(" messages")[0])
        assert bag_reader.summarize(bag).message_count == held > 0


@pytest.mark.ros
def test_the_recorder_on_a_full_disk_closes_the_bag_and_ends_in_one_line() -> None:
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    with small_disk(2048) as disk:
        bag = disk / "rec"
        rec = subprocess.Popen(
            [str(REPO / "ros_ws/bin/ros2"), "bag", "record", "-o", str(bag), "/bridge/filler"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        try:
            node = rclpy.create_node("disk_filler", context=ctx)
            qos = QoSProfile(
                depth=1, history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE
            )
            pub = node.create_publisher(String, "/bridge/filler", qos)
            end = time.monotonic() + 30.0
            while pub.get_subscription_count() == 0 and time.monotonic() < end:
                time.sleep(0.05)
            msg = String(data="x" * 4000)
            sent = 0
            while rec.poll() is None and time.monotonic() < end and sent < 2000:
                pub.publish(msg)
                sent += 1
                time.sleep(0.001)
            code = rec.wait(timeout=20.0)
        finally:
            rclpy.shutdown(context=ctx)
            if rec.poll() is None:
                rec.kill()
        stderr = rec.stderr.read() if rec.stderr else ""
        assert code == 1, stderr
        assert "No space left on device" in stderr and "Traceback" not in stderr, stderr
        held = int(stderr.split("closed it with the ")[-1].split(" messages")[0])
        assert bag_reader.summarize(bag).message_count == held > 0
