"""The scenario switch of the live view: a scenario's ``live:`` section makes
bridge-run start `bridge_monitor live` in a process of its own, and a Foxglove client reaches
the running graph through it."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from rclpy.serialization import deserialize_message
from test_runner import plant, start_run, write_scenario

from bridge_bringup.runner import GraphRunner
from bridge_bringup.scenario import ScenarioError, load_scenario
from bridge_graph.contract import DECK_TOPIC, WIND_TOPIC
from bridge_msgs.msg import DeckState
from support.foxglove_client import FoxgloveClient

pytestmark = pytest.mark.ros


def scenario(path: Path, live, grouping: str = "processes") -> Path:
    return write_scenario(
        path,
        name="live_short",
        duration_s=6.0,
        grouping=grouping,
        main="plant",
        record=False,
        report=False,
        live=live,
        nodes={"plant": plant(6.0, 40.0, clock_mode="realtime")},
    )


@pytest.mark.parametrize("grouping", ["processes", "single_process"])
def test_live_section_starts_the_live_node_in_its_own_process(tmp_path, grouping):
    sc = load_scenario(str(scenario(tmp_path / "s.yaml", {"port": 0, "page_port": 9001}, grouping)))
    assert sc.live == {"port": 0, "page_port": 9001}
    cmds = dict(GraphRunner(sc, tmp_path, record=False, report=False, quiet=True).commands())
    argv = cmds["live"]
    assert argv[0].endswith("lib/bridge_monitor/live")
    assert argv[1:4] == ["--ros-args", "-r", "__node:=live"]
    assert sorted(zip(argv[4::2], argv[5::2], strict=True)) == [
        ("-p", "page_port:=9001"),
        ("-p", "port:=0"),
    ]
    assert load_scenario(str(scenario(tmp_path / "t.yaml", True))).live == {}
    assert load_scenario(str(scenario(tmp_path / "e.yaml", {}))).live == {}
    assert load_scenario(str(scenario(tmp_path / "f.yaml", False))).live is None
    with pytest.raises(ScenarioError, match="'live'"):
        load_scenario(str(scenario(tmp_path / "bad.yaml", 3)))


def test_bridge_run_with_live_relays_the_running_graph(tmp_path):
    sc = scenario(tmp_path / "live.yaml", {"port": 0, "page_port": 0})
    proc = start_run(sc, tmp_path / "runs")
    try:
        port = None
        end = time.monotonic() + 60
        while port is None and time.monotonic() < end and proc.poll() is None:
            for log in (tmp_path / "runs").glob("*/logs/live.log"):
                for line in log.read_text().splitlines():
                    if "Foxglove WebSocket server on ws://" in line:
                        port = int(line.split("ws://", 1)[1].split(":")[1].split()[0])
            time.sleep(0.1)
        assert port is not None, "the live node did not start"
        client = FoxgloveClient.open(port)
        try:
            ids = client.wait_channels([DECK_TOPIC, WIND_TOPIC])
            client.subscribe([ids[DECK_TOPIC]])
            assert client.until(lambda: len(client.by_channel(ids[DECK_TOPIC])) > 5, 30)
            decks = [
                deserialize_message(m.payload, DeckState)
                for m in client.by_channel(ids[DECK_TOPIC])
            ]
            assert all(d.header.frame_id == "deck_midspan" for d in decks)
            assert len({d.header.stamp.nanosec for d in decks}) == len(decks)
        finally:
            client.close()
        out, _ = proc.communicate(timeout=120)
        assert proc.returncode == 0, out
        assert "live view: Foxglove ws://127.0.0.1:0" in out
    finally:
        if proc.poll() is None:
            proc.kill()
