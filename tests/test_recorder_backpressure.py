"""A lockstep graph whose recorder runs in a process of its own keeps its bag complete: the
plant waits for a recorder that reports its progress (bridge_monitor record --progress;
bridge_plant.recorder_pacing).

The plant runs without tendons, so it steps as fast as it can publish, in bursts of samples
between its executor's turns; the recorder's subscription queues are made short (--qos-depth)
so that a recorder left behind loses messages soon. The plant's diagnostics (recorded in the
bag) show that it had to wait for the recorder; every topic holds one message per sample.
(Measured on the test machine before the recorder took its queued messages at once, the same
run without the back-pressure lost 770 messages a topic; since, the recorder about keeps up
with a free-running plant, and a run without it is not a test of anything.)
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from support.diagnostics import last_diagnostics
from support.graph_digests import bag_digests

pytestmark = pytest.mark.ros

RATE_HZ, DURATION_S = 200.0, 20.0
SAMPLES = round(RATE_HZ * DURATION_S) + 1  # 0 .. n
SAMPLE_TOPICS = (
    "/bridge/anchorage/a_left",
    "/bridge/anchorage/a_right",
    "/bridge/anchorage/b_left",
    "/bridge/anchorage/b_right",
    "/bridge/deck/midspan",
    "/bridge/wind",
    "/clock",
)
QUEUE = 300  # the recorder's keep-last depth per topic, messages
MAX_LAG = 4  # samples the plant may run ahead of the bag: less than a burst of its samples


def record_plant_run(
    tmp_path: Path, max_lag: int
) -> tuple[dict[str, int], dict[str, int], str, dict[str, str]]:
    """(messages per topic in the bag, the recorder's lost messages per topic, plant stderr,
    the plant's last diagnostic values)."""
    bag = tmp_path / f"bag_lag{max_lag}"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    rec = subprocess.Popen(
        [sys.executable, "-m", "bridge_monitor.recorder_node", "-o", str(bag), "--graph-topics",
         "--progress", "--qos-depth", str(QUEUE), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    plant = None
    try:
        time.sleep(2.0)  # the recorder's graph subscriptions are made at its start
        params = {
            "preset": "flexible", "rate_hz": RATE_HZ, "duration_s": DURATION_S,
            "clock_mode": "lockstep", "startup_wait_s": 3.0, "startup_wait_for": "bag_recorder",
            "command_timeout_s": 10.0, "recorder_max_lag_samples": max_lag,
        }  # fmt: skip
        args = [sys.executable, "-m", "bridge_plant.plant_node", "--ros-args"]
        for k, v in params.items():
            args += ["-p", f"{k}:={v}"]
        plant = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _, plant_err = plant.communicate(timeout=240)
        assert plant.returncode == 0, plant_err
    finally:
        if plant is not None and plant.poll() is None:
            plant.kill()
        rec.send_signal(signal.SIGINT)
        _, rec_err = rec.communicate(timeout=60)
    assert rec.returncode == 0, rec_err
    counts = {t: int(d["count"]) for t, d in bag_digests(bag).items()}
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    lost = json.loads(meta["custom_data"]["recorder_lost_messages"])
    plant = next(v for name, v in last_diagnostics(bag).items() if name.startswith("bridge_plant"))
    return counts, lost, plant_err, plant


def test_the_plant_waits_for_the_recorder_and_the_bag_is_complete(tmp_path: Path) -> None:
    counts, lost, err, plant = record_plant_run(tmp_path, MAX_LAG)
    assert lost == {}, lost
    assert {t: counts.get(t) for t in SAMPLE_TOPICS} == dict.fromkeys(SAMPLE_TOPICS, SAMPLES)
    assert "/bridge/recorder/progress" not in counts  # it steers the recording; not recorded
    assert "the recorder wrote nothing new" not in err, err
    assert int(plant["recorder_waits"]) > 0 and plant["recorder_timeouts"] == "0", plant
    assert int(plant["recorder_lag_samples"]) <= MAX_LAG + 1, plant
