"""Unit tests of the live view's logic (bridge_monitor.live_core, live_layout): no rclpy."""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field

import pytest
from rosbags.interfaces import Nodetype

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
from bridge_monitor import bag_types, bag_writer, live_core, live_layout
from bridge_monitor.live_core import LiveSummary, RelayStats, channel_table, status_fields


def msg(msgtype: str, **values):
    return bag_types.build_message(msgtype, values)


def deck(t_s: float, z: float):
    return msg(
        "bridge_msgs/msg/DeckState",
        header=bag_types.header(t_s, "deck_midspan"),
        z_left_m=z,
        z_right_m=-z,
    )


def status(t_s: float, **values):
    base = {
        "header": bag_types.header(t_s, "bridge"),
        "sigma_z_left_m": 0.01,
        "sigma_z_right_m": 0.02,
        "mean_wind_mps": 40.0,
        "cable_ids": list(contract.CABLES),
        "tendon_mean_power_w": [1.0, 2.0, 3.0, 4.0],
        "total_mean_power_w": 10.0,
        "total_mean_power_hp": contract.watts_to_hp(10.0),
        "zw_margin": 5.0,
        "hurwitz_margin": math.nan,
        "predicted_flutter_speed_mps": 47.5,
        "predicted_flutter_speed_std_mps": 1.25,
        "prediction_valid": True,
        "level": 1,
        "message": "sigma_Z high",
    }
    return msg("bridge_msgs/msg/MonitorStatus", **{**base, **values})


def test_default_topics_are_the_graphs_without_clock():
    topics = live_core.default_topics()
    assert CLOCK_TOPIC not in topics and len(topics) == len(set(topics)) == 12
    for cable in contract.CABLES:
        assert anchorage_topic(cable) in topics
        assert command_topic(cable) in topics
    assert {
        DECK_TOPIC,
        WIND_TOPIC,
        MONITOR_STATUS_TOPIC,
        DIAGNOSTICS_TOPIC,
    } <= set(topics)


def test_channel_table_schemas_are_the_message_definitions():
    table = {c.topic: c for c in channel_table()}
    st = table[MONITOR_STATUS_TOPIC]
    assert st.msgtype == "bridge_msgs/msg/MonitorStatus"
    assert (st.message_encoding, st.schema_encoding) == ("cdr", "ros2msg")
    fields = [name for name, _ in bag_types.typestore().fielddefs[st.msgtype][1]]
    for name in fields:
        assert re.search(rf"^\S+ {name}$", st.schema, re.M), name
    assert "MSG: builtin_interfaces/Time" in st.schema
    assert table[DIAGNOSTICS_TOPIC].msgtype == "diagnostic_msgs/msg/DiagnosticArray"
    custom = channel_table(["/x/wind"], types={"/x/wind": "bridge_msgs/msg/WindState"})
    assert custom[0].msgtype == "bridge_msgs/msg/WindState"
    with pytest.raises(ValueError, match="/not/a/graph/topic"):
        channel_table(["/not/a/graph/topic"])


@dataclass
class FutureStatus:
    """A MonitorStatus with more margins than today's, and without hurwitz_margin."""

    zw_margin: float = 1.5
    control_on_zw_margin: float = 2.5
    control_lost_hurwitz_margin: float = math.nan
    control_lost_predicted_flutter_speed_mps: float = 44.0
    control_on_predicted_flutter_speed_std_mps: float = 2.0
    sigma_z_left_m: float = 0.1
    level: int = 0
    extra: list = field(default_factory=list)


def test_status_fields_are_read_by_name_and_tolerate_absent_ones():
    got = status_fields(FutureStatus())
    assert got == {
        "zw_margin": 1.5,
        "control_on_zw_margin": 2.5,
        "control_lost_hurwitz_margin": None,
        "control_lost_predicted_flutter_speed_mps": 44.0,
        "control_on_predicted_flutter_speed_std_mps": 2.0,
    }
    today = status_fields(status(1.0))
    assert {
        k: today[k]
        for k in (
            "zw_margin",
            "hurwitz_margin",
            "predicted_flutter_speed_mps",
            "predicted_flutter_speed_std_mps",
        )
    } == {
        "zw_margin": 5.0,
        "hurwitz_margin": None,
        "predicted_flutter_speed_mps": 47.5,
        "predicted_flutter_speed_std_mps": 1.25,
    }
    # every margin and flutter speed the message has is shown, the control-lost / control-on
    # ones included
    assert {
        "control_lost_zw_margin",
        "control_lost_hurwitz_margin",
        "control_on_zw_margin",
        "control_on_hurwitz_margin",
        "control_lost_flutter_speed_mps",
        "control_on_flutter_speed_mps",
    } <= set(today)


def test_summary_of_a_status_and_its_json():
    s = LiveSummary()
    s.update("bridge_msgs/msg/MonitorStatus", status(12.0), received_s=100.0)
    doc = s.snapshot(now_s=100.5)
    json.dumps(doc, allow_nan=False)
    assert doc["status"]["sigma_z_m"] == 0.02
    assert doc["status"]["total_mean_power_w"] == 10.0
    assert doc["status"]["tendon_mean_power_w"] == {
        "a_left": 1.0,
        "a_right": 2.0,
        "b_left": 3.0,
        "b_right": 4.0,
    }
    assert doc["mean_wind_mps"] == 40.0
    assert doc["status_fields"]["predicted_flutter_speed_mps"] == 47.5
    assert doc["worst"] == {
        "level": 1,
        "level_name": "WARN",
        "name": "monitor status",
        "hardware_id": "bridge",
        "message": "sigma_Z high",
    }
    assert doc["sigma_z"] == {"t_s": [12.0], "sigma_z_m": [0.02]}


def test_worst_diagnostic_orders_error_over_stale_and_expires():
    s = LiveSummary(diag_expire_s=5.0)

    def diag(*entries):
        return msg(
            "diagnostic_msgs/msg/DiagnosticArray",
            status=[
                msg(
                    "diagnostic_msgs/msg/DiagnosticStatus",
                    level=lvl,
                    name=n,
                    message=m,
                    hardware_id="hw",
                )
                for lvl, n, m in entries
            ],
        )

    s.update(
        "diagnostic_msgs/msg/DiagnosticArray",
        diag((0, "a", "fine"), (3, "b", "no data"), (1, "c", "warm")),
        received_s=10.0,
    )
    assert s.worst(11.0)["level_name"] == "STALE" and s.worst(11.0)["message"] == "no data"
    s.update("diagnostic_msgs/msg/DiagnosticArray", diag((2, "d", "ram fault")), 12.0)
    assert s.worst(13.0) == {
        "level": 2,
        "level_name": "ERROR",
        "name": "d",
        "hardware_id": "hw",
        "message": "ram fault",
    }
    assert s.worst(16.0)["name"] == "d"  # a, b, c expired at 15 s
    s.update("diagnostic_msgs/msg/DiagnosticArray", diag((2, "d", "ram fault")), 12.0)
    assert s.worst(30.0)["level"] is None


def test_deck_history_is_decimated_trimmed_and_restarts():
    s = LiveSummary(history_s=10.0, deck_rate_hz=20.0)
    for k in range(200 * 30):  # 30 s at 200 Hz
        s.update("bridge_msgs/msg/DeckState", deck(k / 200.0, 0.001 * k), 0.0)
    d = s.snapshot(0.0)["deck"]
    assert 190 <= len(d["t_s"]) <= 201  # 10 s at 20 Hz
    assert d["t_s"][-1] - d["t_s"][0] <= 10.0 and d["t_s"] == sorted(d["t_s"])
    assert d["z_right_m"][-1] == -d["z_left_m"][-1]
    s.update("bridge_msgs/msg/DeckState", deck(1.0, 0.5), 0.0)  # a new run
    assert s.snapshot(0.0)["deck"]["t_s"] == [1.0]


def test_tendon_modes_by_name():
    s = LiveSummary()
    for cable, mode in zip(contract.CABLES, (1, 2, 3, 0), strict=True):
        s.update(
            "bridge_msgs/msg/TendonCommand",
            msg("bridge_msgs/msg/TendonCommand", cable_id=cable, mode=mode),
            0.0,
        )
    assert s.snapshot(0.0)["tendon_modes"] == {
        "a_left": "ACTIVE",
        "a_right": "HOLD",
        "b_left": "FAULT",
        "b_right": "INACTIVE",
    }


def test_relay_stats_count_what_each_client_is_offered():
    st = RelayStats()
    st.subscribe(1, 10)
    st.subscribe(2, 10)
    st.subscribe(2, 11)
    for _ in range(3):
        st.logged(10)
    st.logged(11)
    st.unsubscribe(1, 10)
    st.logged(10)
    d = st.as_dict()
    assert d["relayed"] == 5 and d["relayed_by_channel"] == {10: 4, 11: 1}
    assert d["offered_by_client"] == {1: 3, 2: 5}
    assert d["subscribed_clients"] == [2]


def _field_exists(msgtype: str, path: str) -> bool:
    """Whether a message path like 'a.b[2].c' names fields of msgtype (typestore)."""
    store = bag_types.typestore()
    for part in path.split("."):
        name = part.split("[", 1)[0]
        fields = dict(store.fielddefs[msgtype][1])
        if name not in fields:
            return False
        nodetype, arg = fields[name]
        while nodetype in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            nodetype, arg = arg[0]
        if nodetype == Nodetype.NAME:
            msgtype = arg
    return True


def test_layout_file_is_the_built_layout_and_names_real_topics_and_fields():
    committed = json.loads(live_layout.LAYOUT_FILE.read_text())
    assert committed == live_layout.layout()
    types = {c.topic: c.msgtype for c in channel_table()}
    paths = live_layout.message_paths(committed)
    assert len(paths) >= 15
    for p in paths:
        topic, _, fieldpath = p.partition(".")
        assert topic in types, p
        assert not fieldpath or _field_exists(types[topic], fieldpath), p
    panels = committed["configById"]
    assert {k.split("!")[0] for k in panels} == {
        "Plot",
        "StateTransitions",
        "DiagnosticSummary",
        "DiagnosticStatusPanel",
    }
    text = json.dumps(committed)
    for needed in (
        "deck/midspan.z_left_m",
        "sigma_z_left_m",
        "tendon_mean_power_w[3]",
        "total_mean_power_w",
        "zw_margin",
        "hurwitz_margin",
        "predicted_flutter_speed_mps",
        "command.mode",
    ):
        assert needed in text, needed

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(committed["layout"])) == sorted(panels)


def test_bags_carry_the_live_channels_topics_and_schemas(tmp_path):
    """The layout works on a bag because the bag's channels are the relay's: same topics,
    schema names, schema texts (ros2msg) and encoding (cdr)."""
    from mcap.reader import make_reader

    with bag_writer.BagWriter(tmp_path / "bag") as w:
        for spec in channel_table():
            bag_writer.write_graph_message(w, spec.topic, 1.0, {})
    (mcap_file,) = (tmp_path / "bag").glob("*.mcap")
    with open(mcap_file, "rb") as fh:
        summary = make_reader(fh).get_summary()
    bag = {
        c.topic: (summary.schemas[c.schema_id], c.message_encoding)
        for c in summary.channels.values()
    }
    for spec in channel_table():
        schema, encoding = bag[spec.topic]
        assert (schema.name, schema.encoding, encoding) == (spec.msgtype, "ros2msg", "cdr")
        assert schema.data.decode() == spec.schema
