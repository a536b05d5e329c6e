#!/usr/bin/env python3
"""The realtime graph at 200 Hz across three hosts, against ping-pongs over the same links: a
script, not a test (results: BENCHMARKS.md, "Across hosts, realtime 200 Hz").

    source ros_ws/activate
    python tests/benchmarks/bench_across_hosts.py                # 60 s per graph, about 3.5 min
    python tests/benchmarks/bench_across_hosts.py --duration 20 --no-one-host --json OUT.json

Needs root (network namespaces: CAP_SYS_ADMIN and CAP_NET_ADMIN); where they are refused it
says so in one line and exits 2. Two configurations, one after the other in the same run:

1. across hosts: three network namespaces on this machine, "deck", "anchorages" and
   "control_room", joined by veth links on a Linux bridge (tests/support/netns.py), every
   process with the shipped UDP profile (UDPv4 only, no shared memory) and SUBNET discovery,
   as DEPLOYMENT.md tells a deployment;
2. one host (unless --no-one-host): the same processes without namespaces, with Fast DDS's
   built-in transports (shared memory between the processes) and LOCALHOST discovery.

In each, in this order:

- a UDP ping-pong (plain Python sockets, tests/support/udp_pingpong.py), deck -> anchorages and
  back, `--pings` round trips back to back (one in flight, 128-byte datagrams), the links idle;
- a DDS ping-pong over the same way (rclpy, bench_graph.py's ping and pong roles: an
  AnchorageState out, a TendonCommand back, the graph's reliable QoS), the deck's side on a
  single-threaded executor as the plant, the anchorages' on an EventsExecutor as the tendons'
  node group, `--pings` round trips, idle;
- the realtime graph (tests/support/realtime_hosts.py on tests/fixtures/realtime_hosts.yaml:
  Bridge 2 at 40 m/s, the realtime plant at 200 Hz, the four tendons with the main job's law
  active from the start, the supervisor, the monitor, the recorder) for `--duration` s, with the
  UDP ping-pong going on beside it at `--ping-hz` over the same links.

Sensor-to-ram latency is the plant's own measurement, its command age (the figure behind
command_age_*_ms on its /diagnostics; tests/support/latency.py says what it spans), every one
of the run from `--warm-s` after the loop closed (the first step with all four tendons alive);
missed ticks are the plant's (timer ticks skipped because a tick came more than one period
late). Ratios: its p50 and p99 over each ping-pong's, of the same configuration and run (the
ping-pong beside the graph over the same steady state). Beside them the plant's last
/diagnostics as the control room recorded it (p50 and p99 of the last 10 s, max of the run),
each host's CPU time over the plant's run (per plant step too) and how long its main thread
waited for a CPU, where the plant's main thread was (running or waiting for a CPU, or asleep in
which kernel function) during its steps longer than two periods and during the others, what the
deck's link carried per step, and the datagrams the kernel dropped for full receive buffers
(RcvbufErrors). On this machine the three "hosts" share its cores: a real host has its own.

Isolation: a ROS_DOMAIN_ID of its own (the test sessions' lock files); the namespaces are
removed at the end, also on an error or Ctrl-C; every process started is stopped.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parents[1]))  # tests/, for support
sys.path.insert(0, str(HERE.parent))
from bench_graph import load, machine, machine_line, report  # noqa: E402

from bridge_bringup import fastdds  # noqa: E402
from support.diagnostics import last_diagnostics  # noqa: E402
from support.host_graph import OneHost, stop  # noqa: E402
from support.latency import (  # noqa: E402
    WARM_S,
    latency_figures,
    ratios,
    rtt_figures,
    thread_states,
)
from support.netns import NetnsRefusedError, Network  # noqa: E402
from support.realtime_hosts import (  # noqa: E402
    PING_HZ,
    PLACES,
    graph_environment,
    ping_argv,
    plant_rate_hz,
    realtime_scenario,
    run_realtime,
    start_echo,
)
from support.ros_domain import claim_domain  # noqa: E402

BENCH_GRAPH = HERE.parent / "bench_graph.py"
#: The plant's diagnostic status name (bridge_plant.plant_status.PLANT_STATUS_NAME).
PLANT_STATUS = "bridge_plant: plant"
#: The configurations: their labels.
LABELS = {"across": "across hosts (veth, UDP profile)", "one_host": "one host (shared memory)"}
#: A step longer than this many periods is a long one (the plant's main thread's state during
#: those is shown beside its state during the others).
LONG_STEPS = 2.0
#: How long a ping-pong may take, s.
PING_TIMEOUT_S = 300.0


def say(text: str) -> None:
    print(f"[bench] {time.strftime('%H:%M:%S')} {text}", file=sys.stderr, flush=True)


def udp_pingpong(hosts: Network | OneHost, env: Mapping[str, str], n: int, out: Path) -> dict:
    """`n` UDP round trips deck -> anchorages, back to back."""
    echo, port = start_echo(hosts, "anchorages", env)
    try:
        address = hosts.hosts["anchorages"].address
        ping = hosts.popen(
            "deck", ping_argv(address, port, out, "--count", str(n)), env, stdin=subprocess.DEVNULL
        )
        if ping.wait(timeout=PING_TIMEOUT_S) != 0:
            raise RuntimeError(f"the UDP ping ended with {ping.returncode}")
    finally:
        stop([echo], 10.0)
    return rtt_figures(json.loads(out.read_text()))


def dds_pingpong(hosts: Network | OneHost, env: Mapping[str, str], n: int, log: Path) -> dict:
    """`n` DDS round trips deck (single-threaded executor) -> anchorages (EventsExecutor)."""
    role = [sys.executable, str(BENCH_GRAPH), "--role"]
    with log.open("w") as out:
        pong = hosts.popen(
            "anchorages",
            [*role, "pong", "--executor", "events"],
            env,
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
        )
    try:
        ping = hosts.popen(
            "deck",
            [*role, "ping", "--executor", "single", "--pings", str(n)],
            env,
            stdout=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
        )
        text, _ = ping.communicate(timeout=PING_TIMEOUT_S)
        if ping.returncode != 0 or not text.strip():
            raise RuntimeError(f"the DDS ping ended with {ping.returncode} (pong log {log})")
    finally:
        stop([pong], 10.0)
    return rtt_figures(json.loads(text.strip().splitlines()[-1]))


def measure(
    hosts: Network | OneHost, env: Mapping[str, str], root: Path, args: argparse.Namespace
) -> dict[str, Any]:
    """The ping-pongs and the realtime graph on `hosts` (see the module docstring)."""
    root.mkdir()
    res: dict[str, Any] = {"load_start": load(), "pingpong": {}}

    def guarded(name: str, fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except Exception as exc:  # one failed part must not lose the others' figures
            say(f"{name} failed: {exc!r}")
            return {"error": str(exc)[:200]}

    say(f"UDP ping-pong deck -> anchorages, {args.pings} round trips, idle")
    res["pingpong"]["udp_idle"] = guarded(
        "UDP ping-pong", lambda: udp_pingpong(hosts, env, args.pings, root / "udp_idle.json")
    )
    say(f"DDS ping-pong deck -> anchorages, {args.pings} round trips, idle")
    res["pingpong"]["dds_idle"] = guarded(
        "DDS ping-pong", lambda: dds_pingpong(hosts, env, args.pings, root / "pong.log")
    )
    scenario = realtime_scenario(args.duration)
    rate = plant_rate_hz(scenario)
    say(
        f"realtime graph at {rate:g} Hz for {args.duration:g} s, UDP ping-pong at "
        f"{args.ping_hz:g} Hz beside it"
    )
    try:
        run = run_realtime(hosts, root / "graph", scenario, env, args.ping_hz, say)
    except Exception as exc:
        say(f"the realtime graph failed: {exc!r}")
        res["graph"] = {"error": str(exc)[:200]}
        res["load_end"] = load()
        return res
    fig = latency_figures(run.record, rate, args.warm_s)
    res["pingpong"]["udp_beside"] = rtt_figures(run.ping, since=fig["since"])
    res["graph"] = fig
    res["ratios"] = {
        k: ratios(fig["latency"], p) for k, p in res["pingpong"].items() if "error" not in p
    }
    res["diagnostics"] = last_diagnostics(run.bag).get(PLANT_STATUS, {})
    res["plant_exit"] = run.stopped
    res["plant_s"] = run.timings_s.get("plant_s")
    res["steps_total"] = len(run.record["steps"])
    res["cpu_s"] = run.cpu_s
    res["waited_s"] = run.waited_s
    res["thread_states"] = thread_states(run.record, run.plant_thread, LONG_STEPS / rate)
    res["link_bytes"] = {h: vars(b) for h, b in run.link_bytes.items()}
    res["udp_rcvbuf_errors"] = run.udp_errors
    res["logs"] = str(run.logs)
    res["load_end"] = load()
    return res


def _ms(d: Mapping[str, Any], key: str) -> str:
    v = d.get(key)
    return "n/a" if v is None else f"{v / 1e3:.3f}"


def print_table(r: dict[str, Any], out: Any = sys.stdout) -> None:
    def w(line: str = "") -> None:
        print(line, file=out)

    rate = r["rate_hz"]
    w(machine_line(r["machine"]))
    w(f"load average (1/5/15 min): start {r['load_start']}, end {r['load_end']}")
    for name, c in r["configs"].items():
        w(f"  {LABELS[name]}: load at its start {c['load_start']}, at its end {c['load_end']}")
    w()
    w("ping-pong round trips deck -> anchorages -> deck, ms")
    w("| configuration | ping-pong | n | p50 | p99 | max | lost |")
    w("|---|---|---|---|---|---|---|")
    kinds = {
        "udp_idle": "UDP sockets, links idle",
        "dds_idle": "DDS (rclpy single -> events, reliable), idle",
        "udp_beside": f"UDP sockets beside the graph ({r['ping_hz']:g} Hz, steady state)",
    }
    for name, c in r["configs"].items():
        for kind, label in kinds.items():
            p = c["pingpong"].get(kind)
            if p is None:
                continue
            if "error" in p:
                w(f"| {LABELS[name]} | {label} | failed: {p['error']} |")
                continue
            w(
                f"| {LABELS[name]} | {label} | {p['n']} | {_ms(p, 'p50_us')} | "
                f"{_ms(p, 'p99_us')} | {_ms(p, 'max_us')} | {p['lost']} |"
            )
    w()
    w(
        f"realtime graph at 200 Hz, {r['duration_s']:g} s: sensor-to-ram latency = the plant's "
        f"command age, from {r['warm_s']:g} s after the loop closed"
    )
    w(
        "| configuration | steps | p50 ms | p99 ms | max ms | missed ticks | commands matched | "
        "tick interval p99 / max ms | loop closed after s | before: p50 / max ms, missed |"
    )
    w("|---|---|---|---|---|---|---|---|---|---|")
    for name, c in r["configs"].items():
        g = c.get("graph", {})
        if "error" in g:
            w(f"| {LABELS[name]} | failed: {g['error']} |")
            continue
        lat, tick, pre = g["latency"], g["tick_interval"], g["before"]
        w(
            f"| {LABELS[name]} | {g['steps']} | {_ms(lat, 'p50_us')} | {_ms(lat, 'p99_us')} | "
            f"{_ms(lat, 'max_us')} | {g['missed_steps']} | {g['commands_matched']}/"
            f"{g['commands_expected']} | {_ms(tick, 'p99_us')} / {_ms(tick, 'max_us')} | "
            f"{g['loop_closed_s']:.2f} | {_ms(pre, 'p50_us')} / {_ms(pre, 'max_us')}, "
            f"{g['missed_before']} |"
        )
    w()
    w("latency over ping-pong, p50 / p99 (same configuration, same run)")
    w("| configuration | / UDP idle | / DDS idle | / UDP beside the graph |")
    w("|---|---|---|---|")
    for name, c in r["configs"].items():
        if "ratios" not in c:
            continue
        cells = [c["ratios"].get(k) for k in ("udp_idle", "dds_idle", "udp_beside")]
        w(
            f"| {LABELS[name]} | "
            + " | ".join("n/a" if x is None else f"{x['p50']:.1f} / {x['p99']:.1f}" for x in cells)
            + " |"
        )
    w()
    w(
        "the plant's last /diagnostics in the bag (command_age p50 / p99 of its last 10 s, max of "
        "the run, ms; missed_steps); CPU time over the plant's run (s, % of one core, ms a step)"
    )
    for name, c in r["configs"].items():
        if "diagnostics" not in c:
            continue
        d, wall, n = c["diagnostics"], c.get("plant_s") or float("nan"), c["steps_total"]
        keys = ("command_age_p50_ms", "command_age_p99_ms", "command_age_max_ms", "missed_steps")
        cpu = ", ".join(
            f"{h} {s:.1f} s ({100 * s / wall:.0f} %, {1e3 * s / n:.2f} ms; main thread waited "
            f"{c['waited_s'][h]:.1f} s for a CPU)"
            for h, s in c["cpu_s"].items()
        )
        w(
            f"- {LABELS[name]}: "
            + " / ".join(d.get(k, "n/a") for k in keys)
            + f"; the plant's run: {n} steps in {wall:.1f} s; CPU {cpu}"
        )
        for kind, label in (("long", f"longer than {LONG_STEPS:g} periods"), ("other", "other")):
            states = c["thread_states"][kind]
            total = sum(states.values()) or 1
            top = ", ".join(f"{k} {100 * v / total:.0f} %" for k, v in list(states.items())[:4])
            w(f"  the plant's main thread in its {label} steps ({total} samples): {top}")
        if c.get("link_bytes"):
            out_b, in_b = (c["link_bytes"]["deck"][k] / n for k in ("sent", "received"))
            w(
                f"  deck's link: {out_b / 1e3:.2f} kB out and {in_b / 1e3:.2f} kB in a step "
                f"({8e-6 * out_b * rate:.2f} Mbit/s out at {rate:g} Hz); UDP receive-buffer "
                f"drops {c['udp_rcvbuf_errors']}"
            )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_across_hosts", description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=60.0, help="the graph's run, s (60)")
    p.add_argument("--pings", type=int, default=2000, help="round trips when idle (2000)")
    p.add_argument(
        "--ping-hz", type=float, default=PING_HZ, help="pings beside it, Hz (%(default)g)"
    )
    p.add_argument("--warm-s", type=float, default=WARM_S, help="left out, s (%(default)g)")
    p.add_argument("--no-one-host", action="store_true", help="skip the one-host configuration")
    p.add_argument("--json", type=Path, help="also write the results as JSON here")
    args = p.parse_args(argv)
    if args.duration < 5 or args.pings < 10 or args.ping_hz <= 0 or args.warm_s < 0:
        p.error("--duration >= 5, --pings >= 10, --ping-hz > 0, --warm-s >= 0")
    try:
        import rclpy  # noqa: F401

        import bridge_msgs.msg  # noqa: F401
    except ImportError as exc:
        print(f"bench_across_hosts: error: {exc}; source ros_ws/activate first", file=sys.stderr)
        return 2
    os.environ["ROS_DOMAIN_ID"] = str(claim_domain())
    root = Path(tempfile.mkdtemp(prefix="bench_across_hosts_"))
    r: dict[str, Any] = {
        "machine": machine(),
        "load_start": load(),
        "domain": os.environ["ROS_DOMAIN_ID"],
        "duration_s": args.duration,
        "warm_s": args.warm_s,
        "ping_hz": args.ping_hz,
        "rate_hz": plant_rate_hz(realtime_scenario(args.duration)),
        "configs": {},
    }
    t0 = time.monotonic()
    net = Network(list(PLACES))
    try:
        net.up()
    except NetnsRefusedError as exc:
        print(f"bench_across_hosts: error: {exc}", file=sys.stderr)
        return 2
    try:
        say(f"across hosts: namespaces {', '.join(h.netns for h in net.hosts.values())}")
        env = graph_environment()
        r["configs"]["across"] = measure(
            net, fastdds.udp_environment(base=env), root / "across", args
        )
        net.down()
        if not args.no_one_host:
            say("one host: the same processes without namespaces, built-in transports")
            local = {
                k: v
                for k, v in env.items()
                if k not in fastdds.OVERRIDING_ENV and k != "FASTRTPS_DEFAULT_PROFILES_FILE"
            }
            local.update(
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", RMW_IMPLEMENTATION="rmw_fastrtps_cpp"
            )
            r["configs"]["one_host"] = measure(
                OneHost(list(PLACES)), local, root / "one_host", args
            )
    except KeyboardInterrupt:
        say("interrupted")
    finally:
        net.down()
    return report(r, t0, print_table, root, args.json)


if __name__ == "__main__":
    sys.exit(main())
