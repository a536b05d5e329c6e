"""bridge-report: plots and summary of a bag, checked against the run and the bag's own data.

The bags come from the in-process simulator (bridge_bringup.sim_bag, what `bridge-sim --bag`
writes). Reference numbers are computed here from the bag read with rosbags' AnyReader (not
with the report's reader) or taken from the simulator's own result.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from bridge_bringup.sim_bag import run_to_bag
from bridge_graph.contract import (
    ANCHORAGE_PATTERN,
    CABLES,
    DECK_TOPIC,
    ERROR,
    MONITOR_STATUS_TOPIC,
    NS_PER_S,
    WARN,
    WATTS_PER_HP,
    WIND_TOPIC,
    cable_of,
    time_s,
)
from bridge_monitor import report_cli, report_data, report_plots
from bridge_plant.bridge import load_bridge

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def bridge():
    return load_bridge("flexible")


@pytest.fixture(scope="module")
def run(tmp_path_factory, bridge):
    """`bridge-sim --bag` equivalent: 20 s at 100 Hz, acceleration feedback, monitor status."""
    path = tmp_path_factory.mktemp("report") / "bag"
    res, rep = run_to_bag(
        bridge,
        40.0,
        20.0,
        path,
        sensor="acceleration",
        eps=0.1,
        tau=10.0,
        seed=2,
        rate_hz=100.0,
        monitor_period_s=1.0,
    )
    return path, res, rep


def _bag_arrays(path):
    """Deck, wind, tension, ram velocity and status arrays read with rosbags (reference)."""
    out = {
        "deck": [],
        "wind": [],
        "status": [],
        "tension": {c: [] for c in CABLES},
        "vel": {c: [] for c in CABLES},
        "counts": {},
    }
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn in reader.connections:
            out["counts"][conn.topic] = conn.msgcount
        for conn, _, raw in reader.messages():
            m = reader.deserialize(raw, conn.msgtype)
            if conn.topic == DECK_TOPIC:
                out["deck"].append((time_s(m.header.stamp), m.z_left_m, m.z_right_m))
            elif conn.topic == WIND_TOPIC:
                out["wind"].append((m.mean_speed_mps, m.u_fluctuation_mps))
            elif conn.topic == MONITOR_STATUS_TOPIC:
                out["status"].append(m)
            elif cable_of(conn.topic, ANCHORAGE_PATTERN):
                out["tension"][m.cable_id].append(m.stay_tension_n)
            elif conn.topic.endswith("/command"):
                out["vel"][m.cable_id].append(m.ram_velocity_mps)
    out["deck"] = np.array(out["deck"])
    out["wind"] = np.array(out["wind"])
    return out


@pytest.fixture(scope="module")
def made(run, tmp_path_factory):
    out = tmp_path_factory.mktemp("out") / "report"
    summary, folder, files = report_cli.make_report(run[0], str(out))
    return summary, folder, files


def test_every_file_and_key(made):
    summary, folder, files = made
    for name in report_plots.PNG_FILES:
        data = (folder / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000, name
    on_disk = json.loads((folder / "summary.json").read_text())
    assert on_disk == summary
    for key in (
        "duration_s",
        "samples_per_topic",
        "wind",
        "sigma_z",
        "power",
        "slack",
        "tendon_modes",
        "final_status",
        "divergence",
    ):
        assert summary[key] is not None, key
    md = (folder / "summary.md").read_text()
    assert "max sigma_Z" in md and "hp" in md and DECK_TOPIC in md
    # an in-process simulator bag has no command ages: one line says so (and the figure)
    assert summary["command_age"] == {"available": False, "reason": report_data.NO_LATENCY}
    assert f"- {report_data.NO_LATENCY}" in md.splitlines()


def test_numbers_against_the_run(made, run):
    summary, _, _ = made
    path, res, rep = run
    ref = _bag_arrays(path)
    assert summary["samples_per_topic"] == ref["counts"] == rep.counts
    assert summary["duration_s"] == pytest.approx(res.simulated_s, abs=1e-9)
    assert summary["deck_rate_hz"] == pytest.approx(100.0)
    total = ref["wind"][:, 0] + ref["wind"][:, 1]
    assert summary["wind"]["mean_min_mps"] == summary["wind"]["mean_max_mps"] == 40.0
    assert summary["wind"]["total_max_mps"] == total.max()
    assert summary["wind"]["total_min_mps"] == total.min()
    # max sigma_Z: the monitor's window (600 s) holds every sample up to each status stamp
    t, z = ref["deck"][:, 0], ref["deck"][:, 1:]
    sig = [z[t <= time_s(st.header.stamp)].std(axis=0) for st in ref["status"]]
    assert summary["sigma_z"]["source"] == MONITOR_STATUS_TOPIC
    assert math.isclose(summary["sigma_z"]["max_m"], float(np.max(sig)), rel_tol=1e-9)
    # whole-record deck std; the simulator's sigma leaves out sample 0 (its window is
    # samples 1..n): the bag's data agree with it
    assert math.isclose(summary["deck"]["std_left_m"], z[:, 0].std(), rel_tol=1e-12)
    assert math.isclose(summary["deck"]["std_right_m"], z[:, 1].std(), rel_tol=1e-12)
    assert math.isclose(z[1:, 0].std(), res.sigma_z_left_m, rel_tol=1e-9)
    assert math.isclose(z[1:, 1].std(), res.sigma_z_right_m, rel_tol=1e-9)
    # power: -T dS/dt of every sample, per tendon and total
    p = np.column_stack([-np.array(ref["tension"][c]) * np.array(ref["vel"][c]) for c in CABLES])
    pw = summary["power"]
    assert pw["samples"] == p.shape[0] == rep.samples
    for i, c in enumerate(CABLES):
        assert math.isclose(pw["mean_w"][c], p[:, i].mean(), rel_tol=1e-9)
        assert math.isclose(pw["peak_w"][c], np.abs(p[:, i]).max(), rel_tol=1e-12)
    assert math.isclose(pw["total_mean_w"], p.sum(axis=1).mean(), rel_tol=1e-9)
    assert math.isclose(pw["total_peak_w"], np.abs(p.sum(axis=1)).max(), rel_tol=1e-12)
    assert math.isclose(pw["total_mean_hp"], pw["total_mean_w"] / WATTS_PER_HP)
    assert pw["total_peak_w"] > 0
    # slack, modes, final status, divergence
    assert summary["slack"]["total"] == res.slack_events
    for c in CABLES:
        assert summary["tendon_modes"][c]["final"] == "ACTIVE"
        assert summary["tendon_modes"][c]["samples"] == {"ACTIVE": rep.samples}
    last = ref["status"][-1]
    fs = summary["final_status"]
    assert fs["t_s"] == pytest.approx(20.0)
    assert fs["prediction_valid"] == bool(last.prediction_valid)
    assert fs["message"] == last.message
    assert summary["divergence"]["diverged"] is False
    assert summary["divergence"]["topics_ended_early"] == []


def test_computed_sigma_and_power_without_status(tmp_path, bridge):
    bag = tmp_path / "nostatus"
    run_to_bag(
        bridge, 35.0, 6.0, bag, sensor="velocity", seed=3, rate_hz=50.0, monitor_period_s=0.0
    )
    summary, folder, _ = report_cli.make_report(bag, str(tmp_path / "r"), window_s=2.0)
    ref = _bag_arrays(bag)
    t, z = ref["deck"][:, 0], ref["deck"][:, 1:]
    last = z[t > t[-1] - 2.0].std(axis=0)
    sz = summary["sigma_z"]
    assert sz["source"].startswith("computed") and sz["window_s"] == 2.0
    assert math.isclose(sz["final_left_m"], last[0], rel_tol=1e-9)
    assert math.isclose(sz["final_right_m"], last[1], rel_tol=1e-9)
    assert sz["max_m"] >= max(last)
    assert summary["power"]["window_source"].startswith("computed")
    assert summary["final_status"] is None
    assert "no data" in (folder / "summary.md").read_text()
    assert (folder / "flutter.png").read_bytes().startswith(PNG_MAGIC)


def test_divergence_is_reported(tmp_path, bridge):
    bag = tmp_path / "flutter"
    res, _ = run_to_bag(bridge, 120.0, 60.0, bag, seed=1, rate_hz=50.0, monitor_period_s=0.0)
    assert res.diverged
    summary, folder, _ = report_cli.make_report(bag, str(tmp_path / "r"))
    dv = summary["divergence"]
    assert dv["diverged"] is True
    assert "diverged" in dv["plant_errors"][0]["message"]
    assert summary["duration_s"] == pytest.approx(res.simulated_s)
    assert "DIVERGED" in (folder / "summary.md").read_text()


def test_a_ram_guard_error_is_a_plant_error_not_a_divergence(run):
    """The plant's other ERRORs (a ram guard's safe state) are reported as plant errors with
    their time; only the divergence status makes the run DIVERGED."""
    data = report_data.read_bag(run[0])
    guard = "ram a_left hold: 2 publishers on a_left's command topic: /rogue, /tendon_a_left"
    data.diagnostics.append((5 * NS_PER_S, ERROR, "bridge_plant: plant", guard))
    summary, _ = report_data.build_summary(data, 2.0)
    dv = summary["divergence"]
    assert dv["diverged"] is False and dv["plant_errors"][0]["message"] == guard
    md = report_cli.summary_markdown(summary)
    assert "DIVERGED" not in md and "no divergence, no early end" not in md
    assert f"- plant errors: {guard} (t = 5.000 s)" in md


def test_run_events_list_every_problem_with_its_times_and_the_losses(run):
    """Every status that was ever WARN or ERROR, with its first and last time, the lost
    tendons, nonzero lost-in-transport counters and what the recorder missed."""
    data = report_data.read_bag(run[0])
    clean = report_cli.summary_markdown(report_data.build_summary(data, 2.0)[0])
    assert "- none: no warning, no error, nothing lost" in clean
    data.diagnostics += [
        (2 * NS_PER_S, WARN, "tendon_a_left: tendon a_left", "3 input samples lost"),
        (4 * NS_PER_S, ERROR, "tendon_a_left: tendon a_left", "FAULT: no valid sample"),
    ]
    data.diagnostic_values["bridge_plant: plant"] = {
        "tendons_lost": "a_left at t=3.500 s",
        "commands_lost_a_left": "7",
        "commands_lost_a_right": "0",
    }
    data.custom_data["recorder_lost_messages"] = json.dumps({"/bridge/wind": 2, "/clock": 0})
    md = report_cli.summary_markdown(report_data.build_summary(data, 2.0)[0])
    assert "- tendons lost (sim time): a_left at t=3.500 s" in md
    assert (
        "- ERROR tendon_a_left: tendon a_left: from t = 2.000 s to 4.000 s; "
        "last: FAULT: no valid sample" in md
    )
    assert "- lost in transport (final counters): bridge_plant: plant: commands_lost_a_left 7" in md
    assert "commands_lost_a_right" not in md
    assert "- the recorder missed: 2 on /bridge/wind" in md and "on /clock" not in md
    assert "- none:" not in md


def test_cli_json_and_output_folders(run, tmp_path, capsys):
    bag = run[0]
    out = tmp_path / "o"
    assert report_cli.main([str(bag), "-o", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["samples_per_topic"][DECK_TOPIC] == 2001
    # an existing, non-empty output folder is never overwritten silently
    assert report_cli.main([str(bag), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--force" in err
    assert report_cli.main([str(bag), "-o", str(out), "--force"]) == 0
    capsys.readouterr()


def test_default_folder_is_fresh(tmp_path, bridge):
    bag = tmp_path / "small"
    run_to_bag(bridge, 30.0, 1.0, bag, rate_hz=20.0, monitor_period_s=0.0)
    _, first, _ = report_cli.make_report(bag)
    _, second, _ = report_cli.make_report(bag)
    assert first == tmp_path / "small_report"
    assert second == tmp_path / "small_report_2"
    assert (first / "summary.json").is_file() and (second / "summary.json").is_file()


@pytest.mark.parametrize("damage", ["missing", "not_a_bag", "corrupt_metadata", "truncated_mcap"])
def test_bad_bag_is_one_line_exit_2(tmp_path, bridge, capsys, damage):
    bag = tmp_path / "b"
    if damage == "missing":
        pass
    elif damage == "not_a_bag":
        bag.mkdir()
        (bag / "notes.txt").write_text("hello")
    else:
        run_to_bag(bridge, 30.0, 1.0, bag, rate_hz=20.0, monitor_period_s=0.0)
        if damage == "corrupt_metadata":
            (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
        else:
            mcap = next(bag.glob("*.mcap"))
            mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    code = report_cli.main([str(bag), "-o", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("bridge-report: error:")
    assert not (tmp_path / "r").exists()  # nothing written for a bad bag


def test_bad_window_is_exit_2(run, tmp_path, capsys):
    assert report_cli.main([str(run[0]), "-o", str(tmp_path / "r"), "--window", "0"]) == 2
    assert "--window" in capsys.readouterr().err


def test_final_margins_and_prediction_from_status(tmp_path, bridge):
    """Margins and prediction come from the bag's MonitorStatus, as written."""
    from bridge_bringup.sim_bag import SimBagWriter
    from bridge_graph.contract import sample_stamp_ns
    from bridge_plant.timedomain import Plant

    plant = Plant(bridge, rate_hz=20.0, seed=1, wind=30.0)
    bag = tmp_path / "status"
    written = []
    with SimBagWriter(bag, bridge) as w:
        for k in range(61):
            stamp = sample_stamp_ns(k, 20.0)
            w.write_sample(plant.outputs(), stamp)
            w.write_commands(stamp, [(0.0, 0.0, 1 if k >= 30 else 0, 0.0)] * 4)
            if k and k % 20 == 0:
                st = {
                    "window_s": 3.0,
                    "sigma_z_left_m": 0.01 * k,
                    "sigma_z_right_m": 0.02,
                    "cable_ids": list(CABLES),
                    "tendon_mean_power_w": [1.0, 2.0, 3.0, 4.0],
                    "total_mean_power_w": 10.0,
                    "zw_margin": 5.0 - k / 10,
                    "hurwitz_margin": 0.1 * k,
                    "hurwitz_margin_std": 0.25,
                    "control_on_hurwitz_margin": 0.062,
                    "control_on_hurwitz_margin_std": 0.0041,
                    "prediction_valid": k >= 40,
                    "predicted_flutter_speed_mps": 48.0 + k / 20 if k >= 40 else math.nan,
                    "predicted_flutter_speed_std_mps": 1.5 if k >= 40 else math.nan,
                    "mean_wind_mps": 30.0,
                    "level": 1,
                    "message": "flutter margin: close",
                }
                w.write_status(stamp, st)
                written.append(st)
            plant.step()
    summary, folder, _ = report_cli.make_report(bag, str(tmp_path / "r"))
    fs, last = summary["final_status"], written[-1]
    assert fs["t_s"] == pytest.approx(3.0)
    assert fs["zw_margin"] == last["zw_margin"] and fs["hurwitz_margin"] == last["hurwitz_margin"]
    assert fs["prediction_valid"] is True
    assert fs["predicted_flutter_speed_mps"] == last["predicted_flutter_speed_mps"]
    assert fs["predicted_flutter_speed_std_mps"] == 1.5
    assert fs["level"] == "WARN" and fs["message"] == "flutter margin: close"
    assert summary["sigma_z"]["max_m"] == pytest.approx(0.6)  # 0.01 * 60 from the status
    assert summary["sigma_z"]["max_t_s"] == pytest.approx(3.0)
    modes = summary["tendon_modes"]["a_left"]
    assert modes["samples"] == {"INACTIVE": 30, "ACTIVE": 31}
    assert modes["changes"] == [{"t_s": 1.5, "to": "ACTIVE"}]
    md = (folder / "summary.md").read_text()
    assert "predicted flutter speed 51 +- 1.5 m/s" in md
    assert "Hurwitz margin 6 +- 0.25," in md  # each margin with its std
    assert "control on: Hurwitz margin 0.062 +- 0.0041," in md


def test_sensor_to_ram_latency_from_the_plant_diagnostics(tmp_path, bridge):
    """The plant's command ages on /diagnostics (percentiles and the histogram since start,
    as the plant node writes them with plant_status) come back in the summary, the markdown
    line and latency.png: the last histogram, the percentiles against time."""
    from bridge_bringup.sim_bag import SimBagWriter
    from bridge_graph.contract import sample_stamp_ns
    from bridge_plant.command_age import BIN_EDGES_MS, CommandAgeHistogram
    from bridge_plant.plant_status import plant_status
    from bridge_plant.timedomain import Plant

    rng = np.random.default_rng(3)
    plant = Plant(bridge, rate_hz=20.0, seed=1, wind=30.0)
    hist = CommandAgeHistogram()
    bag = tmp_path / "latency"
    written = []
    with SimBagWriter(bag, bridge) as w:
        for k in range(61):
            stamp = sample_stamp_ns(k, 20.0)
            w.write_sample(plant.outputs(), stamp)
            w.write_commands(stamp, [(0.0, 0.0, 1, 0.0)] * 4)
            ages = list(rng.lognormal(np.log(0.002 + 0.0001 * k), 0.3, 4))
            for age in ages:
                hist.add(age)
            if k and k % 20 == 0:
                st = plant_status(
                    plant, "realtime", latency_s=ages, latency_max_s=0.25, age_histogram=hist
                )
                w.write_diagnostics(stamp, [tuple(st)])
                written.append((stamp, dict(st.values), list(hist.counts)))
            plant.step()
    summary, folder, files = report_cli.make_report(bag, str(tmp_path / "r"))
    lat = summary["command_age"]
    assert lat["available"] and lat["statuses"] == 3
    last = written[-1][1]
    assert lat["p50_ms"] == float(last["command_age_p50_ms"])
    assert lat["p99_ms"] == float(last["command_age_p99_ms"])
    assert lat["max_ms"] == 250.0 and lat["last_t_s"] == pytest.approx(3.0)
    h = lat["histogram"]
    assert h["counts"] == written[-1][2] and h["total"] == 4 * 61 == sum(h["counts"])
    assert h["bin_edges_ms"] == list(BIN_EDGES_MS) and h["t_s"] == pytest.approx(3.0)
    md = (folder / "summary.md").read_text()
    line = next(x for x in md.splitlines() if "sensor-to-ram latency" in x)
    assert "p99" in line and "histogram of 244 commands" in line
    png = (folder / "latency.png").read_bytes()
    assert png.startswith(PNG_MAGIC) and folder / "latency.png" in files
    series = report_data.latency_series(report_data.read_bag(bag))
    assert np.allclose(series.t_s, [1.0, 2.0, 3.0])
    assert series.p99_ms.tolist() == [float(v["command_age_p99_ms"]) for _, v, _ in written]


def test_empty_margin_panels_say_why() -> None:
    """flutter.png's margin panels, empty under a dithering control, point at the margins under
    control; otherwise they say no identification ran yet."""
    from types import SimpleNamespace

    from bridge_monitor.report_plots import no_identification_text

    ctl = SimpleNamespace(control_lost_source="closed-loop identification (tendon dither)")
    off = SimpleNamespace(control_lost_source="output-only identification (control off)")
    assert "margins_vs_wind.png" in no_identification_text([off, ctl])
    assert no_identification_text([off]) == "no data (no identification yet)"
    assert no_identification_text([]) == "no data (no identification yet)"
