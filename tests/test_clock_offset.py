"""A sensor host whose clock is off, in a realtime run: what the tendons and the rams do.

The realtime plant at 100 Hz for 12 s (tests/support/recording_plant.py), the four tendons of
tests/fixtures/partition.yaml on the deck's sample clock (use_sim_time: the plant's /clock), each
reading its anchorage through tests/support/clock_relay.py, which restamps the samples as a
sensor driver on a host whose clock is off by OFFSETS_S would (nothing in the product is told).
Every node but the relay keeps the deck's clock, so the offset is the sensor host's against all
the others. Measured before (DEPLOYMENT.md, "Clocks"): a tendon whose samples were 2 s ahead
accepted one in 21 (re-synchronizing on them), its ram held between, and never faulted; one
whose samples were behind, or ahead by less than max_stamp_lead_s, controlled on them, and the
plant applied its commands whatever their stamps. Now:

- 2 s ahead (a_left), beyond the tendon's max_stamp_lead_s (0.5 s): the tendon rejects every
  sample and FAULTs within watchdog_timeout_s, its diagnostic naming the lead ("clock: samples
  stamped 2.0.. s ahead of this node's clock ..."); its ram never moves from neutral;
- 0.3 s ahead (a_right), within the tendon's lead: the tendon controls, but its commands are
  stamped 0.3 s after the plant's latest sample, beyond ram_max_command_age_s (0.1 s): the ram
  refuses them (stale_commands_a_right), its message naming the lead; the ram stays at neutral;
- 2 s behind (b_left): the tendon controls (a lag cannot tell a late sample from a clock
  behind; its diagnostic shows the lag, stamp_lag_s about 2 s); the ram refuses its commands as
  2 s stale, and says so; neutral;
- no offset (b_right): controlled as usual through the relay, its ram moving (at most one
  command in a hundred refused as late, a loaded host's realtime tail).

One seeded case (Bridge 2 at 40 m/s, seed 5), about 30 s.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor

from bridge_bringup.scenario import load_scenario
from bridge_graph.contract import CABLES, DIAGNOSTICS_TOPIC
from bridge_plant.plant_status import PLANT_STATUS_NAME
from support.clock_relay import skewed_topic
from support.host_graph import group_spec
from support.host_graph import stop as stop_procs

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "tests" / "fixtures" / "partition.yaml"
SUPPORT = REPO / "tests" / "support"
#: The sensor host's clock against the deck's, per cable, s (positive: ahead).
OFFSETS_S = {"a_left": 2.0, "a_right": 0.3, "b_left": -2.0, "b_right": 0.0}
#: The plant's run (simulated = wall s), and the tendons' head start, s.
DURATION_S, HEAD_START_S = 12.0, 6.0
#: How long the plant may take, s.
RUN_TIMEOUT_S = 90.0


def _diagnostics_listener(out: dict[str, Any], stop: threading.Event) -> None:
    """Keep the latest DiagnosticStatus per name (and the plant's every message) until stop."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("clock_test_listener", context=ctx)
    plant_messages: list[str] = out.setdefault("plant_messages", [])

    def on(arr: DiagnosticArray) -> None:
        for st in arr.status:
            out[st.name] = {
                "level": st.level[0] if isinstance(st.level, bytes) else int(st.level),
                "message": st.message,
                "values": {kv.key: kv.value for kv in st.values},
            }
            if st.name == PLANT_STATUS_NAME:
                plant_messages.append(st.message)

    node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, on, 100)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


@pytest.fixture(scope="module")
def offset_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("clock_offset")
    spec = {n.name: n for n in load_scenario(str(SCENARIO)).nodes}
    tendons = []
    for c in CABLES:
        n = spec[f"tendon_{c}"]
        n.parameters.update(use_sim_time=True, input_topic=skewed_topic(c))
        tendons.append(n)
    plant = spec["plant"]
    plant.parameters["duration_s"] = DURATION_S
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "OPENBLAS_NUM_THREADS": "1"}
    record = root / "plant.json"
    argv = {
        "relay": [sys.executable, str(SUPPORT / "clock_relay.py"),
                  *(f"{c}={s!r}" for c, s in OFFSETS_S.items())],
        "tendons": [sys.executable, "-m", "bridge_bringup.node_group",
                    str(group_spec(root / "tendons.json", tendons)), "--main",
                    "tendon_a_left", "--executor", "events"],
        "plant": [sys.executable, str(SUPPORT / "recording_plant.py"), str(record),
                  *plant.ros_args()],
    }  # fmt: skip
    diags: dict[str, Any] = {}
    stop = threading.Event()
    listener = threading.Thread(target=_diagnostics_listener, args=(diags, stop), daemon=True)
    listener.start()
    procs: dict[str, subprocess.Popen[str]] = {}
    try:
        for name in ("relay", "tendons", "plant"):
            if name == "plant":
                time.sleep(HEAD_START_S)
            with (root / f"{name}.log").open("w") as log:
                procs[name] = subprocess.Popen(argv[name], env=env, text=True, stdout=log,
                                               stderr=subprocess.STDOUT)  # fmt: skip
        procs["plant"].wait(timeout=RUN_TIMEOUT_S)
        time.sleep(1.5)  # the last diagnostics (1 Hz)
    finally:
        stop_procs(list(procs.values()), 20.0)
        stop.set()
        listener.join(timeout=10)
    return {"record": json.loads(record.read_text()), "diags": diags, "root": root}


def _tendon(diags: dict[str, Any], cable: str) -> dict[str, Any]:
    (status,) = [v for k, v in diags.items() if k.endswith(f": tendon {cable}")]
    return status


def test_a_sensor_clock_off_is_a_stated_fault_and_the_ram_stays_at_neutral(
    offset_run: dict[str, Any],
) -> None:
    rec, diags = offset_run["record"], offset_run["diags"]
    assert rec["exit_code"] == 0, offset_run["root"]
    steps = rec["steps"]
    rams = {c: [r[c][0] for _t, _k, r in steps] for c in CABLES}
    plant = diags[PLANT_STATUS_NAME]["values"]
    figures: dict[str, Any] = {}
    # 2 s ahead: the tendon FAULTs on the clock, naming the lead; never a valid sample
    ahead = _tendon(diags, "a_left")
    assert ahead["values"]["mode"] == "FAULT", ahead
    # 2 s, give or take a sample of /clock latency
    assert re.match(r"FAULT: clock: samples stamped (1\.9|2\.0)\d\d s ahead of this node's clock",
                    ahead["message"]), ahead["message"]  # fmt: skip
    assert ahead["values"]["samples_accepted"] == "0" and int(ahead["values"]["faults"]) == 1
    lead = float(ahead["values"]["stamp_lead_s"])
    assert 1.9 <= lead <= 2.1, lead
    figures["a_left_stamp_lead_s"] = lead
    # 0.3 s ahead: the tendon controls; the ram refuses commands stamped ahead of its samples
    early = _tendon(diags, "a_right")
    assert early["values"]["mode"] == "ACTIVE" and int(early["values"]["samples_accepted"]) > 0
    assert int(plant["stale_commands_a_right"]) > 0, plant
    # 0.3 s less the loop's latency (the plant's latest sample is newer than the one answered)
    early_ram = r"ram a_right \w+: a command stamped 0\.[23]\d\d s after the latest sample"
    assert any(re.search(early_ram, m) for m in diags["plant_messages"]), set(
        diags["plant_messages"]
    )
    # 2 s behind: the tendon controls, showing the lag; the ram refuses its 2 s stale commands
    late = _tendon(diags, "b_left")
    assert late["values"]["mode"] == "ACTIVE" and int(late["values"]["samples_accepted"]) > 0
    lag = float(late["values"]["stamp_lag_s"])
    assert 1.9 <= lag <= 2.1, lag  # 2 s, give or take a sample of /clock latency
    figures["b_left_stamp_lag_s"] = lag
    assert int(plant["stale_commands_b_left"]) > 0, plant
    late_ram = r"ram b_left \w+: a stale command: it answers a sample 2\.\d\d\d s before"
    assert any(re.search(late_ram, m) for m in diags["plant_messages"]), set(
        diags["plant_messages"]
    )
    for c in ("a_left", "a_right", "b_left"):  # the rams of the clocks off: never moved
        assert max(abs(s) for s in rams[c]) == 0.0, (c, max(abs(s) for s in rams[c]))
        figures[f"stale_commands_{c}"] = int(plant[f"stale_commands_{c}"])
    # no offset: controlled through the relay as usual, its ram moving
    assert _tendon(diags, "b_right")["values"]["mode"] == "ACTIVE"
    assert plant["ram_guard_b_right"] == "follow", plant
    # realtime on a loaded host: a command may miss ram_max_command_age_s (0.1 s) now and then
    # and is refused like any stale one (1 of about 1200 once in CI); the clocks off, every one
    stale = int(plant["stale_commands_b_right"])
    assert stale <= len(steps) // 100, (stale, len(steps))
    figures["stale_commands_b_right"] = stale
    assert max(abs(s) for s in rams["b_right"]) > 1e-4
    print(f"\nclock offsets: {json.dumps(figures)}")
