"""bridge-sim --bag: the in-process run as a rosbag2 MCAP bag of the lockstep graph's topics.

Checks: the bag opens with rosbags' own readers (definitions embedded), holds the graph's topics
with their types and one message per sample, stamped sample_stamp_ns(k); its messages equal
the plant's and the tendons' outputs of an independent in-process run with the same seed, all
fields; the run's summary equals run_simulation's; existing bags are refused; divergence ends
the bag with the plant's ERROR diagnostics.
"""

from __future__ import annotations

import json
import math
import random

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from bridge_bringup import sim_cli
from bridge_bringup.sim_bag import SimBagError, run_to_bag
from bridge_graph.contract import (
    CABLES,
    CLOCK_TOPIC,
    DECK_TOPIC,
    DIAGNOSTICS_TOPIC,
    MONITOR_STATUS_TOPIC,
    WIND_TOPIC,
    anchorage_topic,
    command_topic,
    sample_stamp_ns,
    time_ns,
)
from bridge_graph.wire import FixedCdr
from bridge_plant.bridge import load_bridge
from bridge_plant.sensors import SensorNoiseConfig
from bridge_plant.simulator import make_tendons, run_simulation
from bridge_plant.timedomain import Plant

RATE = 100.0
DURATION = 20.0
SEED = 2
WIND = 40.0
N = int(DURATION * RATE) + 1  # samples 0..n, as the lockstep plant publishes them

PER_SAMPLE = {
    CLOCK_TOPIC: "rosgraph_msgs/msg/Clock",
    DECK_TOPIC: "bridge_msgs/msg/DeckState",
    WIND_TOPIC: "bridge_msgs/msg/WindState",
    **{anchorage_topic(c): "bridge_msgs/msg/AnchorageState" for c in CABLES},
    **{command_topic(c): "bridge_msgs/msg/TendonCommand" for c in CABLES},
}


@pytest.fixture(scope="module")
def bridge():
    return load_bridge("flexible")


@pytest.fixture(scope="module")
def controlled(tmp_path_factory, bridge):
    """A 20 s closed-loop run at 100 Hz written as a bag: (bag path, SimResult, report)."""
    path = tmp_path_factory.mktemp("simbag") / "run"
    res, rep = run_to_bag(
        bridge,
        WIND,
        DURATION,
        path,
        sensor="acceleration",
        eps=0.1,
        tau=10.0,
        seed=SEED,
        rate_hz=RATE,
        monitor_period_s=1.0,
    )
    return path, res, rep


def _read_all(path):
    """{topic: [(log time ns, message)]} read with rosbags' AnyReader (embedded definitions)."""
    out: dict[str, list] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, ts, raw in reader.messages():
            out.setdefault(conn.topic, []).append((ts, reader.deserialize(raw, conn.msgtype)))
    return out


@pytest.fixture(scope="module")
def messages(controlled):
    return _read_all(controlled[0])


def _stamp(msg) -> int:
    st = msg.clock if hasattr(msg, "clock") else msg.header.stamp
    return time_ns(st)


def test_bag_topics_types_counts(controlled):
    path, res, rep = controlled
    assert (path / "metadata.yaml").is_file() and list(path.glob("*.mcap"))
    with Reader(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
    for topic, msgtype in PER_SAMPLE.items():
        assert types[topic] == msgtype
        assert counts[topic] == N, topic
    assert types[MONITOR_STATUS_TOPIC] == "bridge_msgs/msg/MonitorStatus"
    assert counts[MONITOR_STATUS_TOPIC] == int(DURATION)  # every 1 s of sample time
    assert types[DIAGNOSTICS_TOPIC] == "diagnostic_msgs/msg/DiagnosticArray"
    assert rep.counts == counts and rep.samples == N
    assert res.steps == N - 1 and not res.diverged


def test_stamps_are_sample_stamps(messages):
    expected = [sample_stamp_ns(k, RATE) for k in range(N)]
    for topic in PER_SAMPLE:
        rows = messages[topic]
        assert [ts for ts, _ in rows] == expected, topic  # bag log time
        assert [_stamp(m) for _, m in rows] == expected, topic  # header stamp


def test_frames_and_ids(messages, bridge):
    for c in CABLES:
        a = messages[anchorage_topic(c)][0][1]
        assert (a.header.frame_id, a.cable_id) == (f"anchorage_{c}", c)
        cmd = messages[command_topic(c)][0][1]
        assert (cmd.header.frame_id, cmd.cable_id) == (f"tendon_{c}", c)
    deck = messages[DECK_TOPIC][0][1]
    assert deck.header.frame_id == "deck_midspan"
    assert deck.station_x_m == 0.5 * bridge.span_m
    wind = messages[WIND_TOPIC][0][1]
    assert wind.header.frame_id == "wind" and wind.height_m == bridge.deck_height_m
    status = messages[MONITOR_STATUS_TOPIC][-1][1]
    assert status.header.frame_id == "bridge" and _stamp(status) == sample_stamp_ns(N - 1, RATE)


def test_messages_equal_independent_in_process_run(messages, bridge):
    """First samples, every field, against a Plant + tendons stepped here with the same seed."""
    plant = Plant(bridge, rate_hz=RATE, seed=SEED, wind=WIND)
    tendons = make_tendons(bridge, "acceleration", 0.1, 10.0, RATE)
    for k in range(25):
        out = plant.outputs()
        for c in CABLES:
            a = messages[anchorage_topic(c)][k][1]
            ref = out.anchorage[c]
            assert (
                a.displacement_m,
                a.velocity_mps,
                a.acceleration_mps2,
                a.stay_tension_n,
                a.slack,
            ) == (
                ref.displacement_m,
                ref.velocity_mps,
                ref.acceleration_mps2,
                ref.tension_n,
                ref.slack,
            )
        d = messages[DECK_TOPIC][k][1]
        assert (d.z_left_m, d.z_right_m, d.z_left_velocity_mps, d.z_right_velocity_mps) == (
            out.z_left_m,
            out.z_right_m,
            out.vz_left_mps,
            out.vz_right_mps,
        )
        w = messages[WIND_TOPIC][k][1]
        assert (w.mean_speed_mps, w.u_fluctuation_mps, w.w_fluctuation_mps) == (
            out.wind_mean_mps,
            out.wind_u_mps,
            out.wind_w_mps,
        )
        s = []
        for i, c in enumerate(CABLES):
            a = out.anchorage[c]
            s.append(
                tendons[i].update(
                    out.t_s, a.displacement_m, a.velocity_mps, a.acceleration_mps2, a.tension_n
                )
            )
            cmd = messages[command_topic(c)][k][1]
            last = tendons[i].last_command
            assert (cmd.ram_displacement_m, cmd.ram_velocity_mps, cmd.mode) == (
                last.ram_displacement_m,
                last.ram_velocity_mps,
                int(last.mode),
            )
        assert plant.step(np.array(s))
    # the controllers act: the rams move and report mode ACTIVE
    cmds = [m for _, m in messages[command_topic("a_left")]]
    assert all(m.mode == 1 for m in cmds)
    assert max(abs(m.ram_displacement_m) for m in cmds) > 0


def test_whole_run_equals_run_simulation(messages, controlled, bridge):
    """Every sample's outputs equal run_simulation's record (step engine), and its summary."""
    _, res, _ = controlled
    ref, rec = run_simulation(
        bridge,
        WIND,
        DURATION,
        sensor="acceleration",
        eps=0.1,
        tau=10.0,
        seed=SEED,
        rate_hz=RATE,
        engine="step",
        record=True,
    )
    y = rec["y"]  # samples 1..n
    assert y.shape[0] == N - 1
    for i, c in enumerate(CABLES):
        rows = [m for _, m in messages[anchorage_topic(c)][1:]]
        assert np.array_equal([m.displacement_m for m in rows], y[:, i])
        assert np.array_equal([m.acceleration_mps2 for m in rows], y[:, 8 + i])
        assert np.array_equal(
            [m.stay_tension_n for m in rows], bridge.dead_load_tension_n + y[:, 12 + i]
        )
    deck = [m for _, m in messages[DECK_TOPIC][1:]]
    assert np.array_equal([m.z_left_m for m in deck], y[:, 16])
    assert np.array_equal([m.z_right_velocity_mps for m in deck], y[:, 19])
    a, b = ref.to_dict(), res.to_dict()
    a.pop("wall_s")
    b.pop("wall_s")
    assert a == b


def test_status_from_monitor_core(messages):
    """MonitorStatus sigma_Z equals the std of the bag's deck samples up to its stamp."""
    deck = messages[DECK_TOPIC]
    t = np.array([_stamp(m) for _, m in deck])
    z = np.array([[m.z_left_m, m.z_right_m] for _, m in deck])
    for _, st in messages[MONITOR_STATUS_TOPIC]:
        sel = t <= _stamp(st)  # the 600 s window holds every sample so far
        ref = z[sel].std(axis=0)
        assert math.isclose(st.sigma_z_left_m, ref[0], rel_tol=1e-9)
        assert math.isclose(st.sigma_z_right_m, ref[1], rel_tol=1e-9)
        assert list(st.cable_ids) == list(CABLES)


def test_passive_run_writes_inactive_commands(tmp_path, bridge):
    res, rep = run_to_bag(
        bridge, 30.0, 2.0, tmp_path / "p", seed=4, rate_hz=50.0, monitor_period_s=0.0
    )
    ref, _ = run_simulation(bridge, 30.0, 2.0, seed=4, rate_hz=50.0, engine="step")
    a, b = ref.to_dict(), res.to_dict()
    a.pop("wall_s")
    b.pop("wall_s")
    assert a == b
    msgs = _read_all(tmp_path / "p")
    assert MONITOR_STATUS_TOPIC not in msgs
    for c in CABLES:
        cmds = [m for _, m in msgs[command_topic(c)]]
        assert len(cmds) == 101
        assert all(
            (m.ram_displacement_m, m.ram_velocity_mps, m.mode) == (0.0, 0.0, 0) for m in cmds
        )


def test_noisy_run_writes_the_measured_values(tmp_path, bridge):
    """With the sensor noise on, the bag's sensor topics are an independent Plant's measured
    outputs (noise of the same seed), and its summary has the true sigma_Z of the quiet run."""
    res, _ = run_to_bag(
        bridge,
        30.0,
        1.0,
        tmp_path / "n",
        seed=4,
        rate_hz=50.0,
        monitor_period_s=0.0,
        sensor_noise=SensorNoiseConfig.typical(),
    )
    quiet, _ = run_simulation(bridge, 30.0, 1.0, seed=4, rate_hz=50.0, engine="step")
    assert res.sensor_noise == "typical" and res.sigma_z_m == quiet.sigma_z_m
    msgs = _read_all(tmp_path / "n")
    plant = Plant(bridge, rate_hz=50.0, seed=4, wind=30.0, sensor_noise=SensorNoiseConfig.typical())
    for k in range(51):
        out = plant.outputs()
        for c in CABLES:
            a = msgs[anchorage_topic(c)][k][1]
            ref = out.anchorage[c]
            assert (a.displacement_m, a.velocity_mps, a.acceleration_mps2, a.stay_tension_n) == (
                ref.displacement_m,
                ref.velocity_mps,
                ref.acceleration_mps2,
                ref.tension_n,
            )
        d = msgs[DECK_TOPIC][k][1]
        assert (d.z_left_m, d.z_right_velocity_mps) == (out.z_left_m, out.vz_right_mps)
        assert out != plant.outputs(measured=False)
        plant.step()


def test_divergence_ends_bag_with_plant_error(tmp_path, bridge):
    res, rep = run_to_bag(
        bridge, 120.0, 60.0, tmp_path / "d", seed=1, rate_hz=50.0, monitor_period_s=0.0
    )
    assert res.diverged
    msgs = _read_all(tmp_path / "d")
    n_good = res.steps + 1  # samples 0..k published before the failed step
    for topic in PER_SAMPLE:
        assert len(msgs[topic]) == n_good, topic
    last = msgs[DIAGNOSTICS_TOPIC][-1][1].status[0]
    assert last.name.startswith("bridge_plant") and last.level == 2
    assert "diverged" in last.message


def test_existing_bag_is_refused(tmp_path, bridge, capsys):
    (tmp_path / "x").mkdir()
    with pytest.raises(SimBagError, match="exists"):
        run_to_bag(bridge, 30.0, 1.0, tmp_path / "x", rate_hz=20.0)
    code = sim_cli.main(["--duration", "1", "--rate", "20", "--bag", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "exists" in err
    code = sim_cli.main(["--duration", "1", "--engine", "block", "--bag", str(tmp_path / "y")])
    assert code == 2 and not (tmp_path / "y").exists()


def test_cli_bag_json(tmp_path, capsys):
    code = sim_cli.main(
        [
            "--bridge",
            "flexible",
            "--wind",
            "35",
            "--duration",
            "2",
            "--rate",
            "50",
            "--sensor",
            "velocity",
            "--bag",
            str(tmp_path / "c"),
            "--json",
            "--bag-monitor-period",
            "0.5",
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["engine"] == "step" and out["steps"] == 100
    assert out["bag"]["counts"][WIND_TOPIC] == 101
    assert out["bag"]["counts"][MONITOR_STATUS_TOPIC] == 4
    with Reader(tmp_path / "c") as reader:
        assert reader.message_count == out["bag"]["message_count"]


def test_fixed_cdr_matches_rosbags_serializer():
    from bridge_monitor import bag_types

    rng = random.Random(5)
    packer = FixedCdr(
        "bridge_msgs/msg/AnchorageState",
        {"header.frame_id": "anchorage_b_right", "cable_id": "b_right"},
    )
    assert packer.fields == [
        "header.stamp.sec",
        "header.stamp.nanosec",
        "displacement_m",
        "velocity_mps",
        "acceleration_mps2",
        "stay_tension_n",
        "slack",
    ]
    for _ in range(50):
        vals = (
            [rng.randrange(0, 2**31), rng.randrange(0, 10**9)]
            + [rng.uniform(-1e7, 1e7) for _ in range(4)]
            + [rng.random() < 0.5]
        )
        ref = bag_types.serialize(
            "bridge_msgs/msg/AnchorageState",
            {
                "header": {
                    "stamp": {"sec": vals[0], "nanosec": vals[1]},
                    "frame_id": "anchorage_b_right",
                },
                "cable_id": "b_right",
                "displacement_m": vals[2],
                "velocity_mps": vals[3],
                "acceleration_mps2": vals[4],
                "stay_tension_n": vals[5],
                "slack": vals[6],
            },
        )
        assert packer.pack(*vals) == ref
    with pytest.raises(ValueError, match="fixed value"):
        FixedCdr("bridge_msgs/msg/TendonCommand", {"cable_id": "a_left"})


def _mcap_messages(path):
    """[(topic, type, log time ns, CDR bytes)] of a bag's MCAP files, in file order, read
    with the mcap library (not the project's bag modules)."""
    from mcap.reader import make_reader

    out = []
    for f in sorted(path.glob("*.mcap")):
        with f.open("rb") as stream:
            for schema, channel, message in make_reader(stream).iter_messages():
                out.append((channel.topic, schema.name, message.log_time, message.data))
    return out


def test_every_message_is_the_rosbags_serialization_of_itself(controlled):
    """Byte identity of the messages: each one's CDR bytes are what rosbags' serializer (the
    recorder's writer's, BagWriter.write_message) gives for the message they decode to."""
    from bridge_monitor import bag_types

    msgs = _mcap_messages(controlled[0])
    assert len(msgs) == controlled[2].message_count
    seen = set()
    for topic, msgtype, _, data in msgs:
        assert bag_types.serialize(msgtype, bag_types.deserialize(msgtype, data)) == data, topic
        seen.add(topic)
    assert len(seen) == 17  # the per-sample topics, laws, status and diagnostics


def test_bulk_writing_gives_the_file_message_by_message_writing_gives(
    tmp_path, bridge, monkeypatch
):
    """Byte identity of the file: the bag written in bulk (FixedCdr.pack_rows, write_rows) is
    byte for byte the one written with one BagWriter.write per message in the same order (what
    the recorder's writer does with each message it takes, chunks closed by size): MCAP file
    and metadata.yaml. Seeded: a closed-loop run with the laws, monitor status and
    diagnostics between the samples, and several chunks."""
    import functools

    from bridge_bringup import sim_bag

    monkeypatch.setattr(sim_bag, "ROW_BLOCK", 37)  # full blocks between the statuses too
    kw = dict(sensor="acceleration", seed=SEED, rate_hz=RATE, monitor_period_s=0.5)
    _, bulk = run_to_bag(bridge, WIND, 6.0, tmp_path / "bulk" / "run", **kw)
    one_by_one = functools.partial(sim_bag.SimBagWriter, bulk=False)
    monkeypatch.setattr(sim_bag, "SimBagWriter", one_by_one)
    _, ref = run_to_bag(bridge, WIND, 6.0, tmp_path / "ref" / "run", **kw)
    assert bulk.counts == ref.counts and bulk.size_bytes == ref.size_bytes
    (a,) = (tmp_path / "bulk" / "run").glob("*.mcap")
    (b,) = (tmp_path / "ref" / "run").glob("*.mcap")
    assert a.read_bytes() == b.read_bytes()
    meta = "metadata.yaml"
    assert (a.parent / meta).read_text() == (b.parent / meta).read_text()
    assert len(_mcap_chunk_indexes(a)) >= 3


def test_the_identification_on_workers_ahead_of_the_bag_gives_the_same_bag(
    tmp_path, bridge, monkeypatch
):
    """identify_workers: the monitor's updates run on worker processes, started by its
    lookahead while the samples wait to be written; the bag is byte for byte the inline
    one's, and every update was one the lookahead had started. Seeded: a closed-loop run of
    150 s at 50 Hz with a 240 s window (updates from 120 s on), the samples 250 behind the
    simulation (a ring of 251 rows), looked ahead at 64 at a time."""
    from bridge_bringup import sim_bag

    monkeypatch.setattr(sim_bag, "ROW_BLOCK", 37)
    monkeypatch.setattr(sim_bag, "LOOKAHEAD_S", 5.0)
    monkeypatch.setattr(sim_bag, "LOOKAHEAD_BLOCK", 64)
    kw = dict(sensor="acceleration", seed=SEED, rate_hz=50.0, monitor_window_s=240.0)
    reps = {}
    for workers in (0, 2):
        path = tmp_path / str(workers) / "run"
        _, reps[workers] = run_to_bag(bridge, WIND, 150.0, path, identify_workers=workers, **kw)
    assert reps[0].identify_prefetched == 0 and reps[0].identify_updates >= 25
    assert reps[2].identify_prefetched == reps[2].identify_updates == reps[0].identify_updates
    (a,) = (tmp_path / "0" / "run").glob("*.mcap")
    (b,) = (tmp_path / "2" / "run").glob("*.mcap")
    assert a.read_bytes() == b.read_bytes()
    meta = "metadata.yaml"
    assert (a.parent / meta).read_text() == (b.parent / meta).read_text()
    with pytest.raises(ValueError, match="identify workers must be >= 0"):
        run_to_bag(bridge, WIND, 1.0, tmp_path / "x", identify_workers=-1)


def _mcap_chunk_indexes(path):
    """The chunk index records of an MCAP file's summary (one per chunk)."""
    from mcap.reader import make_reader

    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    return summary.chunk_indexes


def test_ctrl_c_ends_the_run_at_a_sample_with_the_bag_written_to_there(
    tmp_path, monkeypatch, capsys
):
    """Ctrl-C (a SIGINT to the process, sent from the progress callback, which runs at most
    every 0.1 wall s, once past 130 s of 150; the monitor updating on its workers from 120 s):
    bridge-sim ends the run at the next sample, writes the samples still on their way with
    their statuses, closes the bag, says so in one line and exits 130. The bag is readable,
    its samples a gapless start of the run up to the interrupt."""
    import os
    import signal

    sent: list[float] = []

    def progress_then_interrupt(stream):
        def progress(done_s, total_s):
            if done_s >= 130.0 and not sent:
                sent.append(done_s)
                os.kill(os.getpid(), signal.SIGINT)

        return progress

    monkeypatch.setattr(sim_cli, "tty_progress", progress_then_interrupt)
    bag = tmp_path / "cut"
    argv = ["--duration", "150", "--rate", "50", "--bag", str(bag), "--bag-monitor-window", "240"]
    code = sim_cli.main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 130
    assert err == f"bridge-sim: interrupted; the bag {bag} holds the samples simulated"
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        deck = [t for c, t, _ in reader.messages() if c.topic == DECK_TOPIC]
        status = [t for c, t, _ in reader.messages() if c.topic == MONITOR_STATUS_TOPIC]
    assert deck == [sample_stamp_ns(k, 50.0) for k in range(len(deck))]
    # up to the sample before the one the signal came at (progress is called between samples)
    assert deck[-1] == sample_stamp_ns(round(sent[0] * 50.0) - 1, 50.0), sent
    assert all(counts[command_topic(c)] == len(deck) for c in CABLES)
    assert status[-1] >= deck[-1] - 1_000_000_000  # the statuses to the end: 1 a second
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
