"""Partition faults across hosts (network namespaces, tests/support/netns.py), in a realtime run.

The graph of tests/fixtures/partition.yaml: the realtime plant at 100 Hz for 30 s on "deck"
(tests/support/recording_plant.py: the plant node, noting what its rams did at every step),
the four tendons and the supervisor on "anchorages" (on the wall clock), the monitor and the
recorder on "control_room", each host with the shipped UDP profile and SUBNET discovery, and
giving up on an unreachable neighbour's address within seconds (netns.FAST_NEIGHBOUR_FAILURE:
a real network gets there after a longer outage; then the kernel queues what is sent to the
lost host, against the sending socket). Five seconds after the plant's log says all four
tendons are alive, the anchorages' link goes down (its bridge-side veth end, `ip link set ...
down`) for PARTITION_S (5 s), then up again. Nothing is restarted.

- the plant loses each tendon's liveliness within the 0.5 s lease (+ margin), its rams' guards
  hold then return to neutral, reaching 0 before the link is back, never moving a ram more
  than the guard's max step in one sample;
- the tendons, starved of samples, FAULT within watchdog_timeout_s (+ margin) and ramp their
  commands to neutral (the FAULT commands, recorded once the link is back);
- with the link up again the tendons are alive at the plant again and its rams follow them
  (guard FOLLOW) within RECOVERY_BOUND_S, the same processes (pids) throughout; no ram ever
  follows a command older than ram_max_command_age_s: those reliable delivery brings once the
  link is back (answering samples of the partition) are refused and counted;
- the control room, on its own link, recorded every deck sample the plant published (no gap in
  the midspan stamps), and every command that reached the plant before the partition is in
  the bag (nothing published while the link was up is lost); the commands' receipt in the bag
  has a gap of about the partition.

Then the control room's link down for 5 s (a second run): the plant's sends never block, control
goes on (every ram follows its live tendon throughout), the recorder's receipt has a gap of
about the partition, and then everything published during the cut reaches the bag.

Then every process of the anchorages killed (SIGKILL, a third run): the plant loses the four
tendons within the lease, the rams hold then go to neutral and stay there (the deck is the
uncontrolled deck), the control room records on, and the report lists the lost tendons.

The figures measured are printed (`partition:`, `control room cut:`, `anchorages killed:`
lines; the first run's also in partition.json). Measured: DEPLOYMENT.md, "Partitions".
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message

from bridge_bringup import fastdds
from bridge_bringup.scenario import load_scenario
from bridge_graph import contract
from bridge_graph.contract import CABLES, COMMAND_LEASE_S, command_topic
from bridge_msgs.msg import DeckState, TendonCommand
from support.host_graph import group_spec, start_logged, stop
from support.netns import Network, hosts_or_skip

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "tests" / "fixtures" / "partition.yaml"
RECORDING_PLANT = REPO / "tests" / "support" / "recording_plant.py"
PLACES = {
    "deck": ["plant"],
    "anchorages": ["supervisor", *(f"tendon_{c}" for c in CABLES)],
    "control_room": ["monitor"],
}
#: Wall time from the plant's log saying all four tendons are alive to the partition, and the
#: partition's length, s.
DOWN_AFTER_S, PARTITION_S = 5.0, 5.0
#: Wall time the anchorages and the control room get to start before the plant, s.
HEAD_START_S = 8.0
#: The tendons' watchdog_timeout_s (bridge_controller's default), s.
WATCHDOG_TIMEOUT_S = 0.5
#: Scheduling and transport margin on the detection times (2 shared cores), s.
DETECT_MARGIN_S = 1.0
#: Fast DDS's default heartbeat period, s: a reliable reader that missed samples delivers the
#: newer ones only once the writer's heartbeat let it ask for the missing (in order), so its
#: gap can outlast the partition by up to this.
HEARTBEAT_S = 3.0
#: The bound on the recovery, from the link up to every ram following its tendon again, s.
RECOVERY_BOUND_S = 15.0
#: How long the plant's run may take (its 30 s took 75 s at load 10 on 2 cores: a realtime plant
#: that cannot keep up skips ticks), a node group to stop, s.
RUN_TIMEOUT_S, STOP_TIMEOUT_S = 150.0, 20.0
#: After the plant's end, how long the control room has to take the last messages, s.
SETTLE_S = 2.0
#: A publish of one sample longer than this blocked in the kernel (wall s): a send held up by
#: the queue of an unresolved address lasts until the address fails or comes back (0.47 to
#: 1.4 s measured with the default socket buffer); on a loaded machine (load 8 to 12 on 2
#: cores) scheduling kept the longest publish under 0.13 s.
BLOCKED_SEND_S = 0.25
#: TendonCommand modes (bridge_msgs/TendonCommand).
ACTIVE, FAULT = TendonCommand.MODE_ACTIVE, TendonCommand.MODE_FAULT


@dataclass
class PartitionRun:
    """What the run left: the plant's record, the bag, the link's wall times, the pids."""

    record: dict[str, Any]
    bag: Path
    down_at: float  # time.monotonic() of the link going down, s
    up_at: float  # and up again, s
    up_wall_s: float  # time.time() of the link up (the bag's receipt times' clock), s
    # (with kill: down_at is the SIGKILL of the anchorages' processes, up_at and up_wall_s 0)
    pids: dict[str, list[set[int]]] = field(default_factory=dict)  # each host's, over the run
    stopped: dict[str, int | None] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)


def _set_link(net: Network, host: str, state: str) -> tuple[float, float]:
    """`host`'s link (its bridge-side veth end) down or up; time.monotonic() and time.time()
    after, s."""
    subprocess.run(["ip", "link", "set", net.hosts[host].link, state], check=True, timeout=30)
    return time.monotonic(), time.time()


def _stop(procs: list[subprocess.Popen[str]]) -> list[int | None]:
    """host_graph.stop with STOP_TIMEOUT_S: exit codes (None: killed)."""
    return stop(procs, STOP_TIMEOUT_S)


def _all_alive(log: Path) -> bool:
    """The plant's log says every tendon is alive (its command publisher's liveliness)."""
    text = log.read_text(errors="replace")
    return all(f"tendon {c}: alive" in text for c in CABLES)


def _kill_host(net: Network, host: str) -> float:
    """SIGKILL every process of `host`; time.monotonic() after, s."""
    for pid in net.pids(host):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    return time.monotonic()


def _run(net: Network, root: Path, cut: str, kill: bool = False) -> PartitionRun:
    """The graph, with `cut`'s link down from DOWN_AFTER_S into the plant's run for PARTITION_S
    (kill: every process of `cut` killed then instead). The hosts give up on an unreachable
    neighbour's address within seconds (netns.FAST_NEIGHBOUR_FAILURE), as real ones do after
    a longer outage: then the kernel queues what is sent to it, against the sender's socket."""
    net.set_neighbour_timing()
    spec = {n.name: n for n in load_scenario(str(SCENARIO)).nodes}
    base = {k: v for k, v in os.environ.items() if k != "ROS_STATIC_PEERS"}
    base.update(PYTHONUNBUFFERED="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env = fastdds.udp_environment(base=base)
    group = [sys.executable, "-m", "bridge_bringup.node_group"]
    bag, record = root / "bag", root / "plant.json"
    argv = {
        "control_room": [
            *group, str(group_spec(root / "control_room.json", [spec["monitor"]])),
            "--main", "monitor", "--record", str(bag),
        ],
        "anchorages": [
            *group,
            str(group_spec(root / "anchorages.json", [spec[n] for n in PLACES["anchorages"]])),
            "--main", "supervisor", "--executor", "events",
        ],
        "deck": [sys.executable, str(RECORDING_PLANT), str(record), *spec["plant"].ros_args()],
    }  # fmt: skip
    procs: dict[str, subprocess.Popen[str]] = {}
    pids: dict[str, list[set[int]]] = {h: [] for h in PLACES}
    down_at = up_at = up_wall = 0.0
    stopped: dict[str, int | None] = {}
    try:
        for host in ("anchorages", "control_room", "deck"):
            if host == "deck":
                time.sleep(HEAD_START_S)
            procs[host] = start_logged(net, host, argv[host], env, root / f"{host}.log")
        deadline = time.monotonic() + RUN_TIMEOUT_S
        in_control = 0.0
        while procs["deck"].poll() is None and time.monotonic() < deadline:
            now = time.monotonic()
            if not in_control and _all_alive(root / "deck.log"):
                in_control = now
            if in_control and not down_at and now >= in_control + DOWN_AFTER_S:
                down_at = _kill_host(net, cut) if kill else _set_link(net, cut, "down")[0]
            if down_at and not up_at and not kill and now >= down_at + PARTITION_S:
                up_at, up_wall = _set_link(net, cut, "up")
            for host in PLACES:
                pids[host].append(set(net.pids(host)))
            time.sleep(0.1)
        time.sleep(SETTLE_S)
        groups = ["anchorages", "control_room"]
        stopped = dict(zip(groups, _stop([procs[h] for h in groups]), strict=True))
        stopped["deck"] = procs["deck"].poll()
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert down_at and (up_at or kill), "the plant ended before the partition ended; see deck.log"
    record_ = json.loads(record.read_text())
    return PartitionRun(record_, bag, down_at, up_at, up_wall, pids, stopped)


def read_bag(bag: Path) -> dict[str, list[tuple[int, Any]]]:
    """The bag's deck samples and commands: per topic, (receipt log_time ns, message)."""
    types = {contract.DECK_TOPIC: DeckState, **{command_topic(c): TendonCommand for c in CABLES}}
    out: dict[str, list[tuple[int, Any]]] = {t: [] for t in types}
    for path in sorted(bag.glob("*.mcap")):
        with path.open("rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages(topics=list(types)):
                msg = deserialize_message(message.data, types[channel.topic])
                out[channel.topic].append((message.log_time, msg))
    return out


def stamp_s(msg: Any) -> float:
    """A message's header stamp, s."""
    return float(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)


@pytest.fixture(scope="module")
def partition(tmp_path_factory: pytest.TempPathFactory) -> PartitionRun:
    root = tmp_path_factory.mktemp("partition")
    t = time.monotonic()
    with hosts_or_skip(list(PLACES)) as net:
        run = _run(net, root, "anchorages")
    run.figures["total_s"] = round(time.monotonic() - t, 1)
    run.figures.update(plant_figures(run))
    (root / "partition.json").write_text(json.dumps(run.figures, indent=1))
    print(f"\npartition: {json.dumps(run.figures)}")
    return run


def plant_figures(run: PartitionRun) -> dict[str, Any]:
    """From the plant's record, per cable (s from the link going down, or up): liveliness lost,
    the ram at neutral; alive again, the guard first following again, and following for good
    (from that step to the run's end; a command refused in the burst after the link is back
    trips the guard once more)."""
    steps = run.record["steps"]
    fig: dict[str, Any] = {}

    def since(t: float | None, t0: float) -> float | None:
        return None if t is None else round(t - t0, 3)

    for c in CABLES:
        after_down = [(t, r[c]) for t, _k, r in steps if t >= run.down_at]
        after_up = [(t, r[c]) for t, _k, r in steps if t >= run.up_at]
        lost = next((t for t, (_s, _m, alive, _age) in after_down if alive is False), None)
        neutral = next(
            (t for t, (s, m, *_) in after_down if m == "neutral" and s == 0.0 and t > (lost or 0)),
            None,
        )
        alive = next((t for t, (_s, _m, a, _age) in after_up if a), None)
        follow = next((t for t, (_s, m, *_) in after_up if m == "follow"), None)
        settled = None
        for t, (_s, m, *_) in reversed(after_up):
            if m != "follow":
                break
            settled = t
        fig[c] = {
            "lost_s": since(lost, run.down_at),
            "ram_neutral_s": since(neutral, run.down_at),
            "alive_again_s": since(alive, run.up_at),
            "first_following_s": since(follow, run.up_at),
            "following_for_good_s": since(settled, run.up_at),
            "guard_trips_after_up": sum(
                1 for (_t, a), (_u, b) in zip(after_up, after_up[1:], strict=False)
                if a[1] == "follow" and b[1] != "follow"
            ),
            "stale_commands_refused": run.record["stale"][c],
        }  # fmt: skip
    return fig


def test_the_plant_takes_the_rams_to_neutral_and_back(partition: PartitionRun) -> None:
    rec, fig = partition.record, partition.figures
    assert rec["exit_code"] == 0 and partition.stopped.get("deck") == 0, partition.stopped
    steps = rec["steps"]
    before = [r for t, _k, r in steps if t < partition.down_at]
    for c in CABLES:
        # in control before the partition: following a live tendon, the ram moving
        assert before[-1][c][1] == "follow" and before[-1][c][2] is True, (c, before[-1][c])
        assert any(abs(r[c][0]) > 1e-4 for r in before), c
        f = fig[c]
        assert f["lost_s"] is not None and f["lost_s"] <= COMMAND_LEASE_S + DETECT_MARGIN_S, f
        # hold ram_hold_s, then the raised cosine over ram_neutral_ramp_s: at 0 before the
        # link is back
        assert f["ram_neutral_s"] is not None and f["ram_neutral_s"] < PARTITION_S, f
        modes = [r[c][1] for t, _k, r in steps if partition.down_at <= t < partition.up_at]
        assert "hold" in modes and "neutral" in modes, c
        assert f["alive_again_s"] is not None and f["alive_again_s"] <= RECOVERY_BOUND_S, f
        settled = f["following_for_good_s"]
        assert settled is not None and settled <= RECOVERY_BOUND_S, f
        # never a step beyond the guard's: not into the safe state, not out of it, not in the
        # burst of commands delivered once the link is back
        rams = [r[c][0] for _t, _k, r in steps]
        worst = max(abs(b - a) for a, b in zip(rams, rams[1:], strict=False))
        assert worst <= rec["max_step_m"][c], (c, worst, rec["max_step_m"][c])
        # never a stale command: what reliable delivery brings once the link is back (commands
        # answering samples of the partition, seconds old) is refused and counted
        followed = [r[c][3] for _t, _k, r in steps if r[c][1] == "follow" and r[c][3] is not None]
        assert max(followed) <= rec["max_command_age_s"] * (1 + 1e-6), (c, max(followed))
    assert sum(rec["stale"].values()) > 0, rec["stale"]
    assert sorted(c for _t, c in rec["lost"]) == sorted(CABLES), rec["lost"]  # once each


def test_no_process_restarted(partition: PartitionRun) -> None:
    assert partition.stopped == {"anchorages": 0, "control_room": 0, "deck": 0}
    for host, seen in partition.pids.items():
        running = [s for s in seen if s]
        assert running and all(s == running[0] for s in running), (host, running[0], running)


def _k(msg: Any) -> int:
    """The sample index of a message's stamp at the plant's 100 Hz."""
    return round(stamp_s(msg) * 100)


def test_the_tendons_fault_ramp_to_neutral_and_resume(partition: PartitionRun) -> None:
    """From the recorded commands (the FAULT ones reach the bag once the link is back): each
    tendon's first FAULT command is stamped within the watchdog (+ margin) after its last
    answered sample before the partition (both in the sample clock); its FAULT commands ramp
    |S| down to exactly 0; it answers samples published after the link came back with ACTIVE
    commands, which reach the control room within RECOVERY_BOUND_S of the link up."""
    topics = read_bag(partition.bag)
    steps = partition.record["steps"]
    down_k = max(k for t, k, _r in steps if t < partition.down_at)
    up_k = max(k for t, k, _r in steps if t < partition.up_at)
    detect, resume = {}, {}
    for c in CABLES:
        recorded = topics[command_topic(c)]
        cmds = [m for _t, m in recorded]
        first = next((i for i, m in enumerate(cmds) if m.mode == FAULT), None)
        assert first is not None, f"{c}: no FAULT command recorded"
        assert cmds[first - 1].mode == ACTIVE and _k(cmds[first - 1]) <= down_k + 1, c
        detect[c] = round(stamp_s(cmds[first]) - stamp_s(cmds[first - 1]), 3)
        assert WATCHDOG_TIMEOUT_S <= detect[c] <= WATCHDOG_TIMEOUT_S + DETECT_MARGIN_S, detect
        end = next(i for i in range(first, len(cmds)) if cmds[i].mode != FAULT)
        ramp = [abs(m.ram_displacement_m) for m in cmds[first - 1 : end]]
        assert ramp[-1] == 0.0 and ramp[0] > 0.0, (c, ramp)
        assert all(b <= a for a, b in zip(ramp, ramp[1:], strict=False)), (c, ramp)
        fresh = [t for t, m in recorded if m.mode == ACTIVE and _k(m) > up_k]
        assert fresh, f"{c}: no ACTIVE command on a sample after the link came back"
        resume[c] = round(fresh[0] * 1e-9 - partition.up_wall_s, 3)
        assert resume[c] <= RECOVERY_BOUND_S, resume
    partition.figures["tendon_fault_after_last_sample_s"] = detect
    partition.figures["tendon_active_on_fresh_samples_after_up_s"] = resume
    print(f"\npartition: tendons FAULT after their last sample {detect}; ACTIVE on fresh "
          f"samples after the link up {resume}")  # fmt: skip


def test_the_control_room_kept_the_deck_and_every_command_sent_before(
    partition: PartitionRun,
) -> None:
    """The deck's samples crossed only the deck's and the control room's links: every one from
    the recorder's first (the realtime plant does not wait for it) to the plant's end is in
    the bag. Every command that reached the plant before the partition is in the bag too (a
    sample published in the partition's last instant may never have reached its tendon: the
    plant's record says which command it last got); the commands' receipt has a gap of about
    the partition."""
    topics = read_bag(partition.bag)
    ks = [_k(m) for _t, m in topics[contract.DECK_TOPIC]]
    assert ks == list(range(ks[0], ks[0] + len(ks))), "a gap in the recorded deck samples"
    last = partition.record["steps"][-1][1]
    # the last few samples may not leave the plant as its process ends (a realtime plant does
    # not wait for their acknowledgement): the partition is long over by then
    assert ks[-1] >= last - 100, (ks[-1], last)
    _t, down_k, at_cut = max(s for s in partition.record["steps"] if s[0] < partition.down_at)
    gaps = {}
    for c in CABLES:
        recorded = topics[command_topic(c)]
        answered = sorted(_k(m) for _t, m in recorded if m.mode == ACTIVE)
        got = round(down_k - at_cut[c][3] * 100)  # the last command the plant had: its sample
        missing = sorted(set(range(answered[0], got + 1)) - set(answered))
        assert not missing, (c, missing[:10], len(missing))
        rx = [t for t, _m in recorded]
        gaps[c] = round(max(b - a for a, b in zip(rx, rx[1:], strict=False)) * 1e-9, 3)
        assert PARTITION_S - 1.0 <= gaps[c] <= PARTITION_S + HEARTBEAT_S + DETECT_MARGIN_S, gaps
    partition.figures["command_receipt_gap_s"] = gaps
    partition.figures["deck_samples_recorded"] = [ks[0], ks[-1]]
    print(f"\npartition: the longest gap in the commands' receipt {gaps}")


@pytest.fixture(scope="module")
def room_cut(tmp_path_factory: pytest.TempPathFactory) -> PartitionRun:
    root = tmp_path_factory.mktemp("room_cut")
    with hosts_or_skip(list(PLACES)) as net:
        run = _run(net, root, "control_room")
    return run


def _stalls(steps: list[Any], longer_than_s: float) -> list[tuple[int, int]]:
    """The sample ranges (k, k + the gap's samples + 1 s) after each gap between the plant's
    steps longer than longer_than_s: where a tendon's watchdog (or the rams' guards) may have
    fired because the plant itself was held up."""
    gaps = [(b[0] - a[0], a[1]) for a, b in zip(steps, steps[1:], strict=False)]
    return [(k, k + round(g * 100) + 100) for g, k in gaps if g > longer_than_s]


def test_with_the_control_rooms_link_down_control_goes_on_and_the_bag_has_a_gap(
    room_cut: PartitionRun,
) -> None:
    """The control room's link down for PARTITION_S, its address failing at the other hosts:
    the plant and the tendons never notice. The plant's sends never block on what the kernel
    queues for the lost address (no publish held up BLOCKED_SEND_S; it was, 0.47 to 1.4 s, in
    5 of 7 runs before the profile's socket buffers and non-blocking sends), every ram follows
    its live tendon at every step of the cut and of the repair after it (elsewhere only a
    command grown too old for the ram, the machine's doing, may make it leave), no tendon is
    lost, no tendon FAULTs (but where the plant was held up beyond the watchdog by its own
    machine). The recorder gets nothing across the
    cut: its receipt of the deck samples and of the commands has a gap of about the partition;
    then everything published during the cut reaches the bag (the plant's and the tendons'
    writers keep 1000, 10 s): no sample and no command is missing, but those the plant itself
    never got."""
    rec = room_cut.record
    assert rec["exit_code"] == 0 and room_cut.stopped == {
        "anchorages": 0, "control_room": 0, "deck": 0
    }, room_cut.stopped  # fmt: skip
    assert rec["lost"] == []
    steps = rec["steps"]
    down_k = max(k for t, k, _r in steps if t < room_cut.down_at)
    up_k = max(k for t, k, _r in steps if t < room_cut.up_at)
    blocked = [(round(t - room_cut.down_at, 3), round(d, 3)) for t, d in rec["slow_publishes"]
               if d > BLOCKED_SEND_S]  # fmt: skip
    assert not blocked, f"the plant's publish blocked (s after the cut, s): {blocked}"
    start = next(i for i, (_t, _n, r) in enumerate(steps) if all(r[c][2] for c in CABLES))
    assert steps[start][0] < room_cut.down_at  # in control before the cut
    # every ram follows its live tendon at every step from the cut to the end of the repair
    # burst after it; elsewhere a ram may have left a command grown older than
    # ram_max_command_age_s (tendons starved of CPU on the shared cores: measured once in 10
    # runs, some 16 s after the cut), and only so
    cut = range(down_k, up_k + round(HEARTBEAT_S * 100) + 1)
    late_trips = 0
    previous = steps[start][2]
    for _t, k, r in steps[start:]:
        assert all(r[c][2] for c in CABLES), (k, r)
        for c in CABLES:
            if r[c][1] == "follow":
                continue
            assert k not in cut, (k, c, r[c])
            if previous[c][1] == "follow":  # a trip: on the age of the command it followed
                assert r[c][3] > rec["max_command_age_s"], (k, c, r[c])
                late_trips += 1
        previous = r
    topics = read_bag(room_cut.bag)
    last = steps[-1][1]
    stalls = _stalls(steps, WATCHDOG_TIMEOUT_S)
    before = [t for t, _k, _r in steps if room_cut.down_at - PARTITION_S <= t < room_cut.down_at]
    figures: dict[str, Any] = {
        "plant_longest_step_s": round(
            max(b[0] - a[0] for a, b in zip(steps, steps[1:], strict=False)), 3
        ),
        "plant_steps_5s_before_and_during_cut": [len(before), up_k - down_k],
        "longest_publish_s": round(max((d for _t, d in rec["slow_publishes"]), default=0.0), 3),
    }
    for topic, recorded in topics.items():
        ks = {_k(m) for _t, m in recorded}
        missing = sorted(set(range(min(ks), last)) - ks)
        if topic == contract.DECK_TOPIC:
            assert not missing, (topic, missing[:5], len(missing))
        else:  # a command the plant never got was not answered (a tendon short of CPU)
            cable = next(c for c in CABLES if command_topic(c) == topic)
            assert len(missing) <= rec["commands_lost"][cable], (topic, missing[:5], len(missing))
            faults = [_k(m) for _t, m in recorded if m.mode != ACTIVE and _k(m) <= last]
            assert all(any(a <= k <= b for a, b in stalls) for k in faults), (topic, faults)
        rx = [t for t, _m in recorded]
        gap = max(b - a for a, b in zip(rx, rx[1:], strict=False)) * 1e-9
        assert PARTITION_S - 1.0 <= gap <= PARTITION_S + HEARTBEAT_S + DETECT_MARGIN_S, (
            topic, gap,
        )  # fmt: skip
        figures[topic] = {"receipt_gap_s": round(gap, 3), "missing": len(missing)}
    figures["cut_samples"] = up_k - down_k
    figures["rams_leaving_late_commands_outside_the_cut"] = late_trips
    print(f"\ncontrol room cut: {json.dumps(figures)}")


@pytest.fixture(scope="module")
def anchorages_killed(tmp_path_factory: pytest.TempPathFactory) -> PartitionRun:
    root = tmp_path_factory.mktemp("anchorages_killed")
    with hosts_or_skip(list(PLACES)) as net:
        run = _run(net, root, "anchorages", kill=True)
        assert not net.pids("anchorages")  # all gone
    return run


def test_with_every_process_of_the_anchorages_killed_the_rams_go_to_neutral(
    anchorages_killed: PartitionRun,
) -> None:
    """SIGKILL to every process of the anchorages (the four tendons and the supervisor) mid-run:
    the plant loses each tendon within its liveliness lease (+ margin) and goes on; each ram's
    guard holds (ram_hold_s), then takes it along its raised cosine to exactly 0, within the
    velocity limit, and keeps it there to the end: from then on the deck is the uncontrolled
    deck (its motion over the run's last 10 s within a factor of the uncontrolled deck's of the
    same seed, bridge-sim's, over the same samples). The recorder in the control room has every
    deck sample to the end, and the report lists the four lost tendons."""
    from bridge_monitor import report_data
    from bridge_plant.bridge import load_bridge
    from bridge_plant.modal import ROW_Z
    from bridge_plant.sensors import SensorNoiseConfig
    from bridge_plant.simulator import run_simulation

    run = anchorages_killed
    rec, steps = run.record, run.record["steps"]
    assert rec["exit_code"] == 0 and run.stopped["deck"] == 0, run.stopped
    assert run.stopped["anchorages"] == -signal.SIGKILL and run.stopped["control_room"] == 0
    hold, ramp = 0.5, 2.0  # the plant's ram_hold_s and ram_neutral_ramp_s (defaults)
    figures: dict[str, Any] = {}
    for c in CABLES:
        after = [(t - run.down_at, k, r[c]) for t, k, r in steps if t >= run.down_at]
        lost, k_lost = next((t, k) for t, k, (_s, _m, alive, _a) in after if alive is False)
        assert lost <= COMMAND_LEASE_S + DETECT_MARGIN_S, (c, lost)
        # the guard held from the first step without a fresh command (max_command_age_s after
        # the last), or from the loss: hold, then the ramp, counted in the plant's samples
        modes = [m for t, _k, (_s, m, *_) in after if t >= lost]
        assert modes[0] == "hold" and "neutral" in modes and set(modes) == {"hold", "neutral"}
        at_zero, k_zero = next(
            (t, k) for t, k, (s, m, *_) in after if t > lost and m == "neutral" and s == 0.0
        )
        assert k_zero - k_lost <= round((hold + ramp) * 100) + 1, (c, k_lost, k_zero)
        assert all(s == 0.0 for t, _k, (s, *_) in after if t >= at_zero), c  # and stays there
        rams = [r[c][0] for _t, _k, r in steps]
        assert max(abs(b - a) for a, b in zip(rams, rams[1:], strict=False)) <= rec[
            "max_step_m"
        ][c]  # fmt: skip
        figures[c] = {"lost_s": round(lost, 3), "ram_at_neutral_s": round(at_zero, 3)}
    assert sorted(c for _t, c in rec["lost"]) == sorted(CABLES), rec["lost"]
    # the control room recorded on: every deck sample from its first to the plant's end
    topics = read_bag(run.bag)
    deck = {_k(m): m for _t, m in topics[contract.DECK_TOPIC]}
    last = steps[-1][1]
    assert sorted(deck) == list(range(min(deck), max(deck) + 1)), "a gap in the deck samples"
    assert max(deck) >= last, (max(deck), last)  # to the plant's end
    # the deck of the run's last 10 s against the uncontrolled deck's, same seed and sensors
    scenario = load_scenario(str(SCENARIO))
    plant = next(n for n in scenario.nodes if n.name == "plant").parameters
    _res, sim = run_simulation(
        load_bridge("flexible"), float(plant["wind_mps"]), last / 100.0, seed=int(plant["seed"]),
        rate_hz=100.0, sensor_noise=SensorNoiseConfig.preset(str(plant["sensor_noise"])),
        record=True,
    )  # fmt: skip
    assert sim is not None
    window = range(last - 1000, last)
    z_graph = [0.5 * (deck[k].z_left_m + deck[k].z_right_m) for k in window]
    z_free = [0.5 * float(sim["y"][k - 1][ROW_Z].sum()) for k in window]
    ratio = _rms(z_graph) / _rms(z_free)
    figures["deck_rms_last_10s_over_uncontrolled"] = round(ratio, 3)
    assert 0.5 <= ratio <= 1.5, figures
    events = report_data.run_events(report_data.read_bag(run.bag))
    listed = " ".join(events["tendons_lost"])
    assert all(f"{c} at t=" in listed for c in CABLES), events["tendons_lost"]
    print(f"\nanchorages killed: {json.dumps(figures)}")


def _rms(values: list[float]) -> float:
    """Root mean square about the mean."""
    mean = sum(values) / len(values)
    return (sum((v - mean) ** 2 for v in values) / len(values)) ** 0.5
