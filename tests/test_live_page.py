"""The operator's page in a real browser: it shows what the topics carried.

The live node runs beside a graph that publishes known values (this process, at 20 Hz);
headless Chromium (Debian's package, installed by tests/support/chromium where missing) loads
the page from the node, lets its scripts poll for a few seconds of virtual time, and the test
reads the rendered DOM: the worst diagnostic, wind, sigma_Z, power, the margins and predicted
flutter speed, the tendon modes, and the two plots must show what the topics carried.
"""

from __future__ import annotations

import math
import threading
import time
from html.parser import HTMLParser

import pytest
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from bridge_graph.contract import (
    CABLES,
    DECK_TOPIC,
    DIAGNOSTICS_TOPIC,
    MODE_NAMES,
    MONITOR_STATUS_TOPIC,
    command_topic,
    s_to_stamp_ns,
    split_stamp,
)
from support.chromium import dump_dom, ensure_chromium, screenshot
from support.foxglove_client import start_live
from support.graph_publisher import GraphPublisher

pytestmark = pytest.mark.ros

MODES = {"a_left": 1, "a_right": 2, "b_left": 3, "b_right": 0}
STATUS = {
    "mean_wind_mps": 38.5,
    "sigma_z_left_m": 0.0123,
    "sigma_z_right_m": 0.0234,
    "total_mean_power_w": 1234.5,
    "total_mean_power_hp": 1.6555,
    "tendon_mean_power_w": [100.25, 200.5, 300.75, 633.0],
    "zw_margin": 0.0352,
    "hurwitz_margin": 0.0456,
    "prediction_valid": True,
    "predicted_flutter_speed_mps": 47.25,
    "predicted_flutter_speed_std_mps": 1.5,
    "level": 1,
    "message": "sigma_Z above 0.3 m",
}


class Dom(HTMLParser):
    """Elements of a rendered page by id, data-field and data-cable: (attributes, text)."""

    def __init__(self, html: str) -> None:
        super().__init__()
        self.by_key: dict[str, tuple[dict[str, str], str]] = {}
        self.tags: list[str] = []
        self._open: list[tuple[str, str | None, dict[str, str], list[str]]] = []
        self.feed(html)

    def handle_starttag(self, tag: str, attrs: list) -> None:
        a = {k: v or "" for k, v in attrs}
        self.tags.append(tag)
        key = (
            a.get("id")
            or (f"field:{a['data-field']}" if "data-field" in a else None)
            or (f"cable:{a['data-cable']}" if "data-cable" in a else None)
        )
        if tag not in ("br", "img", "input", "meta", "link"):
            self._open.append((tag, key, a, []))

    def handle_endtag(self, tag: str) -> None:
        while self._open:
            t, key, a, text = self._open.pop()
            joined = "".join(text)
            if self._open:
                self._open[-1][3].append(joined)
            if key:
                self.by_key[key] = (a, joined.strip())
            if t == tag:
                return

    def handle_data(self, data: str) -> None:
        if self._open:
            self._open[-1][3].append(data)

    def value(self, key: str) -> str:
        return self.by_key[key][0].get("data-value", "")

    def text(self, key: str) -> str:
        return self.by_key[key][1]


class KnownGraph:
    """Publishes the known values above (and a deck sine) at 20 Hz until stopped."""

    def __init__(self, pub: GraphPublisher) -> None:
        self.pub = pub
        self.k = 0
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _stamp(self, msg, t_s: float):
        msg.header.stamp.sec, msg.header.stamp.nanosec = split_stamp(s_to_stamp_ns(t_s))
        return msg

    def step(self) -> None:
        p, t = self.pub, 100.0 + 0.05 * self.k
        deck = p.classes[DECK_TOPIC]()
        deck.z_left_m, deck.z_right_m = 0.03 * math.sin(t), -0.02 * math.sin(t)
        p.publish(DECK_TOPIC, self._stamp(deck, t))
        if self.k % 10 == 0:
            st = p.classes[MONITOR_STATUS_TOPIC]()
            st.cable_ids = list(CABLES)
            for name, value in STATUS.items():
                setattr(st, name, value)
            p.publish(MONITOR_STATUS_TOPIC, self._stamp(st, t))
            for cable, mode in MODES.items():
                cmd = p.classes[command_topic(cable)]()
                cmd.cable_id, cmd.mode = cable, mode
                p.publish(command_topic(cable), self._stamp(cmd, t))
            arr = p.classes[DIAGNOSTICS_TOPIC]()
            arr.status = [
                DiagnosticStatus(
                    level=DiagnosticStatus.OK,
                    name="monitor: inputs",
                    message="all inputs fresh",
                    hardware_id="bridge",
                ),
                DiagnosticStatus(
                    level=DiagnosticStatus.ERROR,
                    name="tendon_b_left: servo",
                    message="ram pressure lost",
                    hardware_id="tendon_b_left",
                    values=[KeyValue(key="mode", value="FAULT")],
                ),
            ]
            p.publish(DIAGNOSTICS_TOPIC, self._stamp(arr, t))
        self.k += 1

    def _run(self) -> None:
        while not self._stop.is_set():
            self.step()
            time.sleep(0.05)

    def stop(self) -> None:
        self._stop.set()
        self.thread.join(timeout=5)


@pytest.fixture(scope="module")
def page():
    ensure_chromium()  # before the graph starts: the first run may install it
    pub = GraphPublisher(name="live_page_test_publisher")
    live = start_live("qos:=reliable")
    graph = KnownGraph(pub)
    try:
        pub.wait_matched()
        graph.thread.start()
        end = time.monotonic() + 30
        while time.monotonic() < end and live.get("/api/summary")["status"] == {}:
            time.sleep(0.2)
        yield live
    finally:
        graph.stop()
        code = live.stop()
        pub.close()
    assert code == 0, "".join(live.log)[-2000:]


def test_page_shows_what_the_topics_carried(page):
    dom = Dom(dump_dom(f"http://127.0.0.1:{page.page_port}/", budget_ms=4000))
    assert dom.text("connection") == "live", dom.text("connection")
    assert dom.value("worst-level") == "2" and dom.text("worst-level") == "ERROR"
    assert dom.text("worst-message") == "ram pressure lost"
    assert dom.text("worst-name") == "tendon_b_left: servo"
    assert float(dom.value("wind")) == 38.5 and dom.text("wind") == "38.50 m/s"
    assert float(dom.value("sigma")) == 0.0234 and dom.text("sigma") == "0.02340 m"
    assert float(dom.value("power")) == 1234.5 and dom.text("power") == "1235 W"
    assert float(dom.value("power-hp")) == 1.6555
    assert float(dom.value("field:zw_margin")) == 0.0352
    assert dom.text("field:zw_margin") == "0.03520 (rad/s)^4"
    assert float(dom.value("field:hurwitz_margin")) == 0.0456
    assert float(dom.value("field:predicted_flutter_speed_mps")) == 47.25
    assert dom.text("field:predicted_flutter_speed_mps") == "47.25 ± 1.50 m/s"
    assert "field:predicted_flutter_speed_std_mps" not in dom.by_key  # shown as the ± part
    for cable, power in zip(CABLES, STATUS["tendon_mean_power_w"], strict=True):
        assert float(dom.value(f"field:{cable}")) == power
    names = MODE_NAMES
    for cable, mode in MODES.items():
        assert dom.value(f"cable:{cable}") == names[mode]
    # both plots drawn by uPlot, with the histories the page received
    assert int(dom.by_key["plot-deck"][0]["data-points"]) > 5
    assert int(dom.by_key["plot-sigma"][0]["data-points"]) >= 1
    assert dom.tags.count("canvas") >= 2


def test_page_screenshot(page, tmp_path):
    png = screenshot(f"http://127.0.0.1:{page.page_port}/", tmp_path / "live.png", budget_ms=3000)
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
