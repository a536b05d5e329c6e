"""The Foxglove layout of the live view: built here, committed as JSON.

    python -m bridge_monitor.live_layout [OUT.json]   # default: bridge_monitor/layouts/

The layout (Foxglove's layout file format: configById + a mosaic tree) has: deck motion at
midspan (both edges, m), sigma_Z (both edges, m), control power per tendon and total (W), the
flutter margins (Zimmerman-Weissenburger, (rad/s)^4; normalized Hurwitz), the predicted flutter
speed beside the mean wind (m/s), the tendon modes (state transitions) and the diagnostics
(summary and detail). Every message path names a topic of the graph and a field of its message
type (the tests check both), so the same file works live (ws://HOST:8765) and on the project's
MCAP bags, whose topics and schemas are the same.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from bridge_graph.contract import CABLES
from bridge_monitor.live_core import graph_topic

LAYOUT_FILE = Path(__file__).resolve().parents[1] / "layouts" / "bridge_live.json"
DECK = graph_topic("bridge_msgs/msg/DeckState")
STATUS = graph_topic("bridge_msgs/msg/MonitorStatus")
DIAGNOSTICS = graph_topic("diagnostic_msgs/msg/DiagnosticArray")
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd")


def _series(path: str, label: str, k: int) -> dict[str, Any]:
    return {
        "value": path,
        "enabled": True,
        "timestampMethod": "receiveTime",
        "label": label,
        "color": COLORS[k % len(COLORS)],
    }


def _plot(title: str, series: list[tuple[str, str]], y_label: str) -> dict[str, Any]:
    return {
        "paths": [_series(p, lbl, k) for k, (p, lbl) in enumerate(series)],
        "showLegend": True,
        "legendDisplay": "floating",
        "showPlotValuesInLegend": True,
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "isSynced": True,
        "xAxisVal": "timestamp",
        "yAxisLabel": y_label,
        "foxglovePanelTitle": title,
    }


def layout() -> dict[str, Any]:
    """The layout as a dict (what LAYOUT_FILE holds)."""
    modes = {
        "paths": [
            {
                "value": f"{graph_topic('bridge_msgs/msg/TendonCommand', c)}.mode",
                "timestampMethod": "receiveTime",
                "label": c,
            }
            for c in CABLES
        ],
        "isSynced": True,
        "foxglovePanelTitle": "tendon modes (0 inactive, 1 active, 2 hold, 3 fault)",
    }
    panels = {
        "Plot!deck": _plot(
            "deck motion at midspan, m",
            [(f"{DECK}.z_left_m", "z_left"), (f"{DECK}.z_right_m", "z_right")],
            "m",
        ),
        "Plot!sigma": _plot(
            "sigma_Z over the monitor's window, m",
            [
                (f"{STATUS}.sigma_z_left_m", "sigma_z_left"),
                (f"{STATUS}.sigma_z_right_m", "sigma_z_right"),
            ],
            "m",
        ),
        "Plot!power": _plot(
            "control power, window mean, W",
            [
                *((f"{STATUS}.tendon_mean_power_w[{k}]", c) for k, c in enumerate(CABLES)),
                (f"{STATUS}.total_mean_power_w", "total"),
            ],
            "W",
        ),
        "Plot!margins": _plot(
            "flutter margins (positive = stable)",
            [
                (f"{STATUS}.zw_margin", "zw_margin, (rad/s)^4"),
                (f"{STATUS}.hurwitz_margin", "hurwitz_margin"),
                (f"{STATUS}.control_lost_hurwitz_margin", "Hurwitz, control lost"),
                (f"{STATUS}.control_on_hurwitz_margin", "Hurwitz, control on"),
            ],
            "",
        ),
        "Plot!flutter": _plot(
            "predicted flutter speed and mean wind, m/s",
            [
                (f"{STATUS}.predicted_flutter_speed_mps", "predicted flutter speed"),
                (f"{STATUS}.control_lost_flutter_speed_mps", "flutter speed, control lost"),
                (f"{STATUS}.control_on_flutter_speed_mps", "flutter speed, control on"),
                (f"{STATUS}.mean_wind_mps", "mean wind"),
            ],
            "m/s",
        ),
        "StateTransitions!modes": modes,
        "DiagnosticSummary!diag": {
            "minLevel": 0,
            "pinnedIds": [],
            "hardwareIdFilter": "",
            "topicToRender": DIAGNOSTICS,
            "sortByLevel": True,
        },
        "DiagnosticStatusPanel!diag": {
            "topicToRender": DIAGNOSTICS,
            "collapsedSections": [],
            "selectedHardwareId": "bridge",
            "selectedName": "monitor: flutter margin",
        },
    }
    mosaic = {
        "direction": "row",
        "splitPercentage": 62,
        "first": {
            "direction": "column",
            "splitPercentage": 50,
            "first": {"direction": "row", "first": "Plot!deck", "second": "Plot!sigma"},
            "second": {
                "direction": "row",
                "splitPercentage": 34,
                "first": "Plot!power",
                "second": {"direction": "row", "first": "Plot!margins", "second": "Plot!flutter"},
            },
        },
        "second": {
            "direction": "column",
            "splitPercentage": 30,
            "first": "StateTransitions!modes",
            "second": {
                "direction": "column",
                "first": "DiagnosticSummary!diag",
                "second": "DiagnosticStatusPanel!diag",
            },
        },
    }
    return {
        "configById": panels,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": mosaic,
    }


def message_paths(doc: dict[str, Any]) -> list[str]:
    """Every message path (``/topic.field...``) and rendered topic of a layout."""
    out = []
    for config in doc["configById"].values():
        out += [p["value"] for p in config.get("paths", [])]
        if "topicToRender" in config:
            out.append(config["topicToRender"])
    return out


def main(argv: list[str] | None = None) -> int:
    """Write the layout JSON (default LAYOUT_FILE)."""
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else LAYOUT_FILE
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(layout(), indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
