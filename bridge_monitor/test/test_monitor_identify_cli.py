"""bridge-identify: per-window JSON over arrays, .npz and rosbag2 input, user errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from monitor_synthetic import modal_system, simulate

from bridge_graph.contract import (
    DECK_TOPIC,
    WIND_TOPIC,
    anchorage_topic,
    command_topic,
    s_to_stamp_ns,
    split_stamp,
)
from bridge_monitor import identify_cli
from bridge_monitor.identify_cli import Record, analyze_record, main

F_B, F_T = 3.3653 / (2 * np.pi), 5.6863 / (2 * np.pi)
EXPECTED = {"bending": F_B, "torsion": F_T}
MSG_DIR = Path(__file__).resolve().parents[2] / "bridge_msgs" / "msg"


def _record(duration_s=900.0, fs=50.0, seed=1, with_power=False):
    # modal W, B theta -> edge deflections z_l = W + B theta / 2, z_r = W - B theta / 2
    a, b, c = modal_system([F_B, F_T], [0.02, 0.01], np.eye(2))
    wy = 0.01 * simulate(a, b, c, fs, duration_s, seed=seed)
    t = (np.arange(wy.shape[0]) + 1) / fs
    zl = wy[:, 0] + 0.5 * wy[:, 1]
    zr = wy[:, 0] - 0.5 * wy[:, 1]
    wind = 30.0 + np.random.default_rng(seed).standard_normal(t.size)
    tension = vel = None
    if with_power:
        tension = 2.77e6 + 1e4 * np.column_stack([zl, zr, zl, zr])
        vel = 1e-3 * np.column_stack([zl, zr, zl, zr])
    return Record(t, zl, zr, wind, tension, vel)


def test_analyze_record_windows_and_keys():
    rec = _record(with_power=True)
    out = analyze_record(rec, EXPECTED, window_s=600.0, step_s=150.0)
    w = out["windows"]
    assert [x["t_end_s"] for x in w] == pytest.approx([600.0, 750.0, 900.0])
    for x in w:
        for key in (
            "t_end_s",
            "mean_wind_mps",
            "sigma_z_m",
            "modes",
            "zw_margin",
            "hurwitz_margin",
            "predicted_flutter_speed_mps",
        ):
            assert key in x
        assert [m["kind"] for m in x["modes"]] == ["bending", "torsion"]
        for m in x["modes"]:
            assert set(m) >= {
                "frequency_hz",
                "damping_ratio",
                "frequency_std_hz",
                "damping_ratio_std",
            }
        assert x["predicted_flutter_speed_mps"] is None  # constant wind: no trend
        assert x["total_mean_power_w"] == pytest.approx(
            float(
                np.mean(
                    np.sum(-rec.tension_n * rec.ram_velocity_mps, axis=1)[
                        (rec.t_s > x["t_end_s"] - 600.0) & (rec.t_s <= x["t_end_s"])
                    ]
                )
            ),
            rel=1e-9,
        )
    last = w[-1]
    sel = rec.t_s > 300.0
    assert last["mean_wind_mps"] == pytest.approx(rec.wind_mps[sel].mean(), rel=1e-12)
    assert last["sigma_z_m"] == pytest.approx(
        max(rec.z_left_m[sel].std(), rec.z_right_m[sel].std()), rel=1e-12
    )
    f = {m["kind"]: m["frequency_hz"] for m in last["modes"]}
    assert f["bending"] == pytest.approx(F_B, rel=0.02)
    assert f["torsion"] == pytest.approx(F_T, rel=0.02)


def test_cli_json_from_npz(tmp_path, capsys):
    rec = _record()
    path = tmp_path / "storm.npz"
    np.savez(
        path, t_s=rec.t_s, z_left_m=rec.z_left_m, z_right_m=rec.z_right_m, wind_mps=rec.wind_mps
    )
    assert main([str(path), "--json", "--window", "600", "--step", "300"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["windows"]) == 2
    assert data["windows"][0]["predicted_flutter_speed_mps"] is None
    # table output
    assert main([str(path), "--window", "600", "--step", "300"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert len(table) == 3 and "none" in table[1]


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["missing.npz"], "no such file"),
        (["{npz}", "--window", "-5"], "positive"),
        (["{npz}", "--window", "5000"], "shorter than the window"),
        (["{npz}", "--bridge", "nonexistent_bridge"], "--bridge"),
        (["{bad}"], "cannot read"),
    ],
)
def test_cli_user_errors_exit_2_with_one_line(tmp_path, capsys, args, fragment):
    rec = _record(duration_s=700.0)
    npz = tmp_path / "r.npz"
    np.savez(
        npz, t_s=rec.t_s, z_left_m=rec.z_left_m, z_right_m=rec.z_right_m, wind_mps=rec.wind_mps
    )
    bad = tmp_path / "bad.npz"
    bad.write_text("not a zip")
    argv = [a.format(npz=npz, bad=bad) for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0] and "Traceback" not in err[0]


def _typestore():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for f in sorted(MSG_DIR.glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"bridge_msgs/msg/{f.stem}"))
    ts.register(types)
    return ts


def test_reads_a_rosbag2_bag(tmp_path):
    assert (MSG_DIR / "DeckState.msg").exists(), f"no bridge_msgs definitions in {MSG_DIR}"
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = _typestore()
    rec = _record(duration_s=620.0, fs=20.0, with_power=True)
    deck_t = "bridge_msgs/msg/DeckState"
    wind_t = "bridge_msgs/msg/WindState"
    anc_t = "bridge_msgs/msg/AnchorageState"
    cmd_t = "bridge_msgs/msg/TendonCommand"
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    bag = tmp_path / "bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cd = w.add_connection(DECK_TOPIC, deck_t, typestore=ts)
        cw = w.add_connection(WIND_TOPIC, wind_t, typestore=ts)
        ca = {
            c: w.add_connection(anchorage_topic(c), anc_t, typestore=ts)
            for c in identify_cli.CABLES
        }
        cc = {
            c: w.add_connection(command_topic(c), cmd_t, typestore=ts) for c in identify_cli.CABLES
        }
        for k, t in enumerate(rec.t_s):
            ns = s_to_stamp_ns(t)
            sec, nsec = split_stamp(ns)
            hdr = Header(stamp=Time(sec=sec, nanosec=nsec), frame_id="")
            m = ts.types[deck_t](
                header=hdr,
                station_x_m=68.58,
                z_left_m=rec.z_left_m[k],
                z_right_m=rec.z_right_m[k],
                z_left_velocity_mps=0.0,
                z_right_velocity_mps=0.0,
            )
            w.write(cd, ns, ts.serialize_cdr(m, deck_t))
            m = ts.types[wind_t](
                header=hdr,
                height_m=16.0,
                mean_speed_mps=30.0,
                u_fluctuation_mps=rec.wind_mps[k] - 30.0,
                w_fluctuation_mps=0.0,
            )
            w.write(cw, ns, ts.serialize_cdr(m, wind_t))
            for j, c in enumerate(identify_cli.CABLES):
                m = ts.types[anc_t](
                    header=hdr,
                    cable_id=c,
                    displacement_m=0.0,
                    velocity_mps=0.0,
                    acceleration_mps2=0.0,
                    stay_tension_n=rec.tension_n[k, j],
                    slack=False,
                )
                w.write(ca[c], ns, ts.serialize_cdr(m, anc_t))
                m = ts.types[cmd_t](
                    header=hdr,
                    cable_id=c,
                    ram_displacement_m=0.0,
                    ram_velocity_mps=rec.ram_velocity_mps[k, j],
                    mode=1,
                    dither_m=0.0,
                )
                w.write(cc[c], ns, ts.serialize_cdr(m, cmd_t))
    got = identify_cli.read_input(str(bag))
    np.testing.assert_allclose(got.t_s, rec.t_s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.z_left_m, rec.z_left_m, rtol=0, atol=0)
    np.testing.assert_allclose(got.wind_mps, rec.wind_mps, rtol=1e-12)
    np.testing.assert_allclose(got.tension_n, rec.tension_n, rtol=0, atol=0)
    np.testing.assert_allclose(got.ram_velocity_mps, rec.ram_velocity_mps, rtol=0, atol=0)
    a = analyze_record(got, EXPECTED, 600.0, 60.0)
    b = analyze_record(rec, EXPECTED, 600.0, 60.0)
    assert a["windows"][-1]["modes"] == b["windows"][-1]["modes"]
