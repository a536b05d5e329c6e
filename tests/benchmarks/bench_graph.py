#!/usr/bin/env python3
"""Benchmarks of the ROS graph (latency, lockstep speed, the recorder): a script, not a test.

    source /work/main/ros_ws/activate
    python tests/benchmarks/bench_graph.py [--steps 2000] [--json OUT.json]

Prints one table; every figure is measured in this run, and ratios are taken against baselines
measured in the same run:

- ping-pong: bare rclpy round trip between two processes (the middleware's floor), with the
  graph's own message types (AnchorageState out, TendonCommand back) and QoS, for the
  single-threaded executor and rclpy.experimental.EventsExecutor (spun with spin_once only);
  its two sides are also this script's hidden roles (`--role pong|ping --executor KIND`, the
  ping printing its round trips as JSON), which bench_across_hosts.py runs on two hosts;
- lockstep: full-graph steps per second and times real time at 200 Hz, (1) one process per node
  (plant + 4 tendons; + monitor + supervisor), (2) all nodes in one process on a
  SingleThreadedExecutor, (3) the same on an EventsExecutor; beside the in-process simulator
  (bridge_plant.simulator.run_simulation with the controller package's tendons); a step's cost
  in ping-pong round trips;
- realtime: plant in clock_mode realtime at 100, 200, 500 Hz with four tendon processes:
  sensor-to-ram latency (the plant's command age, which it reports on /diagnostics as
  command_age_p50_ms etc.) and missed steps;
- recorder: messages per second into `ros2 run bridge_monitor record` under a burst, beside a
  bare raw rclpy subscriber process under the same burst.

The plant node always runs in this script's own process (which does nothing else meanwhile), so
that its step counter and latency record are read directly; every other node of "one process
per node" is a separate process started from its installed executable, as `ros2 run` would.
Isolation: a ROS_DOMAIN_ID of its own (the test sessions' lock files) and LOCALHOST discovery.
Every process started is stopped (SIGINT, then SIGTERM, then SIGKILL), and Fast DDS shared
memory files that a killed process left in /dev/shm (and no live process maps) are removed.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from bridge_bringup.runner import die_with_parent

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parents[1]))  # tests/, for support.ros_domain
from support.latency import percentiles_us  # noqa: E402
from support.ros_domain import claim_domain  # noqa: E402

RATE_HZ = 200.0
WIND_MPS = 45.0
#: Tendon gains of the storm scenario (acceleration feedback, thesis eps = 0.1, tau = 10).
SENSOR, EPS, TAU = "acceleration", 0.1, 10.0
#: Realtime: seconds left out at the start of each run (connections' first messages).
WARM_S = 1.0
CHILD_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


# -- isolation and process hygiene -----------------------------------------------------------
class Children:
    """Processes started by this script; stop() ends them all (SIGINT, SIGTERM, SIGKILL)."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen] = []
        self.logs: list[Path] = []
        self.killed = 0
        self.shm_before = set(os.listdir("/dev/shm"))

    def start(self, argv: list[str], log: Path, **kw: Any) -> subprocess.Popen:
        fh = open(log, "w")  # noqa: SIM115 - the child owns it; closed by the OS at exit
        env = {**os.environ, **CHILD_ENV}
        p = subprocess.Popen(
            argv,
            stdout=kw.pop("stdout", fh),
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            env=env,
            preexec_fn=die_with_parent,
            **kw,
        )
        fh.close()
        self.procs.append(p)
        self.logs.append(log)
        return p

    def check(self) -> bool:
        """Raise RuntimeError (with its log's last line) if a started process has died."""
        for p, log in zip(self.procs, self.logs, strict=True):
            if p.poll() is not None:
                lines = log.read_text(errors="replace").strip().splitlines() or ["(no log)"]
                raise RuntimeError(
                    f"{Path(p.args[0]).name} exited with code {p.returncode}: "
                    f"{lines[-1][:200]} (log {log})"
                )
        return False

    def stop(self) -> None:
        live = [p for p in self.procs if p.poll() is None]
        for sig, wait in ((signal.SIGINT, 10.0), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            live = [p for p in live if p.poll() is None]
            if not live:
                break
            for p in live:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, sig)
            if sig == signal.SIGKILL:
                self.killed += len(live)
            end = time.monotonic() + wait
            for p in live:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    p.wait(timeout=max(0.0, end - time.monotonic()))
        keep = [i for i, p in enumerate(self.procs) if p.poll() is None]
        self.procs = [self.procs[i] for i in keep]
        self.logs = [self.logs[i] for i in keep]

    def clean_shm(self) -> list[str]:
        """After a SIGKILL: remove /dev/shm/fastrtps_* files created during this run that no
        process maps (what a killed process leaves; cleanly stopped ones remove their own)."""
        new = [
            f
            for f in os.listdir("/dev/shm")
            if f.startswith("fastrtps_") and f not in self.shm_before
        ]
        if not new or not self.killed:
            return []
        mapped: set[str] = set()
        for maps in Path("/proc").glob("[0-9]*/maps"):
            with contextlib.suppress(OSError):
                for line in maps.read_text().splitlines():
                    if "/dev/shm/fastrtps_" in line:
                        mapped.add(line.rsplit("/", 1)[-1])
        removed = []
        for f in new:
            base = f[:-3] if f.endswith("_el") else f
            if base in mapped or f in mapped or f.startswith("fastrtps_port"):
                continue
            with contextlib.suppress(OSError):
                os.unlink(f"/dev/shm/{f}")
                removed.append(f)
        return removed


def intake_rate(t_s: np.ndarray) -> dict[str, float]:
    """Messages per second from receive times (s): first to last, and over the middle 80 %
    (the sustained rate, without the reliable-repair tail after the burst)."""
    if t_s.size < 10:
        return {}
    lo, hi = int(0.1 * t_s.size), int(0.9 * t_s.size)
    return {
        "per_s": (t_s.size - 1) / (t_s[-1] - t_s[0]),
        "per_s_mid80": (hi - lo) / (t_s[hi] - t_s[lo]),
    }


def make_executor(kind: str, context: Any) -> Any:
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


def build_group(nodes: list[Any], context: Any, executor: Any, built: dict[str, Any]) -> None:
    """Build scenario nodes in this process as bridge-run's node group does (in_one_process's
    parameters, class(cli_args=...), then start() for every node but the plant), into `built`
    (name -> node, filled as they are made, so that the caller destroys what was made if one
    fails)."""
    from bridge_bringup.node_group import load_class
    from bridge_bringup.scenario import in_one_process

    for n in in_one_process(nodes):
        built[n.name] = load_class(n.node_class)(context=context, cli_args=n.ros_args())
    for node in built.values():
        executor.add_node(node)
    for name, node in built.items():
        if name != "plant" and hasattr(node, "start"):
            node.start()


def end_group(context: Any, executor: Any, nodes: Iterable[Any]) -> None:
    """Undo build_group (or any nodes on one executor): the executor shut down, every node
    destroyed, the context shut down."""
    import rclpy

    with contextlib.suppress(Exception):
        executor.shutdown()
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown(context=context)


def isolate_graph() -> None:
    """This script's graph on a ROS domain of its own (the test sessions' lock files) with
    LOCALHOST discovery, and CHILD_ENV for the processes it starts (unless already set)."""
    os.environ["ROS_DOMAIN_ID"] = str(claim_domain())
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    for k, v in CHILD_ENV.items():
        os.environ.setdefault(k, v)


def spin_until(
    executor: Any, done: Callable[[], bool], timeout_s: float, step_s: float = 0.01
) -> bool:
    end = time.monotonic() + timeout_s
    while not done():
        if time.monotonic() > end:
            return False
        executor.spin_once(timeout_sec=step_s)
    return True


def spin_batches_until(
    executor: Any, node: Any, done: Callable[[], bool], timeout_s: float, period_s: float = 0.02
) -> bool:
    """spin_until in the batches a node group spins in (bridge_graph.spinning.Batches, the
    timer on `node`): done() is looked at between two batches of period_s."""
    from bridge_graph.spinning import Batches

    batches = Batches(executor, node, period_s)
    end = time.monotonic() + timeout_s
    try:
        while not done():
            if time.monotonic() > end:
                return False
            batches.spin()
        return True
    finally:
        batches.destroy()


def graph_qos() -> Any:
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE
    )


# -- child roles -----------------------------------------------------------------------------
def role_pong(executor_kind: str, max_s: float) -> int:
    """Echo each /bench/ping AnchorageState as a TendonCommand with its stamp on /bench/pong."""
    import rclpy

    from bridge_msgs.msg import AnchorageState, TendonCommand

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_pong", context=ctx)
    pub = node.create_publisher(TendonCommand, "/bench/pong", graph_qos())

    def on_ping(msg: AnchorageState) -> None:
        out = TendonCommand()
        out.header.stamp = msg.header.stamp
        out.cable_id = msg.cable_id
        out.ram_displacement_m = msg.displacement_m
        pub.publish(out)

    node.create_subscription(AnchorageState, "/bench/ping", on_ping, graph_qos())
    return spin_child(ctx, node, executor_kind, max_s)


def spin_child(ctx: Any, node: Any, executor_kind: str, max_s: float) -> int:
    """A child role's loop: spin `node` until SIGINT or max_s (s), then destroy it and shut
    its context down; 0."""
    import rclpy

    ex = make_executor(executor_kind, ctx)
    ex.add_node(node)
    end = time.monotonic() + max_s
    try:
        while ctx.ok() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        with contextlib.suppress(Exception):
            ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return 0


def dds_ping(kind: str, n: int, warmup: int = 200) -> tuple[list[float], int]:
    """The ping side of the ping-pong with a role_pong process: `n` round trips (s) after
    `warmup` unrecorded ones, one in flight, on a `kind` executor; and how many were lost (no
    answer within 2 s)."""
    import rclpy

    from bridge_msgs.msg import AnchorageState, TendonCommand

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_ping", context=ctx)
    pub = node.create_publisher(AnchorageState, "/bench/ping", graph_qos())
    got: dict[str, int] = {"seq": -1}
    node.create_subscription(
        TendonCommand,
        "/bench/pong",
        lambda m: got.__setitem__("seq", m.header.stamp.nanosec),
        graph_qos(),
    )
    ex = make_executor(kind, ctx)
    ex.add_node(node)
    rtt: list[float] = []
    lost = 0
    try:
        ok = spin_until(
            ex,
            lambda: pub.get_subscription_count() > 0 and node.count_publishers("/bench/pong") > 0,
            30.0,
        )
        if not ok:
            raise RuntimeError("ping-pong: the pong process did not connect")
        msg = AnchorageState()
        msg.cable_id = "a_left"
        # the first answer proves both directions are matched
        seq = 1
        while got["seq"] < 0:
            msg.header.stamp.nanosec = seq
            pub.publish(msg)
            spin_until(ex, lambda: got["seq"] >= 0, 0.2)
        for i in range(warmup + n):
            seq = 1000 + i
            msg.header.stamp.nanosec = seq
            msg.displacement_m = float(i)
            t0 = time.perf_counter()
            pub.publish(msg)
            while got["seq"] != seq:
                ex.spin_once(timeout_sec=1.0)
                if time.perf_counter() - t0 > 2.0:
                    lost += 1
                    break
            else:
                if i >= warmup:
                    rtt.append(time.perf_counter() - t0)
    finally:
        with contextlib.suppress(Exception):
            ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return rtt, lost


def role_sink(topic: str, idle_s: float, max_s: float) -> int:
    """Bare raw subscriber: count messages on topic; print JSON after idle_s without any."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from bridge_msgs.msg import AnchorageState

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_sink", context=ctx)
    times: list[float] = []
    node.create_subscription(
        AnchorageState, topic, lambda _b: times.append(time.monotonic()), burst_qos(), raw=True
    )
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    end = time.monotonic() + max_s
    try:
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
            if times and time.monotonic() - times[-1] > idle_s:
                break
    except KeyboardInterrupt:
        pass
    print(json.dumps({"n": len(times), "times": times}), flush=True)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    return 0


def burst_qos() -> Any:
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE
    )


# -- the benchmarks --------------------------------------------------------------------------
class Bench:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.children = Children()
        self.logdir = Path(tempfile.mkdtemp(prefix="bench_graph_"))
        self.results: dict[str, Any] = {}

    def say(self, text: str) -> None:
        print(f"[bench] {time.strftime('%H:%M:%S')} {text}", file=sys.stderr, flush=True)

    def child_argv(self, *role: str) -> list[str]:
        return [sys.executable, str(HERE), *role]

    # -- ping-pong ---------------------------------------------------------------------------
    def pingpong(self, kind: str, n: int, warmup: int = 200) -> dict[str, Any]:
        self.say(f"ping-pong ({kind} executor, {n} round trips)")
        child = self.children.start(
            self.child_argv("--role", "pong", "--executor", kind), self.logdir / f"pong_{kind}.log"
        )
        try:
            rtt, lost = dds_ping(kind, n, warmup)
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(child.pid, signal.SIGINT)
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.wait(timeout=10)
            self.children.stop()  # (also forgets the ended pong process)
        res = percentiles_us(rtt)
        res["lost"] = lost
        return res

    def start_node_process(self, n: Any, kind: str, log: Path) -> subprocess.Popen:
        """One node in a process of its own: its installed executable (single-threaded
        executor, as `ros2 run`), or for kind "events" a one-node bridge_bringup.node_group
        with BRIDGE_EXECUTOR=events (the nodes' own main()s use the single-threaded one)."""
        from bridge_bringup.runner import executable_path

        if kind != "events":
            argv = [str(executable_path(n.package, n.executable)), *n.arguments, *n.ros_args()]
            return self.children.start(argv, log)
        spec = log.with_suffix(".json")
        spec.write_text(
            json.dumps([{"name": n.name, "node_class": n.node_class, "args": n.ros_args()}])
        )
        argv = [sys.executable, "-m", "bridge_bringup.node_group", str(spec), "--main", n.name]
        os.environ["BRIDGE_EXECUTOR"] = "events"
        try:
            return self.children.start(argv, log)
        finally:
            del os.environ["BRIDGE_EXECUTOR"]

    # -- lockstep graph ----------------------------------------------------------------------
    def scenario_nodes(
        self, realtime_hz: float | None, steps: int, full: bool, on_clock: bool = False
    ) -> list[Any]:
        """The storm scenario's nodes, at constant wind, for `steps` plant steps; on_clock: the
        tendons on /clock (use_sim_time, time_source clock) instead of the scenario's
        sample stamps, for the comparison."""
        from bridge_bringup.scenario import load_scenario

        sc = load_scenario("storm")
        keep = {"plant", "tendon_a_left", "tendon_a_right", "tendon_b_left", "tendon_b_right"}
        if full:
            keep |= {"monitor", "supervisor"}
        nodes = [n for n in sc.nodes if n.name in keep]
        rate = realtime_hz or RATE_HZ
        for n in nodes:
            if n.name == "plant":
                n.parameters.pop("wind_schedule", None)
                # wait at start only for the nodes kept (not 60 s for a supervisor left out)
                waits = str(n.parameters.get("startup_wait_for", "")).split(",")
                n.parameters["startup_wait_for"] = ",".join(w for w in waits if w in keep)
                n.parameters.update(
                    wind_mps=WIND_MPS,
                    rate_hz=float(rate),
                    duration_s=steps / rate,
                    startup_wait_s=60.0,
                    command_timeout_s=5.0,
                    clock_mode="realtime" if realtime_hz else "lockstep",
                )
            elif n.name.startswith("tendon_"):
                # active from the start (the supervisor, where present, agrees: wind > 35 m/s)
                n.parameters.update(auto_activate=True, sensor=SENSOR, eps=EPS, tau=TAU)
                if on_clock or realtime_hz:
                    n.parameters.update(time_source="clock", use_sim_time=bool(on_clock))
        return nodes

    def _plant_run(self, plant: Any, ex: Any, warm: int, timeout_s: float) -> dict[str, Any]:
        """Spin until the plant finishes; steps per wall second after `warm` steps."""
        plant.start()
        started = spin_batches_until(
            ex, plant, lambda: plant.plant.k >= warm or plant.finished, 90.0
        )
        if not started:
            raise RuntimeError("the plant did not start stepping (tendons missing?)")
        t0, k0 = time.perf_counter(), plant.plant.k
        spin_batches_until(ex, plant, lambda: plant.finished, timeout_s)
        t1, k1 = time.perf_counter(), plant.plant.k
        if not plant.finished:
            raise RuntimeError(f"the plant did not finish within {timeout_s:g} s")
        steps = k1 - k0
        wall = t1 - t0
        return {
            "steps": steps,
            "wall_s": wall,
            "steps_per_s": steps / wall,
            "x_realtime": steps / plant.config.rate_hz / wall,
            "step_us": 1e6 * wall / steps,
            "timeouts": sum(plant.timeouts.values()),
            "exit_code": plant.exit_code,
        }

    def lockstep_processes(
        self, steps: int, full: bool, kind: str = "single", on_clock: bool = False
    ) -> dict[str, Any]:
        import rclpy

        from bridge_plant.plant_node import PlantNode

        label = "plant + 4 tendons" + (" + monitor + supervisor" if full else "")
        label += ", tendons on /clock" if on_clock else ""
        self.say(f"lockstep, one process per node ({kind} executors): {label}")
        nodes = self.scenario_nodes(None, steps, full, on_clock)
        plant_spec = next(n for n in nodes if n.name == "plant")
        started = [
            self.start_node_process(n, kind, self.logdir / f"ls_{kind}_{n.name}.log")
            for n in nodes
            if n.name != "plant"
        ]
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        plant = PlantNode(context=ctx, cli_args=plant_spec.ros_args())
        ex = make_executor(kind, ctx)
        ex.add_node(plant)
        try:
            expected = {n.name for n in nodes}
            if not spin_until(
                ex,
                lambda: (
                    self.children.check()
                    or expected <= {nm for nm, _ in plant.get_node_names_and_namespaces()}
                ),
                60.0,
                0.1,
            ):
                raise RuntimeError("lockstep: not every node joined the graph in 60 s")
            spin_until(ex, lambda: False, 1.0, 0.1)  # let every subscription match
            res = self._plant_run(plant, ex, warm=50, timeout_s=600.0)
        finally:
            with contextlib.suppress(Exception):
                ex.shutdown()
            plant.destroy_node()
            rclpy.try_shutdown(context=ctx)
            for p in started:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGINT)
            self.children.stop()
        return res

    def lockstep_one_process(self, steps: int, kind: str, full: bool) -> dict[str, Any]:
        import rclpy

        label = "plant + 4 tendons" + (" + monitor + supervisor" if full else "")
        self.say(f"lockstep, one process, {kind} executor: {label}")
        nodes = self.scenario_nodes(None, steps, full)
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        built: dict[str, Any] = {}
        ex = make_executor(kind, ctx)
        try:
            build_group(nodes, ctx, ex, built)
            res = self._plant_run(built["plant"], ex, warm=50, timeout_s=600.0)
        finally:
            end_group(ctx, ex, built.values())
        return res

    def simulator(self, steps: int) -> dict[str, Any]:
        from bridge_plant.bridge import load_bridge
        from bridge_plant.simulator import run_simulation

        self.say("in-process simulator (controller tendons, engine step)")
        bridge = load_bridge("flexible")
        res, _ = run_simulation(
            bridge,
            WIND_MPS,
            steps / RATE_HZ,
            sensor=SENSOR,
            eps=EPS,
            tau=TAU,
            seed=1,
            rate_hz=RATE_HZ,
            engine="step",
            tendon_kind="controller",
        )
        return {
            "steps": res.steps,
            "wall_s": res.wall_s,
            "steps_per_s": res.steps / res.wall_s,
            "x_realtime": res.simulated_s / res.wall_s,
            "step_us": 1e6 * res.wall_s / res.steps,
            "timeouts": 0,
            "exit_code": 0,
        }

    # -- realtime ----------------------------------------------------------------------------
    def realtime(self, rate_hz: float, seconds: float, kind: str = "single") -> dict[str, Any]:
        import rclpy

        from bridge_plant.plant_node import PlantNode

        self.say(
            f"realtime at {rate_hz:g} Hz for {seconds:g} s, 4 tendon processes ({kind} executors)"
        )
        steps = int(round(seconds * rate_hz))
        nodes = self.scenario_nodes(rate_hz, steps, full=False)
        plant_spec = next(n for n in nodes if n.name == "plant")
        for n in nodes:
            if n.name != "plant":
                self.start_node_process(n, kind, self.logdir / f"rt{rate_hz:g}_{kind}_{n.name}.log")
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        plant = PlantNode(context=ctx, cli_args=plant_spec.ros_args())
        ex = make_executor(kind, ctx)
        ex.add_node(plant)
        try:
            if not spin_until(
                ex, lambda: self.children.check() or plant._tendons_connected(), 60.0, 0.1
            ):
                raise RuntimeError("realtime: the tendons did not connect in 60 s")
            spin_until(ex, lambda: False, 1.0, 0.1)
            ages: list[float] = []
            plant.latency_record = ages  # every command age of the run (/diagnostics: 10 s)
            plant.start()
            # steady state: leave out the first warm_s (first messages of each connection)
            warm = int(round(WARM_S * rate_hz))
            spin_until(ex, lambda: plant.plant.k >= warm or plant.finished, seconds * 3 + 30, 0.1)
            k0, n0, missed0 = plant.plant.k, len(ages), plant.missed_steps
            t0 = time.perf_counter()
            spin_until(ex, lambda: plant.finished, seconds * 3 + 30, 0.1)
            wall = time.perf_counter() - t0
            # the plant's own figures: every command age it measured (its /diagnostics report
            # command_age_*_ms of the last 10 s) and missed_steps, split at warm_s
            lat = np.asarray(ages[n0:])
            start = np.asarray(ages[:n0])
            steps = plant.plant.k - k0
            res = {
                "rate_hz": rate_hz,
                "executor": kind,
                "steps": steps,
                "wall_s": wall,
                "missed_steps": plant.missed_steps - missed0,
                "commands_matched": int(lat.size),
                "commands_expected": 4 * steps,
                "warmup_s": WARM_S,
                "warmup_missed": missed0,
                "warmup_max_us": float(start.max() * 1e6) if start.size else float("nan"),
                "whole_run_p99_us": float(np.percentile(ages, 99) * 1e6) if ages else float("nan"),
                **(percentiles_us(lat) if lat.size else {}),
            }
        finally:
            with contextlib.suppress(Exception):
                ex.shutdown()
            plant.destroy_node()
            rclpy.try_shutdown(context=ctx)
            self.children.stop()
        return res

    # -- recorder ----------------------------------------------------------------------------
    def _burst(self, n: int, ready: Callable[[Any], bool]) -> dict[str, float]:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from bridge_msgs.msg import AnchorageState

        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        node = rclpy.create_node("bench_burst", context=ctx)
        pub = node.create_publisher(AnchorageState, "/bench/burst", burst_qos())
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        try:
            if not spin_until(ex, lambda: ready(pub), 30.0, 0.05):
                raise RuntimeError("burst: the subscriber did not connect in 30 s")
            spin_until(ex, lambda: False, 1.0, 0.1)
            msg = AnchorageState()
            msg.cable_id = "a_left"
            t0 = time.perf_counter()
            for i in range(n):
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(i, 1000)
                msg.displacement_m = float(i)
                pub.publish(msg)
            t1 = time.perf_counter()
            spin_until(ex, lambda: False, 3.0, 0.1)  # let reliable resends finish
        finally:
            ex.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=ctx)
        return {"offered": n, "publish_s": t1 - t0, "offered_per_s": n / (t1 - t0)}

    def recorder(self, n: int) -> dict[str, Any]:
        from mcap.reader import make_reader

        from bridge_bringup.runner import executable_path

        self.say(f"recorder under a burst of {n} AnchorageState messages")
        bag = self.logdir / "burst_bag"
        rec = self.children.start(
            [
                str(executable_path("bridge_monitor", "record")),
                "-o",
                str(bag),
                "-q",
                "/bench/burst",
                "--ros-args",
                "-r",
                "__node:=bench_recorder",
            ],
            self.logdir / "recorder.log",
        )
        offered = self._burst(n, lambda pub: pub.get_subscription_count() > 0)
        os.killpg(rec.pid, signal.SIGINT)
        try:
            rec.wait(timeout=30)
        finally:
            self.children.stop()
        times = []
        for f in sorted(bag.glob("*.mcap")):
            with open(f, "rb") as fh:
                for _schema, channel, message in make_reader(fh).iter_messages():
                    if channel.topic == "/bench/burst":
                        times.append(message.log_time)
        times.sort()
        res = {"received": len(times), **offered, **intake_rate(np.asarray(times) * 1e-9)}
        self.say("bare raw subscriber under the same burst")
        out = self.logdir / "sink.json"
        with open(out, "w") as fh:
            sink = self.children.start(
                self.child_argv("--role", "sink"), self.logdir / "sink.log", stdout=fh
            )
        offered = self._burst(n, lambda pub: pub.get_subscription_count() > 0)
        try:
            sink.wait(timeout=60)
        finally:
            self.children.stop()
        data = json.loads(out.read_text().strip().splitlines()[-1])
        base = {"received": data["n"], **offered, **intake_rate(np.asarray(data["times"]))}
        return {"recorder": res, "bare": base}


# -- report ----------------------------------------------------------------------------------
def machine() -> dict[str, str]:
    import importlib.metadata as md

    cpu = "?"
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    mem = "?"
    with contextlib.suppress(OSError):
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f"{kb / 2**20:.1f} GiB"

    def ver(name: str) -> str:
        try:
            return md.version(name)
        except md.PackageNotFoundError:
            return "?"

    return {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "nproc": str(os.cpu_count()),
        "cpu": cpu,
        "ram": mem,
        "python": platform.python_version(),
        "kernel": platform.release(),
        "rclpy": ver("ros-jazzy-rclpy"),
        "rmw": f"{os.environ.get('RMW_IMPLEMENTATION')} "
        f"{ver('ros-jazzy-rmw-fastrtps-cpp')} (Fast DDS {ver('ros-fastrtps')})",
        "ros_distro": os.environ.get("ROS_DISTRO", "?"),
    }


def load() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def machine_line(m: dict[str, str]) -> str:
    """One line on the machine (of machine()): cores, CPU, RAM, versions, date."""
    return (
        f"machine: {m['nproc']} cores, {m['cpu']}, {m['ram']} RAM, Python {m['python']}, rclpy "
        f"{m['rclpy']} (ROS {m['ros_distro']}), {m['rmw']}; {m['date']}"
    )


def print_table(r: dict[str, Any], out: Any = sys.stdout) -> None:
    def w(line: str = "") -> None:
        print(line, file=out)

    w(machine_line(r["machine"]))
    w(f"load average (1/5/15 min): start {r['load_start']}, end {r['load_end']}")
    w()
    w("ping-pong round trip, 2 processes (AnchorageState -> TendonCommand, reliable)")
    w("| executor | n | p50 us | p99 us | max us | mean us | lost |")
    w("|---|---|---|---|---|---|---|")
    for kind, p in r["pingpong"].items():
        if "error" in p:
            w(f"| {kind} | failed: {p['error']} |")
            continue
        w(
            f"| {kind} | {p['n']} | {p['p50_us']:.0f} | {p['p99_us']:.0f} | {p['max_us']:.0f} "
            f"| {p['mean_us']:.0f} | {p['lost']} |"
        )
    base = r["pingpong"].get("single", {})
    w()
    w(
        f"lockstep at {RATE_HZ:g} Hz, Bridge 2, {WIND_MPS:g} m/s, acceleration feedback "
        "(steps after the first 50)"
    )
    w(
        "| graph | steps | steps/s | x real time | us/step | step / RTT p50 (single) "
        "| step / RTT p50 (same executor) | vs simulator | timeouts |"
    )
    w("|---|---|---|---|---|---|---|---|---|")
    sim = r["lockstep"].get("in-process simulator (no ROS)")
    for name, s in r["lockstep"].items():
        if "error" in s:
            w(f"| {name} | failed: {s['error']} |")
            continue
        rtt50 = s["step_us"] / base["p50_us"] if "p50_us" in base else float("nan")
        same = r["pingpong"].get("events" if "events" in name else "single", {})
        rttm = s["step_us"] / same["p50_us"] if "p50_us" in same else float("nan")
        vs = s["steps_per_s"] / sim["steps_per_s"] if sim and "steps_per_s" in sim else 1.0
        w(
            f"| {name} | {s['steps']} | {s['steps_per_s']:.0f} | {s['x_realtime']:.2f} | "
            f"{s['step_us']:.0f} | {rtt50:.2f} | {rttm:.2f} | {vs:.3f} | {s['timeouts']} |"
        )
    w()
    w(
        "realtime (plant clock_mode realtime + 4 tendon processes): sensor-to-ram latency = "
        "plant's command age"
    )
    w(f"(after the first {WARM_S:g} s; the first second's max latency and missed steps beside)")
    w(
        "| rate Hz | executors | steps | p50 ms | p99 ms | max ms | missed steps | "
        "commands matched | p99 / RTT p99 (same executor) | 1st s: max ms, missed |"
    )
    w("|---|---|---|---|---|---|---|---|---|---|")
    for s in r["realtime"]:
        if "error" in s:
            w(f"| {s.get('rate_hz')} | {s.get('executor')} | failed: {s['error']} |")
            continue
        same = r["pingpong"].get(s["executor"], {})
        ratio = s["p99_us"] / same["p99_us"] if "p99_us" in same and "p99_us" in s else float("nan")
        w(
            f"| {s['rate_hz']:g} | {s['executor']} | {s['steps']} | "
            f"{s.get('p50_us', float('nan')) / 1e3:.3f} | "
            f"{s.get('p99_us', float('nan')) / 1e3:.3f} | {s.get('max_us', float('nan')) / 1e3:.3f}"
            f" | {s['missed_steps']} | {s['commands_matched']}/{s['commands_expected']} | "
            f"{ratio:.2f} | {s['warmup_max_us'] / 1e3:.1f}, {s['warmup_missed']} |"
        )
    w()
    rec = r.get("recorder", {})
    if "error" in rec:
        w(f"recorder: failed: {rec['error']}")
    elif rec:
        w("recorder under a burst (AnchorageState, reliable, keep-last 10000)")
        w(
            "| subscriber | offered | offered/s | received | received/s first-last | "
            "received/s middle 80 % | vs bare (middle 80 %) |"
        )
        w("|---|---|---|---|---|---|---|")
        bare = rec["bare"].get("per_s_mid80", float("nan"))
        for name in ("recorder", "bare"):
            s = rec[name]
            w(
                f"| {'ros2 run bridge_monitor record' if name == 'recorder' else 'bare raw rclpy'}"
                f" | {s['offered']} | {s['offered_per_s']:.0f} | {s['received']} | "
                f"{s.get('per_s', float('nan')):.0f} | {s.get('per_s_mid80', float('nan')):.0f} "
                f"| {s.get('per_s_mid80', float('nan')) / bare:.2f} |"
            )


def report(
    r: dict[str, Any],
    t_start: float,
    table: Callable[[dict[str, Any]], None],
    logdir: Path,
    json_out: Path | None,
) -> int:
    """The end of a benchmark run: the load and the wall time (since t_start, monotonic s) into
    `r`, its table printed, `r` written as JSON to `json_out` if given; exit code 0."""
    r["load_end"] = load()
    r["wall_s"] = time.monotonic() - t_start
    table(r)
    print(f"\n(total {r['wall_s']:.0f} s; logs in {logdir})")
    if json_out:
        json_out.write_text(json.dumps(r, indent=1))
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_graph", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--steps",
        type=int,
        default=1600,
        help="lockstep plant steps per graph variant (default 1600 = 8 s at 200 Hz)",
    )
    p.add_argument("--pings", type=int, default=2000, help="ping-pong round trips (2000)")
    p.add_argument(
        "--realtime-s",
        type=float,
        default=8.0,
        help="simulated = wall seconds per realtime rate (8)",
    )
    p.add_argument("--burst", type=int, default=20000, help="recorder burst size (20000)")
    p.add_argument(
        "--only",
        default="pingpong,lockstep,realtime,recorder",
        help="comma-separated sections to run",
    )
    p.add_argument("--json", type=Path, help="also write the results as JSON here")
    p.add_argument("--role", choices=("ping", "pong", "sink"), help=argparse.SUPPRESS)
    p.add_argument("--executor", default="single", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.role == "pong":
        return role_pong(args.executor, max_s=120.0)
    if args.role == "ping":  # against a pong process started elsewhere: JSON on stdout
        rtt, lost = dds_ping(args.executor, args.pings)
        print(json.dumps({"rtt_s": rtt, "lost": lost}), flush=True)
        return 0
    if args.role == "sink":
        return role_sink("/bench/burst", idle_s=2.0, max_s=120.0)
    try:
        import rclpy  # noqa: F401

        import bridge_msgs.msg  # noqa: F401
    except ImportError as exc:
        print(
            f"bench_graph: error: {exc}; source /work/main/ros_ws/activate first", file=sys.stderr
        )
        return 2
    if args.steps < 100 or args.pings < 10 or args.realtime_s <= 0 or args.burst < 10:
        print(
            "bench_graph: error: --steps >= 100, --pings >= 10, --realtime-s > 0, --burst >= 10",
            file=sys.stderr,
        )
        return 2
    isolate_graph()
    only = set(args.only.split(","))
    b = Bench(args)
    r: dict[str, Any] = {
        "machine": machine(),
        "load_start": load(),
        "domain": os.environ["ROS_DOMAIN_ID"],
        "pingpong": {},
        "lockstep": {},
        "realtime": [],
    }
    t_start = time.monotonic()

    def guarded(fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except Exception as exc:  # one failed section must not lose the others' figures
            b.say(f"failed: {exc!r}")
            b.children.stop()
            return {"error": str(exc)[:120]}

    try:
        if "pingpong" in only:
            for kind in ("single", "events"):
                r["pingpong"][kind] = guarded(lambda k=kind: b.pingpong(k, args.pings))
        if "lockstep" in only:
            ls = r["lockstep"]
            ls["in-process simulator (no ROS)"] = guarded(lambda: b.simulator(args.steps))
            for full in (False, True):
                tag = "plant+4 tendons" + ("+monitor+supervisor" if full else "")
                ls[f"processes, single: {tag}"] = guarded(
                    lambda f=full: b.lockstep_processes(args.steps, f)
                )
                if not full:
                    ls[f"processes, events: {tag}"] = guarded(
                        lambda f=full: b.lockstep_processes(args.steps, f, "events")
                    )
                    ls[f"processes, events: {tag}, tendons on /clock"] = guarded(
                        lambda f=full: b.lockstep_processes(args.steps, f, "events", True)
                    )
                for kind in ("single", "events"):
                    ls[f"1 process, {kind}: {tag}"] = guarded(
                        lambda k=kind, f=full: b.lockstep_one_process(args.steps, k, f)
                    )
        if "realtime" in only:
            for hz, kind in (
                (100.0, "single"),
                (200.0, "single"),
                (500.0, "single"),
                (200.0, "events"),
            ):
                res = guarded(lambda h=hz, k=kind: b.realtime(h, args.realtime_s, k))
                res.setdefault("rate_hz", hz)
                res.setdefault("executor", kind)
                r["realtime"].append(res)
        if "recorder" in only:
            r["recorder"] = guarded(lambda: b.recorder(args.burst))
    except KeyboardInterrupt:
        b.say("interrupted")
    finally:
        b.children.stop()
        removed = b.children.clean_shm()
        if removed:
            b.say(f"removed {len(removed)} stale /dev/shm/fastrtps_* files")
    return report(r, t_start, print_table, b.logdir, args.json)


if __name__ == "__main__":
    sys.exit(main())
