"""The parameter schemas of the monitor node and the live view.

One table: every parameter's name, default, meaning with units and range. The monitor node
declares its ROS parameters from MONITOR; the scenario loader checks a scenario's monitor
parameters against it and fills in the bridge, its expected frequencies and the deck rate it
derives from the scenario (`derived`). The structural parameters are read only; the
thresholds can change at run time.

Plain Python: no rclpy.
"""

from __future__ import annotations

from bridge_graph.schema import NodeSchema, Param
from bridge_monitor.live_core import default_topics
from bridge_monitor.offload import IDENTIFY_LAG_S, KINDS

#: Thresholds that may change while the monitor runs (checked together by MonitorConfig).
RUNTIME = (
    "sigma_z_warn_m",
    "sigma_z_error_m",
    "hurwitz_warn",
    "flutter_warn_fraction",
    "stale_timeout_s",
    "control_lost_error_sigmas",
)

MONITOR = NodeSchema(
    "monitor",
    (
        Param(
            "bridge",
            "flexible",
            "bridge preset (sitka, flexible or YAML path)",
            read_only=True,
            derived="preset",
        ),
        Param(
            "expected_bending_hz",
            0.0,
            "expected bending frequency, Hz (0: the bridge's)",
            range=(0.0, 20.0),
            read_only=True,
            derived="bending_hz",
        ),
        Param(
            "expected_torsion_hz",
            0.0,
            "expected torsion frequency, Hz (0: the bridge's)",
            range=(0.0, 20.0),
            read_only=True,
            derived="torsion_hz",
        ),
        Param("window_s", 600.0, "sliding window, s", range=(10.0, 7200.0), read_only=True),
        Param(
            "identify_period_s",
            1.0,
            "identification period, s",
            range=(0.1, 3600.0),
            read_only=True,
        ),
        Param(
            "identify_lag_s",
            IDENTIFY_LAG_S,
            "sample time from an identification's window end to the first status that carries "
            "its result (the update runs beside the samples meanwhile), s; 0: at once",
            range=(0.0, 3600.0),
            read_only=True,
        ),
        Param(
            "identify_worker",
            "process",
            "where the identification updates run: process (a worker process: never on the "
            "thread that serves the samples), thread, or inline",
            choices=KINDS,
            read_only=True,
        ),
        Param(
            "deck_rate_hz",
            200.0,
            "deck topic sample rate, Hz",
            range=(1.0, 5000.0),
            read_only=True,
            derived="rate_hz",
        ),
        Param(
            "target_fs_hz",
            10.0,
            "decimated identification rate, Hz",
            range=(1.0, 100.0),
            read_only=True,
        ),
        Param(
            "publish_rate_hz",
            1.0,
            "status and diagnostics rate, Hz",
            range=(0.01, 100.0),
            read_only=True,
        ),
        Param("sigma_z_warn_m", 0.3, "WARN above this sigma_Z, m", range=(1e-6, 100.0)),
        Param("sigma_z_error_m", 0.6, "ERROR above this sigma_Z, m", range=(1e-6, 100.0)),
        Param("hurwitz_warn", 0.02, "WARN below this normalized Hurwitz margin", range=(0.0, 1.0)),
        Param(
            "flutter_warn_fraction",
            0.85,
            "WARN when mean wind exceeds this fraction of predicted flutter",
            range=(0.01, 1.0),
        ),
        Param("stale_timeout_s", 2.0, "input older than this is STALE, s", range=(0.01, 3600.0)),
        Param(
            "control_lost_error_sigmas",
            2.0,
            "control-lost ERROR when the window's open-loop torsional damping is this many std "
            "below zero (WARN within as many of zero), -",
            range=(0.1, 10.0),
        ),
        Param(
            "reorder_lag_s",
            0.1,
            "samples are applied in stamp order this long (stamp time) after the newest deck "
            "sample, s",
            range=(0.0, 60.0),
            read_only=True,
        ),
        Param(
            "input_qos",
            "reliable",
            "input QoS reliability",
            choices=("reliable", "best_effort"),
            read_only=True,
        ),
        Param("input_depth", 1000, "input queue depth", range=(1, 100000), read_only=True),
    ),
)


#: Every parameter of the live view (bridge_monitor live); all read only.
LIVE = NodeSchema(
    "live",
    (
        Param(
            "host",
            "127.0.0.1",
            "address the servers bind to (127.0.0.1: this machine only; 0.0.0.0: every interface)",
            read_only=True,
        ),
        Param(
            "port",
            8765,
            "Foxglove WebSocket port (0: any free port)",
            range=(0, 65535),
            read_only=True,
        ),
        Param(
            "page_port",
            8766,
            "operator page HTTP port (0: any free port, -1: no page)",
            range=(-1, 65535),
            read_only=True,
        ),
        Param(
            "topics",
            default_topics(),
            "topics relayed (the graph's topics by default)",
            read_only=True,
        ),
        Param(
            "backlog",
            1024,
            "outbox per client, messages (the oldest is dropped when it is full)",
            range=(1, 1_000_000),
            read_only=True,
        ),
        Param(
            "history_s",
            60.0,
            "length of the page's scrolling plots, s (stamp time)",
            range=(1.0, 3600.0),
            read_only=True,
        ),
        Param(
            "deck_rate_hz",
            20.0,
            "deck samples per second kept for the page, Hz",
            range=(0.1, 1000.0),
            read_only=True,
        ),
        Param(
            "qos",
            "best_effort",
            "subscription reliability: best_effort (never slows the graph's publishers) or "
            "reliable",
            choices=("best_effort", "reliable"),
            read_only=True,
        ),
        Param(
            "depth",
            1000,
            "subscription queue depth, messages (what may wait between two drains)",
            range=(1, 100_000),
            read_only=True,
        ),
        Param(
            "drain_period_s",
            0.02,
            "period of the relay's batches, s (the most a message waits)",
            range=(0.001, 1.0),
            read_only=True,
        ),
    ),
)
