#!/usr/bin/env python3
"""Soak of the full graph (issue 14 item 9): a script, not a test (results: BENCHMARKS.md, "Soak").

    source ros_ws/activate
    python tests/benchmarks/bench_soak.py                                  # 1 h lockstep + 10 min
    python tests/benchmarks/bench_soak.py --lockstep-s 120 --realtime-s 30  # a quick trial

Two runs of `bridge-run` on scenarios written from the shipped storm scenario's nodes (plant,
supervisor, four tendons, monitor; the recorder of the run), at a constant 45 m/s on Bridge 2
at the storm's 100 Hz (the tendons' law and dither, the monitor's 150 s window as in the storm):

1. lockstep (the plant's ``clock_mode``) for ``--lockstep-s`` simulated seconds (3600), in the
   fastest grouping: ``single_process`` with the ``events`` executor, the recorder on the same
   loop (bench_graph.py: 485-552 steps/s at 200 Hz for the full graph against 131-157 for one
   process per node);
2. realtime for ``--realtime-s`` wall seconds (600) in the same grouping, which is also the one
   every shipped scenario deploys; ``--realtime-grouping processes`` runs one process per node
   instead (the nodes' own single-threaded executors, the recorder a process of its own).

Every process of a run (the runner and its descendants, from /proc) is sampled every
``--sample-s`` wall seconds for its resident memory (VmRSS of /proc/PID/status, KiB) and open
descriptors (the entries of /proc/PID/fd). "start" is the first sample after the warm-up,
at simulated time max(10 % of the run, min(180 s, 50 % of the run)) (the monitor's 150 s
window filled, then 30 s); "end" is the last sample before the plant reported the end of the
run (its simulated time reached the duration) and before any process of the run ended.
Simulated time comes from the plant's /diagnostics (``sim_time_s``, once per wall second), read
as the runner reads it (bridge_bringup.runner.StatusWatcher).

Per topic, published against recorded. Recorded: the bag's message count
(bridge_monitor.bag_reader.summarize). Published: on the plant's per-sample topics (/clock,
anchorages, deck, wind), N + 1 samples (0..N) with N = round(T * rate) from the plant's log line
"finished at t = T s"; on a tendon's command topic, its own counter ``commands_published`` of
its last /diagnostics in the bag plus one command for each sample after the one its last
command answered (the tendons answer each sample once); a tendon's law topic: 1 (latched once
at configure, nothing reconfigures it here); the monitor's status and /diagnostics: no
publisher-side count (the recorder's sequence-number count below still sees gaps). Beside them
the recorder's ``recorder_lost_messages`` (bag metadata custom_data, from publication sequence
numbers) and the lost counters of the last /diagnostics in the bag (plant
``commands_lost_<cable>`` and ``timeouts_<cable>``, tendons ``samples_lost``, monitor and
recorder ``lost <topic>``).

Goals (printed as verdicts): no growth beyond 5 % from start to end, nothing lost. The script
exits 0 whatever the verdicts (it is a benchmark); 2 on bad arguments. Isolation and process
hygiene as bench_graph.py (a ROS_DOMAIN_ID of its own, LOCALHOST discovery, every process it
started stopped at the end). Run it under ``nice`` on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parents[1]))  # tests/, for support
sys.path.insert(0, str(HERE.parent))
from bench_graph import Children, isolate_graph, load, machine, machine_line  # noqa: E402

from bridge_graph import contract  # noqa: E402
from support.diagnostics import last_diagnostics  # noqa: E402
from support.procs import cmdline, descendants, process_label, rss_and_fds  # noqa: E402

RUN = HERE.parents[2] / "ros_ws" / "bin" / "bridge-run"
#: Constant mean wind, m/s: below the uncontrolled flutter speed of Bridge 2 (46.02 m/s), above
#: the supervisor's activation threshold (35 m/s), so the tendons are active all run long.
WIND_MPS = 45.0
#: Warm-up floor, simulated s: the storm monitor's 150 s window filled, then 30 s.
WARMUP_FLOOR_S = 180.0
#: The goals: growth from start to end at most this (%), and nothing lost.
GROWTH_GOAL_PCT = 5.0
#: The plant's per-sample topics (one message per sample k = 0..N each).
SAMPLE_TOPICS = (
    contract.CLOCK_TOPIC,
    *(contract.anchorage_topic(c) for c in contract.CABLES),
    contract.DECK_TOPIC,
    contract.WIND_TOPIC,
)
FINISHED_LINE = re.compile(r"finished at t = ([0-9.]+) s")
RUN_DIR_LINE = re.compile(r"output in (\S+)$")


def growth_pct(start: float, end: float) -> float:
    """Growth from start to end, % of start (nan for a zero start)."""
    return 100.0 * (end - start) / start if start else math.nan


# -- scenarios -------------------------------------------------------------------------------
def soak_scenario(
    name: str, clock_mode: str, duration_s: float, grouping: str, executor: str
) -> dict[str, Any]:
    """The storm scenario's mapping, at a constant WIND_MPS, for one soak run (a bag, no report:
    bridge-report on an hour's bag is not what is measured here)."""
    from bridge_bringup.scenario import builtin_scenarios

    data: dict[str, Any] = yaml.safe_load(builtin_scenarios()["storm"].read_text())
    data.update(
        name=name,
        description=f"soak: the storm's nodes at a constant {WIND_MPS:g} m/s, {clock_mode}",
        duration_s=float(duration_s),
        grouping=grouping,
        executor=executor,
        record=True,
        report=False,
    )
    plant = data["nodes"]["plant"]["parameters"]
    plant.pop("wind_schedule", None)
    plant.update(wind_mps=WIND_MPS, clock_mode=clock_mode)
    if clock_mode == "realtime":  # the stamps are no watchdog beside a realtime plant
        for name, spec in data["nodes"].items():
            if name.startswith("tendon_"):
                spec["parameters"] = {**spec["parameters"], "time_source": "clock"}
                spec["parameters"]["use_sim_time"] = True
    return data


def warmup_s(duration_s: float) -> float:
    """Simulated seconds before the "start" sample (see the module docstring)."""
    return max(0.1 * duration_s, min(WARMUP_FLOOR_S, 0.5 * duration_s))


# -- one run ---------------------------------------------------------------------------------
@dataclass
class Sample:
    """One sampling of every process of the run: wall s since the start, simulated s (the
    plant's sim_time_s on /diagnostics, once per wall second), pid -> (RSS KiB, fds)."""

    wall_s: float
    sim_s: float
    procs: dict[int, tuple[int, int]]


@dataclass
class RunLog:
    """What the runner's output has said so far: its run folder, when the graph connected
    (wall s), its lines."""

    run_dir: Path | None = None
    connected_s: float | None = None
    lines: list[str] = field(default_factory=list)

    def feed(self, line: str, wall_s: float) -> None:
        """Take one line of the runner's output."""
        self.lines.append(line)
        m = RUN_DIR_LINE.search(line)
        if line.startswith("[bridge-run] run ") and m:
            self.run_dir = Path(m.group(1))
        elif "graph connected" in line and self.connected_s is None:
            self.connected_s = wall_s


def say(text: str) -> None:
    """A progress line on stderr."""
    print(f"[soak] {time.strftime('%H:%M:%S')} {text}", file=sys.stderr, flush=True)


def run_phase(
    name: str,
    scenario: dict[str, Any],
    logdir: Path,
    children: Children,
    sample_s: float,
    stall_s: float,
) -> dict[str, Any]:
    """Run one scenario with bridge-run, sampling its processes every sample_s wall seconds
    (stopped when the simulated time has not moved for stall_s); the figures of the run."""
    from bridge_bringup.runner import StatusWatcher
    from bridge_bringup.scenario import load_scenario

    path = logdir / f"{name}.yaml"
    path.write_text(yaml.safe_dump(scenario, sort_keys=False))
    load_scenario(str(path))  # checked before anything starts
    duration = float(scenario["duration_s"])
    warm = warmup_s(duration)
    log_path = logdir / f"{name}.runner.log"
    load_start = load()
    say(f"{name}: bridge-run {path} ({duration:g} s, warm-up to {warm:g} s simulated)")
    watcher = StatusWatcher()  # the runner's own reader of /diagnostics: the simulated time
    t0 = time.monotonic()
    proc = children.start([str(RUN), str(path), "--out", str(logdir / "runs")], log_path)
    log = RunLog()
    samples: list[Sample] = []
    labels: dict[int, str] = {proc.pid: "bridge-run (runner)"}
    loads: list[float] = []
    start_pids: list[int] | None = None
    start_index = 0
    stalled = False
    last_progress = 0.0
    sim_seen, sim_moved_at = 0.0, 0.0
    try:
        with open(log_path, errors="replace") as fh:
            while proc.poll() is None:
                now = time.monotonic() - t0
                for line in fh:
                    log.feed(line.rstrip("\n"), now)
                sim = watcher.sim_time_s
                if sim != sim_seen:
                    sim_seen, sim_moved_at = sim, now
                pids = [proc.pid, *descendants(proc.pid)] if start_pids is None else start_pids
                snap = {p: v for p in pids if (v := rss_and_fds(p)) is not None}
                for p in snap:
                    labels.setdefault(p, process_label(cmdline(p)))
                samples.append(Sample(now, sim, snap))
                loads.append(float(load().split()[0]))
                if start_pids is None and log.connected_s is not None and sim >= warm:
                    start_pids, start_index = sorted(snap), len(samples) - 1
                    say(f"{name}: start sample at {sim:.0f} s simulated, {len(snap)} processes")
                if (
                    log.connected_s is not None
                    and now - max(sim_moved_at, log.connected_s) > stall_s
                ):
                    say(f"{name}: simulated time stuck at {sim:.1f} s for {stall_s:g} s: stop")
                    stalled = True
                    children.stop()
                    break
                if now - last_progress >= 60.0:
                    last_progress = now
                    rss = sum(v[0] for v in snap.values()) / 1024
                    fds = sum(v[1] for v in snap.values())
                    say(
                        f"{name}: {now:5.0f} s wall, {sim:7.1f}/{duration:g} s simulated, "
                        f"{len(snap)} processes, RSS {rss:.0f} MiB, {fds} fds, load {load()}"
                    )
                watcher.spin(sample_s)
            for line in fh:
                log.feed(line.rstrip("\n"), time.monotonic() - t0)
        code = proc.wait()
    finally:
        watcher.close()
    wall = time.monotonic() - t0
    children.stop()
    say(f"{name}: bridge-run exited with code {code} after {wall:.0f} s")
    res: dict[str, Any] = {
        "name": name,
        "scenario": str(path),
        "clock_mode": scenario["nodes"]["plant"]["parameters"]["clock_mode"],
        "grouping": scenario["grouping"],
        "executor": scenario["executor"],
        "duration_s": duration,
        "warmup_s": warm,
        "exit_code": code,
        "stalled": stalled,
        "wall_s": wall,
        "connected_wall_s": log.connected_s,
        "load_start": load_start,
        "load_end": load(),
        "load_mean_1min": sum(loads) / len(loads) if loads else math.nan,
        "run_dir": str(log.run_dir) if log.run_dir else None,
        "runner_tail": log.lines[-6:],
        "processes": process_table(samples[start_index:], start_pids or [], labels, duration),
    }
    if log.run_dir is not None:
        say(f"{name}: reading the bag of {log.run_dir}")
        res.update(published_vs_recorded(log.run_dir, float(scenario["rate_hz"])))
    return res


def process_table(
    samples: list[Sample], start_pids: list[int], labels: dict[int, str], duration_s: float
) -> list[dict[str, Any]]:
    """Per process: RSS (KiB) and fds at the start sample (samples[0]) and at the end sample:
    the last one before the plant reported the end of the run (simulated time duration_s, s)
    in which every process of the start sample was still alive (a process that is ending
    closes descriptors and frees memory); the largest RSS and fds between; growth in %; RSS
    (KiB) at 0, 25, 50, 75 and 100 % of that window."""
    if not start_pids or not samples:
        return []
    last = 0
    for i, s in enumerate(samples):
        if s.sim_s >= duration_s or not all(p in s.procs for p in start_pids):
            break
        last = i
    window = samples[: last + 1]
    a, b = window[0], window[-1]
    rows = []
    for pid in start_pids:
        rss0, fd0 = a.procs[pid]
        rss1, fd1 = b.procs[pid]
        quarters = [window[round(q * last / 4)].procs[pid][0] for q in range(5)]
        rows.append(
            {
                "process": labels.get(pid, str(pid)),
                "pid": pid,
                "start_sim_s": a.sim_s,
                "end_sim_s": b.sim_s,
                "start_wall_s": a.wall_s,
                "end_wall_s": b.wall_s,
                "rss_start_kib": rss0,
                "rss_end_kib": rss1,
                "rss_max_kib": max(s.procs[pid][0] for s in window),
                "rss_quarters_kib": quarters,
                "rss_growth_pct": growth_pct(rss0, rss1),
                "fds_start": fd0,
                "fds_end": fd1,
                "fds_max": max(s.procs[pid][1] for s in window),
                "fds_growth_pct": growth_pct(fd0, fd1),
            }
        )
    return rows


# -- the bag ---------------------------------------------------------------------------------
def first_samples(bag: Path, topics: list[str], rate_hz: float) -> dict[str, int]:
    """Per topic, the sample number round(stamp * rate) of its first message in the bag (from
    the header stamp, or the Clock of /clock); reads only the bag's beginning."""
    from bridge_monitor.bag_reader import iter_messages
    from bridge_monitor.bag_types import deserialize, typestore

    store = typestore()
    first: dict[str, int] = {}
    for i, m in enumerate(iter_messages(bag, topics)):
        if m.topic not in first:
            msg = deserialize(m.msgtype, m.data, store)
            stamp = msg.clock if m.topic == contract.CLOCK_TOPIC else msg.header.stamp
            first[m.topic] = round((stamp.sec + stamp.nanosec * 1e-9) * rate_hz)
        if len(first) == len(topics) or i > 100_000:
            break
    return first


def published_vs_recorded(run_dir: Path, rate_hz: float) -> dict[str, Any]:
    """Per topic: published (see the module docstring for where from), recorded, and lost as
    the recorder and the nodes counted it. rate_hz: the plant's sample rate, Hz."""
    from bridge_monitor.bag_reader import bag_metadata, summarize

    bag = run_dir / "bag"
    try:
        summary = summarize(bag)
        custom = bag_metadata(bag).get("custom_data") or {}
        diags = last_diagnostics(bag)
    except Exception as exc:  # a benchmark reports what it could not read and goes on
        return {"bag_error": str(exc)[:300]}
    recorded = {t.name: t.count for t in summary.topics}
    rec_lost = json.loads(custom.get("recorder_lost_messages", "null"))
    uncounted = json.loads(custom.get("recorder_uncounted_topics", "[]"))
    plant = next((v for k, v in diags.items() if k.startswith("bridge_plant")), {})
    n_final = final_sample(run_dir / "logs" / "plant.log", rate_hz)
    if n_final is None and "sample" in plant:
        n_final = int(plant["sample"])
    tendons = {
        c: v for c in contract.CABLES for k, v in diags.items() if k.endswith(f": tendon {c}")
    }
    first = first_samples(
        bag, [*SAMPLE_TOPICS, *map(contract.command_topic, contract.CABLES)], rate_hz
    )
    published: dict[str, int | None] = {
        t: None if n_final is None else n_final + 1 for t in SAMPLE_TOPICS
    }
    for c in contract.CABLES:
        t = tendons.get(c, {})
        published[contract.command_topic(c)] = None
        if "commands_published" in t and "last_stamp_s" in t and n_final is not None:
            answered = round(float(t["last_stamp_s"]) * rate_hz)
            published[contract.command_topic(c)] = int(t["commands_published"]) + n_final - answered
        published[contract.law_topic(c)] = 1
    published[contract.MONITOR_STATUS_TOPIC] = None
    published[contract.DIAGNOSTICS_TOPIC] = None
    counters: dict[str, int] = {}
    for c in contract.CABLES:
        for key in (f"commands_lost_{c}", f"timeouts_{c}"):
            if key in plant:
                counters[f"plant {key}"] = int(plant[key])
        if "samples_lost" in tendons.get(c, {}):
            counters[f"tendon_{c} samples_lost"] = int(tendons[c]["samples_lost"])
    for name, values in diags.items():
        who = name.split(":")[0]
        for key, value in values.items():
            if key.startswith("lost "):
                counters[f"{who} {key}"] = int(value)
    topics = sorted(set(recorded) | set(published))
    return {
        "bag": str(bag),
        "bag_mib": summary.size_bytes / 2**20,
        "final_sample": n_final,
        "plant_missed_steps": int(plant.get("missed_steps", 0)),
        "topics": [
            {
                "topic": t,
                "published": published.get(t),
                "recorded": recorded.get(t, 0),
                "first_sample": first.get(t),
                "recorder_lost": None if rec_lost is None else rec_lost.get(t, 0),
                "uncounted": t in uncounted,
            }
            for t in topics
        ],
        "recorder_lost_messages": rec_lost,
        "recorder_uncounted_topics": uncounted,
        "lost_counters": counters,
    }


def final_sample(plant_log: Path, rate_hz: float) -> int | None:
    """N of the plant's last sample, from its log line "finished at t = T s" (N = T * rate)."""
    try:
        text = plant_log.read_text(errors="replace")
    except OSError:
        return None
    found = FINISHED_LINE.findall(text)
    return round(float(found[-1]) * rate_hz) if found else None


# -- report ----------------------------------------------------------------------------------
def verdicts(run: dict[str, Any]) -> dict[str, Any]:
    """The goals of one run: the largest RSS and fd growth (%), and what was lost."""
    rows = run.get("processes", [])
    rss = max((r["rss_growth_pct"] for r in rows), default=math.nan)
    fds = max((r["fds_growth_pct"] for r in rows), default=math.nan)
    topics = run.get("topics", [])
    short = [
        t["topic"] for t in topics if t["published"] is not None and t["recorded"] != t["published"]
    ]
    rec_lost = {t: n for t, n in (run.get("recorder_lost_messages") or {}).items() if n}
    counters = {k: n for k, n in run.get("lost_counters", {}).items() if n}
    return {
        "max_rss_growth_pct": rss,
        "max_fds_growth_pct": fds,
        "growth_met": bool(rows) and rss <= GROWTH_GOAL_PCT and fds <= GROWTH_GOAL_PCT,
        "recorded_short_of_published": short,
        "recorder_lost": rec_lost,
        "lost_counters_nonzero": counters,
        "nothing_lost": bool(topics) and not short and not rec_lost and not counters,
    }


def print_report(r: dict[str, Any], out: Any = sys.stdout) -> None:
    """The tables of every run and the goal verdicts (markdown)."""

    def w(line: str = "") -> None:
        print(line, file=out)

    w(machine_line(r["machine"]))
    for run in r["runs"]:
        w()
        sim = run["duration_s"]
        speed = ""
        rows = run.get("processes", [])
        if rows and rows[0]["end_wall_s"] > rows[0]["start_wall_s"]:
            x = (rows[0]["end_sim_s"] - rows[0]["start_sim_s"]) / (
                rows[0]["end_wall_s"] - rows[0]["start_wall_s"]
            )
            speed = f", {x:.2f}x real time between start and end"
        w(
            f"{run['name']}: {run['clock_mode']}, {run['grouping']} ({run['executor']} executor"
            f"{'' if run['grouping'] == 'single_process' else ' for single_process only'}), "
            f"{sim:g} s simulated, wall {run['wall_s']:.0f} s{speed}; bridge-run exit "
            f"{run['exit_code']}{' (stalled: stopped)' if run['stalled'] else ''}"
        )
        w(
            f"load average (1/5/15 min): start {run['load_start']}, end {run['load_end']}, "
            f"mean 1-min over the run {run['load_mean_1min']:.2f}"
        )
        if rows:
            w(
                f"start sample at {rows[0]['start_sim_s']:.0f} s simulated "
                f"(warm-up {run['warmup_s']:g} s), end sample at {rows[0]['end_sim_s']:.0f} s"
            )
        w()
        w(
            "| process | RSS start MiB | RSS end MiB | RSS growth | RSS max MiB "
            "| fds start | fds end | fds growth |"
        )
        w("|---|---|---|---|---|---|---|---|")
        for p in rows:
            w(
                f"| {p['process']} | {p['rss_start_kib'] / 1024:.1f} | "
                f"{p['rss_end_kib'] / 1024:.1f} | {p['rss_growth_pct']:+.1f} % | "
                f"{p['rss_max_kib'] / 1024:.1f} | {p['fds_start']} | {p['fds_end']} | "
                f"{p['fds_growth_pct']:+.1f} % |"
            )
        if not rows:
            w("| (no sample after the warm-up) |")
        else:
            w()
            w("RSS MiB across the window (start, 25 %, 50 %, 75 %, end of it):")
            w()
            w("| process | start | 25 % | 50 % | 75 % | end |")
            w("|---|---|---|---|---|---|")
            for p in rows:
                w(
                    f"| {p['process']} | "
                    + " | ".join(f"{q / 1024:.1f}" for q in p["rss_quarters_kib"])
                    + " |"
                )
        w()
        if "bag_error" in run:
            w(f"bag: {run['bag_error']}")
        elif "topics" in run:
            w(
                f"bag {run['bag']} ({run['bag_mib']:.0f} MiB); the plant's last sample "
                f"N = {run['final_sample']}"
            )
            w()
            w(
                "| topic | published | recorded | recorded - published | first recorded sample "
                "| recorder lost (seq) |"
            )
            w("|---|---|---|---|---|---|")
            for t in run["topics"]:
                pub = t["published"]
                diff = "" if pub is None else f"{t['recorded'] - pub:+d}"
                lost = "not counted" if t["uncounted"] else t["recorder_lost"]
                w(
                    f"| {t['topic']} | {'n/a' if pub is None else pub} | {t['recorded']} | "
                    f"{diff} | {'' if t['first_sample'] is None else t['first_sample']} | {lost} |"
                )
            w()
            counters = run["lost_counters"]
            w(
                "lost counters of the last /diagnostics: "
                + (", ".join(f"{k} {v}" for k, v in counters.items()) or "none reported")
            )
            if run["clock_mode"] == "realtime":
                w(f"plant missed_steps (realtime ticks skipped): {run['plant_missed_steps']}")
        v = verdicts(run)
        w()
        w(
            f"goal growth <= {GROWTH_GOAL_PCT:g} %: {'met' if v['growth_met'] else 'NOT met'} "
            f"(largest: RSS {v['max_rss_growth_pct']:+.1f} %, fds {v['max_fds_growth_pct']:+.1f} %)"
        )
        lost_bits = []
        if v["recorded_short_of_published"]:
            lost_bits.append(
                "recorded != published on " + ", ".join(v["recorded_short_of_published"])
            )
        if v["recorder_lost"]:
            lost_bits.append(f"recorder lost {v['recorder_lost']}")
        if v["lost_counters_nonzero"]:
            lost_bits.append(f"nodes' counters {v['lost_counters_nonzero']}")
        w(
            f"goal nothing lost: {'met' if v['nothing_lost'] else 'NOT met'}"
            + (f" ({'; '.join(lost_bits)})" if lost_bits else "")
        )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_soak", description=__doc__.split("\n\n")[0])
    for flag, default, what in (
        ("--lockstep-s", 3600.0, "simulated seconds of the lockstep run (3600; 0: none)"),
        ("--realtime-s", 600.0, "wall (= simulated) seconds of the realtime run (600; 0: none)"),
        ("--sample-s", 2.0, "wall seconds between two samples of the processes (2)"),
        ("--stall-s", 300.0, "stop a run whose simulated time stood for this many wall s (300)"),
    ):
        p.add_argument(flag, type=float, default=default, help=what)
    p.add_argument(
        "--realtime-grouping",
        choices=("processes", "single_process"),
        default="single_process",
        help="grouping of the realtime run (single_process, the lockstep run's and every "
        "shipped scenario's; processes: one process per node)",
    )
    p.add_argument("--json", type=Path, help="also write the results as JSON here")
    args = p.parse_args(argv)
    if args.lockstep_s < 0 or args.realtime_s < 0 or args.sample_s <= 0 or args.stall_s <= 0:
        print("bench_soak: error: durations >= 0, --sample-s and --stall-s > 0", file=sys.stderr)
        return 2
    try:
        import rclpy  # noqa: F401
    except ImportError as exc:
        print(f"bench_soak: error: {exc}; source ros_ws/activate first", file=sys.stderr)
        return 2
    isolate_graph()
    logdir = Path(tempfile.mkdtemp(prefix="bench_soak_"))
    children = Children()
    r: dict[str, Any] = {"machine": machine(), "domain": os.environ["ROS_DOMAIN_ID"], "runs": []}
    plan = []
    if args.lockstep_s:
        plan.append(
            (
                "soak_lockstep",
                soak_scenario(
                    "soak_lockstep", "lockstep", args.lockstep_s, "single_process", "events"
                ),
            )
        )
    if args.realtime_s:
        plan.append(
            (
                "soak_realtime",
                soak_scenario(
                    "soak_realtime", "realtime", args.realtime_s, args.realtime_grouping, "events"
                ),
            )
        )
    t0 = time.monotonic()
    try:
        for name, scenario in plan:
            r["runs"].append(
                run_phase(name, scenario, logdir, children, args.sample_s, args.stall_s)
            )
    except KeyboardInterrupt:
        say("interrupted")
    finally:
        children.stop()
        removed = children.clean_shm()
        if removed:
            say(f"removed {len(removed)} stale /dev/shm/fastrtps_* files")
    r["wall_s"] = time.monotonic() - t0
    for run in r["runs"]:
        run["verdicts"] = verdicts(run)
    print_report(r)
    print(f"\n(total {r['wall_s']:.0f} s; scenarios, logs and bags in {logdir})")
    if args.json:
        args.json.write_text(json.dumps(r, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
