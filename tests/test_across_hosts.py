"""The graph across three hosts (network namespaces on one machine, tests/support/netns.py):
the lockstep plant on "deck", the four tendons and the supervisor on "anchorages", the monitor
and the recorder on "control_room", each host's processes with the shipped UDP profile
(bridge_bringup/config/fastdds_udp.xml: UDPv4 only, no shared memory) and discovery by multicast
on the hosts' subnet (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET), as DEPLOYMENT.md tells a deployment.

One run (tests/fixtures/across_hosts.yaml: 6 s of simulated time at 100 Hz) serves four tests:

- the bag the control room recorded holds, topic by topic, the very bytes of the in-process
  simulator's run written as a bag (bridge_bringup.sim_bag): the plant's samples and clock, the
  tendons' commands and laws, and the monitor's statuses (but for the one at the run's very end,
  which the node never reaches), bit for bit (each payload padded to 4 bytes as Fast DDS pads
  it); so the plant applied exactly the simulator's commands. /diagnostics, with wall-clock
  figures, is left out;
- each host's link carried at least the serialized bytes of the messages that had to cross it,
  each with its RTPS DATA header (count x size from the bag; the counters count Ethernet frames,
  so the other headers, discovery and acknowledgements come on top);
- no process of the graph mapped or held a Fast DDS shared-memory file (sampled through the run),
  while a participant with the built-in transports, the control, did;
- the namespaces, links and bridge are gone afterwards.

Then the realtime graph across the same hosts (tests/support/realtime_hosts.py on
tests/fixtures/realtime_hosts.yaml: the plant at 200 Hz for 20 s on the wall clock, the tendons
and the supervisor on the wall clock, so nothing on the anchorages takes /clock), a UDP
ping-pong between the deck and the anchorages beside it; one run serves three tests:

- every deck sample from the recorder's first to the plant's last is in the bag, and each
  host's link carried at least the messages that had to cross it;
- the rams followed their tendons: every position the plant's guards applied while following
  is a command the tendon sent (as the control room recorded it), or a step of a slew toward
  one at the velocity limit, and every ram moved;
- the latency figures are there and finite: the plant's last /diagnostics in the bag carries
  its command-age percentiles (within the range of the ages the plant measured), the
  sensor-to-ram latency of the steady state and the ping-pong's round trips
  (tests/support/latency.py), and their ratios. No timing bound is asserted: the figures and
  their goals are tests/benchmarks/bench_across_hosts.py's (BENCHMARKS.md).

Then, on a network that drops multicast, discovery works with ROS_STATIC_PEERS only; and where
the kernel refuses network namespaces (no CAP_NET_ADMIN) the tests are skipped, with the reason
in one line.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import select
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message

from bridge_bringup import fastdds
from bridge_bringup.scenario import load_scenario
from bridge_graph import contract
from bridge_graph.contract import CABLES, command_topic, law_topic, sample_index, time_ns
from bridge_msgs.msg import DeckState, TendonCommand
from support.diagnostics import last_diagnostics
from support.fastdds_shm import cleanup_shm, shm_files, shm_names
from support.graph_digests import bag_digests, topic_payloads
from support.host_graph import group_argv, start_logged, stop
from support.latency import latency_figures, ratios, rtt_figures
from support.netns import NETNS_PREFIX, LinkBytes, Network, hosts_or_skip, list_netns
from support.realtime_hosts import (
    RealtimeRun,
    graph_environment,
    plant_rate_hz,
    realtime_scenario,
    run_realtime,
)
from support.simulated_scenario import simulate

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "tests" / "fixtures" / "across_hosts.yaml"
#: Which host runs which of the scenario's nodes.
PLACES = {
    "deck": ["plant"],
    "anchorages": ["supervisor", *(f"tendon_{c}" for c in CABLES)],
    "control_room": ["monitor"],
}
#: What each host publishes of the topics the others need (the plant's samples; the tendons'
#: commands and laws), and who needs them.
DECK_TOPICS = [
    contract.CLOCK_TOPIC,
    *map(contract.anchorage_topic, CABLES),
    contract.DECK_TOPIC,
    contract.WIND_TOPIC,
]
TENDON_TOPICS = [*map(command_topic, CABLES), *map(law_topic, CABLES)]
#: What the anchorages subscribe to of the plant's topics (the supervisor takes the wind; the
#: nodes on simulated time, /clock).
ANCHORAGES_NEED = [
    contract.CLOCK_TOPIC,
    *map(contract.anchorage_topic, CABLES),
    contract.WIND_TOPIC,
]
#: How long a host may take to start, the plant's run to end, a node group to stop, s.
START_TIMEOUT_S, RUN_TIMEOUT_S, STOP_TIMEOUT_S = 60.0, 120.0, 20.0
#: After the plant's end, how long the control room has to take the last samples, s.
SETTLE_S = 1.5
#: Bytes of the RTPS DATA submessage around each sample, before its serialized payload.
DATA_HEADER_BYTES = 24


@dataclass
class CrossRun:
    """What the run across the hosts left: bags, byte counts, shared-memory files, timings."""

    bag: Path
    sim_bag: Path
    link_bytes: dict[str, LinkBytes]
    shm: dict[str, set[str]]
    pids: dict[str, set[int]]
    timings_s: dict[str, float]
    leftovers: set[str]
    logs: Path
    plant_code: int | None = None
    stopped: dict[str, int | None] = field(default_factory=dict)
    shm_control: set[str] = field(default_factory=set)
    samples: int = 0  # what the simulator ran: samples 0 .. samples - 1
    udp: dict[str, dict[str, int]] = field(default_factory=dict)  # each host's /proc/net/snmp


def _stop(procs: list[subprocess.Popen[str]]) -> list[int | None]:
    """host_graph.stop with STOP_TIMEOUT_S: exit codes (None: killed)."""
    return stop(procs, STOP_TIMEOUT_S)


def _run_graph(net: Network, root: Path) -> CrossRun:
    scenario = load_scenario(str(SCENARIO))
    spec = {n.name: n for n in scenario.nodes}
    base = {k: v for k, v in os.environ.items() if k != "ROS_STATIC_PEERS"}
    base.update(PYTHONUNBUFFERED="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env = fastdds.udp_environment(base=base)
    logs = root / "logs"
    logs.mkdir()
    bag = root / "bag"
    plant = spec["plant"]
    argv = group_argv(spec, PLACES["anchorages"], root, bag)
    argv["deck"] = ["ros2", "run", plant.package, plant.executable, *plant.ros_args()]
    procs: dict[str, subprocess.Popen[str]] = {}
    shm: dict[str, set[str]] = {h: set() for h in PLACES}
    pids: dict[str, set[int]] = {h: set() for h in PLACES}
    t0 = time.monotonic()
    timings: dict[str, float] = {}

    def sample() -> None:
        for host in PLACES:
            for pid in net.pids(host):
                pids[host].add(pid)
                with contextlib.suppress(OSError):  # it ended meanwhile
                    shm[host] |= shm_files(pid)

    before = {h: net.link_bytes(h) for h in PLACES}
    run = CrossRun(bag, root / "sim_bag", {}, shm, pids, timings, set(), logs)
    try:
        # all at once: the plant's first sample waits for the tendons and for the control
        # room's recorder and monitor (startup_wait_for), so that the bag has it
        for host in PLACES:
            procs[host] = start_logged(net, host, argv[host], env, logs / f"{host}.log")
        deadline = time.monotonic() + RUN_TIMEOUT_S
        while procs["deck"].poll() is None and time.monotonic() < deadline:
            sample()
            time.sleep(0.5)
        run.plant_code = procs["deck"].poll()
        timings["plant_ended"] = round(time.monotonic() - t0, 2)
        sample()
        time.sleep(SETTLE_S)
        groups = ["anchorages", "control_room"]
        run.stopped = dict(zip(groups, _stop([procs[h] for h in groups]), strict=True))
        timings["stopped"] = round(time.monotonic() - t0, 2)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    run.link_bytes = {h: net.link_bytes(h) - before[h] for h in PLACES}
    run.udp = {h: net.udp_counters(h) for h in PLACES}
    return run


def _shm_control(net: Network, env: dict[str, str]) -> set[str]:
    """The Fast DDS /dev/shm files of a participant with the built-in transports (shared memory
    and UDP) in "deck", before the graph starts: the positive control of the shared-memory
    check (the files are there, where every namespace of the machine sees them)."""
    code = (
        "import rclpy, time\nrclpy.init()\nnode = rclpy.create_node('shm_control')\n"
        "print('ready', flush=True)\ntry:\n    time.sleep(60)\nexcept KeyboardInterrupt:\n"
        "    pass\n"
    )
    base = {k: v for k, v in env.items() if k != "FASTRTPS_DEFAULT_PROFILES_FILE"}
    proc = net.popen(
        "deck", [sys.executable, "-c", code], base, stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], START_TIMEOUT_S)
        assert ready and proc.stdout.readline().strip() == "ready", "the control did not start"
        return shm_files(proc.pid)
    finally:
        _stop([proc])  # (rclpy's SIGINT handler: the participant removes its files)


@pytest.fixture(scope="module")
def cross_run(tmp_path_factory: pytest.TempPathFactory) -> CrossRun:
    root = tmp_path_factory.mktemp("across_hosts")
    shm_before = shm_names()
    t = time.monotonic()
    try:
        with hosts_or_skip(list(PLACES)) as net:
            control = _shm_control(net, fastdds.udp_environment())
            run = _run_graph(net, root)
        run.leftovers = net.netns_names() | net.links_present()
    finally:
        cleanup_shm(shm_before)  # the control's files (it was killed)
    run.shm_control = control
    run.timings_s["total_s"] = round(time.monotonic() - t, 2)
    run.samples = simulate(SCENARIO, run.sim_bag)
    counts = {
        "link_bytes": {h: vars(b) for h, b in run.link_bytes.items()},
        "lower_bounds": {h: vars(b) for h, b in lower_bounds(payload_bytes(run.bag)).items()},
        "udp_receive_buffer_errors": {h: u["RcvbufErrors"] for h, u in run.udp.items()},
        "t": run.timings_s,
    }
    (root / "counts.json").write_text(json.dumps(counts, indent=1))
    print(f"\nacross hosts: {json.dumps(counts)}")
    return run


def payload_bytes(bag: Path) -> dict[str, int]:
    """Per topic, the bytes of the bag's serialized (CDR) messages, each with the 24 bytes of
    the RTPS DATA submessage header that carries it on the wire (submessage header, flags,
    reader and writer ids, sequence number: RTPS 2.x, 8.3.7.2)."""
    sizes: dict[str, int] = {}
    for path in sorted(bag.glob("*.mcap")):
        with path.open("rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages():
                size = DATA_HEADER_BYTES + len(message.data)
                sizes[channel.topic] = sizes.get(channel.topic, 0) + size
    return sizes


def lower_bounds(
    sizes: dict[str, int], anchorages_need: list[str] = ANCHORAGES_NEED
) -> dict[str, LinkBytes]:
    """The least each host's link must carry, bytes: the messages that had to cross it, each
    counted once per host that subscribes to it, as payload_bytes counts them (no RTPS
    message, UDP, IP or Ethernet header, no discovery, heartbeat or acknowledgement);
    `anchorages_need`: what the anchorages subscribe to of the deck's topics."""
    deck = sum(sizes[t] for t in DECK_TOPICS)  # to the control room's recorder
    to_tendons = sum(sizes[t] for t in anchorages_need)  # samples (clock), wind
    commands = sum(sizes[command_topic(c)] for c in CABLES)  # to the plant and the recorder
    laws = sum(sizes[law_topic(c)] for c in CABLES)  # to the recorder
    return {
        "deck": LinkBytes(sent=deck + to_tendons, received=commands),
        "anchorages": LinkBytes(sent=2 * commands + laws, received=to_tendons),
        "control_room": LinkBytes(sent=0, received=deck + commands + laws),
    }


def test_the_graph_across_hosts_equals_the_in_process_simulator_bit_for_bit(
    cross_run: CrossRun,
) -> None:
    assert cross_run.plant_code == 0, f"the plant ended with {cross_run.plant_code}; see logs"
    assert cross_run.stopped == {"anchorages": 0, "control_room": 0}, cross_run.stopped
    got, expected = bag_digests(cross_run.bag, align=4), bag_digests(cross_run.sim_bag, align=4)
    topics = [*DECK_TOPICS, *TENDON_TOPICS]
    left_out = {contract.DIAGNOSTICS_TOPIC, contract.MONITOR_STATUS_TOPIC}
    assert sorted(topics) == sorted(t for t in expected if t not in left_out)
    n = cross_run.samples  # 0 .. n - 1, each answered by the four tendons
    assert n > 500 and all(expected[t]["count"] == n for t in topics if "/law" not in t)
    differ = {t: (expected[t]["count"], got.get(t, {}).get("count")) for t in topics
              if got.get(t) != expected[t]}  # fmt: skip
    assert not differ, f"topics that differ (simulator's count, recorded count): {differ}"
    # the monitor's statuses too, but for the last three: the node applies a sample once a deck
    # sample reorder_lag_s (2 s here) newer is in, so the statuses of the run's last 2 s and the
    # one at its end never come (with the default 0.1 s a command that reached the loaded
    # control room later than that was applied out of order, and the first status differed:
    # once in three CI runs)
    status = contract.MONITOR_STATUS_TOPIC
    recorded = topic_payloads(cross_run.bag, status, align=4)
    simulated = topic_payloads(cross_run.sim_bag, status, align=4)
    assert len(recorded) >= 3 and recorded == simulated[: len(recorded)], (
        len(recorded), len(simulated),
    )  # fmt: skip
    assert len(recorded) >= len(simulated) - 3


def test_the_samples_crossed_every_link(cross_run: CrossRun) -> None:
    bounds = lower_bounds(payload_bytes(cross_run.bag))
    for host, least in bounds.items():
        got = cross_run.link_bytes[host]
        assert got.sent >= least.sent and got.received >= least.received, (host, got, least)
    assert min(b.received for b in bounds.values()) > 100_000  # real traffic, not discovery


def test_no_process_of_the_graph_used_shared_memory(cross_run: CrossRun) -> None:
    assert cross_run.shm_control, "the control (built-in transports) made no shared memory"
    for host, pids in cross_run.pids.items():
        assert pids, f"no process was seen on {host}"
        assert not cross_run.shm[host], (host, cross_run.shm[host])


def test_the_namespaces_are_removed_afterwards(cross_run: CrossRun) -> None:
    assert not cross_run.leftovers, cross_run.leftovers
    assert not [n for n in list_netns() if n.endswith(f"p{os.getpid()}")]


#: The realtime graph's rate (tests/fixtures/realtime_hosts.yaml), Hz.
REALTIME_HZ = plant_rate_hz(realtime_scenario())
#: What the anchorages take of the deck's topics in realtime (the tendons and the supervisor on
#: the wall clock: no /clock).
REALTIME_ANCHORAGES_NEED = [*map(contract.anchorage_topic, CABLES), contract.WIND_TOPIC]


@pytest.fixture(scope="module")
def realtime_run(tmp_path_factory: pytest.TempPathFactory) -> RealtimeRun:
    root = tmp_path_factory.mktemp("realtime_hosts")
    with hosts_or_skip(list(PLACES)) as net:
        env = fastdds.udp_environment(base=graph_environment())
        run = run_realtime(net, root, realtime_scenario(), env)
    figures = latency_figures(run.record, REALTIME_HZ)
    shown = {
        "latency_us": figures["latency"], "missed_steps": figures["missed_steps"],
        "udp_beside_us": rtt_figures(run.ping, since=figures["since"]), "cpu_s": run.cpu_s,
        "waited_for_a_cpu_s": run.waited_s,
        "link_bytes": {h: vars(b) for h, b in run.link_bytes.items()}, "t": run.timings_s,
        "udp_receive_buffer_errors": run.udp_errors,
    }  # fmt: skip
    print(f"\nrealtime across hosts: {json.dumps(shown)}")
    return run


def _commands(bag: Path) -> dict[str, list[TendonCommand]]:
    """The bag's tendon commands, per cable."""
    return {
        c: [deserialize_message(m, TendonCommand) for m in topic_payloads(bag, command_topic(c))]
        for c in CABLES
    }


def test_realtime_across_hosts_the_samples_crossed_the_links(realtime_run: RealtimeRun) -> None:
    rec = realtime_run.record
    assert rec["exit_code"] == 0, f"the plant ended with {rec['exit_code']}; see the logs"
    assert realtime_run.stopped == {"deck": 0, "anchorages": 0, "control_room": 0}
    duration = float(realtime_scenario().duration_s)
    last = rec["steps"][-1][1] + 1  # the sample the last step made
    assert last == round(duration * REALTIME_HZ)  # every tick a step (0 .. last - 1)
    deck = [
        deserialize_message(m, DeckState)
        for m in topic_payloads(realtime_run.bag, contract.DECK_TOPIC)
    ]
    ks = [sample_index(time_ns(m.header.stamp), REALTIME_HZ) for m in deck]
    assert ks and ks == list(range(ks[0], last + 1)), "a gap in the deck samples"
    bounds = lower_bounds(payload_bytes(realtime_run.bag), REALTIME_ANCHORAGES_NEED)
    for host, least in bounds.items():
        got = realtime_run.link_bytes[host]
        assert got.sent >= least.sent and got.received >= least.received, (host, got, least)
    assert min(b.received for b in bounds.values()) > 100_000  # real traffic, not discovery


def test_realtime_across_hosts_the_rams_follow_their_tendons(realtime_run: RealtimeRun) -> None:
    """While its guard follows a live tendon, a ram's position is, at every step, a command its
    tendon sent (bit for bit), or one step of a slew toward one at the velocity limit."""
    rec = realtime_run.record
    commands = _commands(realtime_run.bag)
    nominal = {c: m / (1 + 1e-6) for c, m in rec["max_step_m"].items()}  # the slew's step
    for c in CABLES:
        sent = {m.ram_displacement_m for m in commands[c]}
        following = [r[c][0] for _t, _k, r in rec["steps"] if r[c][1] == "follow" and r[c][2]]
        first = next((i for i, x in enumerate(following) if x in sent), None)
        assert first is not None, f"{c}: the ram never took a command its tendon sent"
        applied = following[first:]
        assert max(map(abs, applied)) > 1e-4, f"{c}: the ram did not move"
        odd = [
            (i, b)
            for i, (a, b) in enumerate(zip(applied, applied[1:], strict=False), 1)
            if b not in sent and not math.isclose(abs(b - a), nominal[c], rel_tol=1e-9)
        ]
        assert not odd, (c, len(odd), len(applied), odd[:5])


def test_realtime_across_hosts_the_latency_figures_are_there_and_finite(
    realtime_run: RealtimeRun,
) -> None:
    rec = realtime_run.record
    diag = last_diagnostics(realtime_run.bag)["bridge_plant: plant"]
    p50, p99, top = (float(diag[f"command_age_{q}_ms"]) for q in ("p50", "p99", "max"))
    assert all(map(math.isfinite, (p50, p99, top))) and 0 < p50 <= p99 <= top, diag
    assert int(diag["missed_steps"]) >= 0
    # the same measurement as the plant's record of every age (the last diagnostics in the bag
    # may come before the last ages)
    ages_ms = [1e3 * a for _t, a in rec["ages"]]
    assert min(ages_ms) - 1e-3 <= p50 and top <= max(ages_ms) + 1e-3, (diag, max(ages_ms))
    assert len(ages_ms) <= len(CABLES) * (len(rec["steps"]) + 1)  # one a cable and sample
    fig = latency_figures(rec, REALTIME_HZ)
    lat = fig["latency"]
    assert lat["n"] > 0 and fig["steps"] > 0, fig
    assert all(math.isfinite(lat[q]) and lat[q] > 0 for q in ("p50_us", "p99_us", "max_us"))
    assert fig["missed_steps"] == rec["missed_steps"] - fig["missed_before"] >= 0
    rtt = rtt_figures(realtime_run.ping, since=fig["since"])
    assert rtt["n"] > 0 and all(math.isfinite(rtt[q]) and rtt[q] > 0 for q in ("p50_us", "p99_us"))
    assert all(map(math.isfinite, ratios(lat, rtt).values()))


@pytest.mark.parametrize("dropped", ["net_admin", "net_admin,sys_admin"])
def test_where_namespaces_are_refused_the_tests_are_skipped_with_the_reason(
    dropped: str, tmp_path: Path
) -> None:
    """This module's other tests, run where root lacks CAP_NET_ADMIN (and CAP_SYS_ADMIN): the
    capabilities dropped from the bounding set, as in a container without them. Without
    CAP_NET_ADMIN `ip netns add` still works (it needs CAP_SYS_ADMIN) and the bridge is refused;
    the namespace made is removed."""
    before = set(list_netns())
    bounding = ",".join("-" + c for c in dropped.split(","))
    cmd = ["setpriv", f"--bounding-set={bounding}", "--", sys.executable, "-m", "pytest",
           __file__, "-q", "-rs", "-p", "no:cacheprovider", f"--basetemp={tmp_path / 'inner'}",
           "-k", "not where_namespaces_are_refused"]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=REPO)
    summary = out.stdout.strip().splitlines()[-1] if out.stdout.strip() else ""
    m = re.fullmatch(r"(\d+) skipped, 2 deselected in [\d.]+s", summary)
    assert out.returncode == 0 and m and int(m[1]) >= 5, out.stdout + out.stderr
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("SKIPPED")]
    assert len(lines) == int(m[1]), lines  # one line per test, each with the reason
    for line in lines:
        assert "network namespaces refused here" in line, line
        assert "Operation not permitted" in line and "CAP_NET_ADMIN" in line, line
    assert not {n for n in set(list_netns()) - before if n.startswith(NETNS_PREFIX)}


def _chatter(net: Network, static_peers: bool, seconds: float) -> int:
    """How many of the deck talker's messages the control room's listener heard in `seconds`
    (both with the UDP profile; each host listing the other in ROS_STATIC_PEERS if asked)."""
    script = str(REPO / "tests" / "support" / "chatter.py")
    deck, room = net.hosts["deck"].address, net.hosts["control_room"].address

    def env(peer: str) -> dict[str, str]:
        base = {k: v for k, v in os.environ.items() if k != "ROS_STATIC_PEERS"}
        return fastdds.udp_environment(base=base, static_peers=[peer] if static_peers else [])

    listen = net.popen("control_room", [sys.executable, script, "listen", str(seconds)],
                       env(deck), stdout=subprocess.PIPE, stdin=subprocess.DEVNULL)  # fmt: skip
    talk = net.popen("deck", [sys.executable, script, "talk", str(seconds)], env(room),
                     stdin=subprocess.DEVNULL)  # fmt: skip
    try:
        out, _ = listen.communicate(timeout=seconds + START_TIMEOUT_S)
        talk.wait(timeout=STOP_TIMEOUT_S)
    finally:
        _stop([listen, talk])
    assert listen.returncode == 0 and out.startswith("heard "), out
    return int(out.split()[1])


def test_where_the_network_drops_multicast_static_peers_find_each_other() -> None:
    """A bridge that forwards no multicast (a switch that drops it): nothing is discovered by
    the default, multicast discovery, and everything with ROS_STATIC_PEERS (SUBNET range)."""
    with hosts_or_skip(["deck", "control_room"]) as net:
        net.block_multicast()
        assert _chatter(net, static_peers=False, seconds=6.0) == 0
        assert _chatter(net, static_peers=True, seconds=6.0) > 20
