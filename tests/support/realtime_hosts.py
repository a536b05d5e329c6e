"""The realtime graph across hosts, with a UDP ping-pong beside it over the same links: what
tests/test_across_hosts.py's realtime tests and tests/benchmarks/bench_across_hosts.py run.

The graph of tests/fixtures/realtime_hosts.yaml (`realtime_scenario` changes its duration):
the realtime plant on "deck" (tests/support/recording_plant.py: the plant node run as `ros2 run`
runs it, noting its rams, every command age it measures and its missed ticks), the four
tendons and the supervisor on "anchorages" (one node group on an EventsExecutor), the monitor
and the recorder on "control_room" (one node group), every process with `env`: across network
namespaces (support.netns.Network) the shipped UDP profile, on one machine (host_graph.OneHost)
whatever the caller gives, e.g. the built-in transports (shared memory).

A realtime plant waits for nobody, so the anchorages and the control room start first, and the
plant once their logs say the tendons are active and the monitor has every tendon's law (the
control room has discovered the anchorages). A UDP echo (udp_pingpong.py) runs on "anchorages"
from the start, and from just before the plant to its end "deck" pings it at `ping_hz`, one
round trip in flight, over the same links as the samples and the commands. After the plant's
end (it flushes its last samples to the recorder), the groups are stopped with SIGINT.

Beside them, over the plant's run: each host's process's CPU time and how long its main thread
waited on a run queue for a CPU (/proc), the plant's main thread's state every 10 ms
(ThreadSampler), and across namespaces the links' byte counters and the hosts' UDP
receive-buffer drops.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from bridge_bringup.scenario import Scenario, scenario_from_mapping
from bridge_graph.contract import CABLES
from support.host_graph import OneHost, group_argv, start_logged, stop
from support.netns import LinkBytes, Network

HERE = Path(__file__).resolve().parent
SCENARIO = HERE.parent / "fixtures" / "realtime_hosts.yaml"
RECORDING_PLANT = HERE / "recording_plant.py"
UDP_PINGPONG = HERE / "udp_pingpong.py"
#: Which host runs which of the scenario's nodes.
PLACES = {
    "deck": ["plant"],
    "anchorages": ["supervisor", *(f"tendon_{c}" for c in CABLES)],
    "control_room": ["monitor"],
}
#: The UDP ping-pong's rate beside the graph, Hz (a light load beside the graph's 200 Hz).
PING_HZ = 100.0
#: How long the anchorages and the control room may take to come up, a node group to stop, s.
START_TIMEOUT_S, STOP_TIMEOUT_S = 60.0, 20.0
#: The plant's run may take this many times its duration (a hang beyond it).
RUN_FACTOR = 5.0
#: After the plant's end, how long the control room has to take the last messages, s.
SETTLE_S = 2.0
#: How often progress is reported, s; how often the plant's main thread is looked at, s.
PROGRESS_S, THREAD_SAMPLE_S = 10.0, 0.01


@dataclass
class RealtimeRun:
    """What a realtime run left: the plant's record, the bag, the ping-pong's round trips."""

    record: dict[str, Any]  # recording_plant.py's
    bag: Path
    logs: Path
    ping: dict[str, Any]  # udp_pingpong.py's, from "deck" to "anchorages"
    stopped: dict[str, int | None]  # the groups' exit codes (None: killed), and the deck's
    cpu_s: dict[str, float] = field(default_factory=dict)  # each host's CPU time in the run
    waited_s: dict[str, float] = field(default_factory=dict)  # its main thread's for a CPU
    plant_thread: list[tuple[float, str, str]] = field(default_factory=list)  # ThreadSampler's
    link_bytes: dict[str, LinkBytes] = field(default_factory=dict)  # across hosts only
    udp_errors: dict[str, int] = field(default_factory=dict)  # RcvbufErrors added, per host
    timings_s: dict[str, float] = field(default_factory=dict)


def realtime_scenario(duration_s: float | None = None) -> Scenario:
    """tests/fixtures/realtime_hosts.yaml, with another duration (s) if given."""
    data = yaml.safe_load(SCENARIO.read_text())
    if duration_s is not None:
        data["duration_s"] = duration_s
    return scenario_from_mapping(data, SCENARIO)


def plant_rate_hz(scenario: Scenario) -> float:
    """The rate of the scenario's plant, Hz."""
    return float(next(n for n in scenario.nodes if n.name == "plant").parameters["rate_hz"])


def graph_environment(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """`base` (default os.environ) without ROS_STATIC_PEERS, unbuffered, BLAS on one thread."""
    env = {
        k: v for k, v in (os.environ if base is None else base).items() if k != "ROS_STATIC_PEERS"
    }
    env.update(PYTHONUNBUFFERED="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    return env


def cpu_s(pid: int) -> tuple[float, float] | None:
    """The CPU time (user + system, s) a process (all its threads) has used so far, and how
    long its main thread has waited on a run queue for a CPU (s, /proc/PID/schedstat); None if
    it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        waited_ns = int(Path(f"/proc/{pid}/schedstat").read_text().split()[1])
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK"), waited_ns * 1e-9


class ThreadSampler:
    """A thread's scheduling state and where in the kernel it sleeps, every `period_s` while
    it lives (from /proc/PID/stat and /proc/PID/wchan): `samples` of (time.monotonic() s,
    state, wchan), state R (running, or runnable and waiting for a CPU) with wchan "0", S
    (asleep in the kernel function wchan names: do_epoll_wait, futex_do_wait,
    sock_alloc_send_pskb for a full socket send buffer, ...), D (uninterruptible)."""

    def __init__(self, pid: int, period_s: float = THREAD_SAMPLE_S) -> None:
        self.samples: list[tuple[float, str, str]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(pid, period_s), daemon=True)
        self._thread.start()

    def _run(self, pid: int, period_s: float) -> None:
        stat, wchan = Path(f"/proc/{pid}/stat"), Path(f"/proc/{pid}/wchan")
        while not self._stop.wait(period_s):
            try:
                state = stat.read_text().rsplit(")", 1)[1].split()[0]
                where = wchan.read_text().strip() or "0"
            except OSError:  # it ended
                return
            self.samples.append((time.monotonic(), state, where))

    def stop(self) -> list[tuple[float, str, str]]:
        """Stop sampling; the samples."""
        self._stop.set()
        self._thread.join()
        return self.samples


def _up(logs: Path) -> bool:
    """The anchorages' tendons are active and the control room's monitor has their laws."""
    anchorages = (logs / "anchorages.log").read_text(errors="replace")
    room = (logs / "control_room.log").read_text(errors="replace")
    return anchorages.count("-> ACTIVE") >= len(CABLES) and all(
        f"law of {c}:" in room for c in CABLES
    )


def start_echo(
    hosts: Network | OneHost, host: str, env: Mapping[str, str]
) -> tuple[subprocess.Popen[str], int]:
    """The UDP echo on `host`, and its port."""
    proc = hosts.popen(
        host,
        [sys.executable, str(UDP_PINGPONG), "echo"],
        env,
        stdout=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
    )
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], START_TIMEOUT_S)
    line = proc.stdout.readline().split() if ready else []
    if len(line) != 2 or line[0] != "port":
        stop([proc], STOP_TIMEOUT_S)
        raise RuntimeError(f"the UDP echo on {host} did not start ({line})")
    return proc, int(line[1])


def ping_argv(address: str, port: int, out: Path, *options: str) -> list[str]:
    """The command line of udp_pingpong.py's ping to address:port, its results into `out`."""
    return [
        sys.executable,
        str(UDP_PINGPONG),
        "ping",
        address,
        str(port),
        "--out",
        str(out),
        *options,
    ]


def run_realtime(
    hosts: Network | OneHost,
    root: Path,
    scenario: Scenario,
    env: Mapping[str, str],
    ping_hz: float = PING_HZ,
    say: Callable[[str], None] | None = None,
) -> RealtimeRun:
    """The realtime graph of `scenario` on `hosts` (see the module docstring); `say` gets a
    progress line every PROGRESS_S of the plant's run."""
    spec = {n.name: n for n in scenario.nodes}
    logs = root / "logs"
    logs.mkdir(parents=True)
    bag, record = root / "bag", root / "plant.json"
    argv = group_argv(spec, PLACES["anchorages"], root, bag)
    argv["deck"] = [sys.executable, str(RECORDING_PLANT), str(record), *spec["plant"].ros_args()]
    across = isinstance(hosts, Network)
    links = list(PLACES) if across else []
    before = {h: hosts.link_bytes(h) for h in links} if across else {}
    udp0 = {h: hosts.udp_counters(h)["RcvbufErrors"] for h in links} if across else {}
    procs: dict[str, subprocess.Popen[str]] = {}
    stopped: dict[str, int | None] = {}
    timings: dict[str, float] = {}
    t0 = time.monotonic()
    ping_out = root / "ping.json"
    echo, port = start_echo(hosts, "anchorages", env)
    pinger: subprocess.Popen[str] | None = None
    try:
        for host in ("anchorages", "control_room"):
            procs[host] = start_logged(hosts, host, argv[host], env, logs / f"{host}.log")
        deadline = time.monotonic() + START_TIMEOUT_S
        while not _up(logs):
            for host, proc in procs.items():
                if proc.poll() is not None:
                    raise RuntimeError(f"{host} ended with {proc.returncode}; see {logs}")
            if time.monotonic() > deadline:
                raise RuntimeError(
                    f"the anchorages and the control room not up in "
                    f"{START_TIMEOUT_S:g} s; see {logs}"
                )
            time.sleep(0.2)
        timings["groups_up"] = round(time.monotonic() - t0, 2)
        address = hosts.hosts["anchorages"].address
        pinger = hosts.popen(
            "deck",
            ping_argv(address, port, ping_out, "--rate", str(ping_hz)),
            env,
            stdin=subprocess.DEVNULL,
        )
        procs["deck"] = start_logged(hosts, "deck", argv["deck"], env, logs / "deck.log")
        started = time.monotonic()
        # (`ip netns exec` execs the command: the process is the plant's, its pid the main
        # thread's, which runs the executor: the timer's ticks, the publishes, the commands)
        sampler = ThreadSampler(procs["deck"].pid)
        # the plant's run with its skipped ticks (on a busy machine it may take several times
        # its duration: a skipped tick is no sample), its start and its flush
        timeout = RUN_FACTOR * scenario.duration_s + START_TIMEOUT_S
        last_say, last_bytes = started, before.get("deck")
        cpu0 = {h: cpu_s(p.pid) or (0.0, 0.0) for h, p in procs.items() if h != "deck"}
        cpu: dict[str, tuple[float, float]] = {}
        while procs["deck"].poll() is None and time.monotonic() - started < timeout:
            time.sleep(0.2)
            for host, proc in procs.items():  # the last sample before the plant ends
                cpu[host] = cpu_s(proc.pid) or cpu.get(host, (0.0, 0.0))
            now = time.monotonic()
            if say is not None and now - last_say >= PROGRESS_S:
                line = f"plant running {now - started:.0f} s of {scenario.duration_s:g} s"
                if across and last_bytes is not None:
                    got = hosts.link_bytes("deck")
                    rate = 8e-6 * (got.sent - last_bytes.sent) / (now - last_say)
                    line += f", deck's link out {rate:.2f} Mbit/s"
                    last_bytes = got
                alive = (logs / "deck.log").read_text(errors="replace").count(": alive")
                say(f"{line}, tendons seen alive {min(alive, len(CABLES))}/{len(CABLES)}")
                last_say = now
        timings["plant_s"] = round(time.monotonic() - started, 2)
        plant_thread = sampler.stop()
        zero = (0.0, 0.0)
        cpu_run = {h: round(c[0] - cpu0.get(h, zero)[0], 2) for h, c in cpu.items()}
        waited = {h: round(c[1] - cpu0.get(h, zero)[1], 2) for h, c in cpu.items()}
        stopped["deck"] = procs["deck"].poll()
        if stopped["deck"] is None:
            raise RuntimeError(f"the plant did not end within {timeout:g} s; see {logs}")
        stop([pinger], STOP_TIMEOUT_S)
        time.sleep(SETTLE_S)
        groups = ["anchorages", "control_room"]
        stopped.update(zip(groups, stop([procs[h] for h in groups], STOP_TIMEOUT_S), strict=True))
    finally:
        leftover = [p for p in (*procs.values(), pinger, echo) if p is not None]
        stop(leftover, STOP_TIMEOUT_S)  # (nothing to do for those that ended)
    timings["total_s"] = round(time.monotonic() - t0, 2)
    run = RealtimeRun(
        json.loads(record.read_text()),
        bag,
        logs,
        json.loads(ping_out.read_text()),
        stopped,
        cpu_run,
        waited,
        plant_thread,
        timings_s=timings,
    )
    if across:
        run.link_bytes = {h: hosts.link_bytes(h) - before[h] for h in links}
        run.udp_errors = {h: hosts.udp_counters(h)["RcvbufErrors"] - udp0[h] for h in links}
    with contextlib.suppress(OSError):
        (root / "timings.json").write_text(json.dumps(timings))
    return run
