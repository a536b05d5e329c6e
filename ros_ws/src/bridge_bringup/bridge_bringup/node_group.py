"""Run several nodes of a scenario in one OS process, on one executor.

    python -m bridge_bringup.node_group GROUP.json [--main NAME]
        [--executor events|single_threaded] [--record BAG_DIR [--progress]] [--namespace NAME]

(--executor defaults to BRIDGE_EXECUTOR, else events: bridge_graph.spinning.)

GROUP.json lists {"name", "node_class": "module:Class", "args": [--ros-args ...]}. Each class
is built with ``cli_args`` (its name, parameters and remaps); a node with a ``start()`` method
is started after all are built. With --record, bridge_monitor's recorder runs on the same
executor (so a lockstep graph can never outrun it) and its bag is closed at the end, also on
SIGINT or SIGTERM, once it has written what was already queued for it (as `ros2 bag record`
does: recorder_node.drain_queued); with --namespace it records beneath that namespace, as the
nodes' own arguments place them; with --progress it reports how far it has written, for a
lockstep plant in another process to wait on (bridge_plant.recorder_pacing). The process ends
when the main node's ``finished`` attribute becomes true, with the main node's ``exit_code``;
without --main (a group of observers) it runs until it is stopped, then runs what has
already reached it and flushes its nodes (the monitor applies what it holds and publishes its
last statuses, as the main node's group does at its end) before the recorder is drained.
SIGINT and SIGTERM only ask the loop to stop (rclpy's own signal handler is off): no
exception is raised inside a callback, and the nodes are destroyed before the context shuts
down, so a stopped group writes no traceback.

The EventsExecutor (rclpy.experimental) is about three times faster here than the
single-threaded one for a lockstep graph. The group runs the graph's callbacks in batches of
BATCH_PERIOD_S of wall time (bridge_graph.spinning.Batches, which says why not spin()); a
free-running plant (no tendon to wait for) steps between short runs of spin_once instead. The
recorder's raw subscriptions need the single-threaded executor: it gets its own, drained
between two batches.
"""

from __future__ import annotations

import argparse
import faulthandler
import importlib
import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from bridge_graph import realtime, spinning
from bridge_graph.contract import namespace_remaps
from bridge_monitor import bag_types, bag_writer
from bridge_monitor.recorder_node import Recorder, RecorderDrain, TopicFilter, drain_queued

#: Wall time of one batch of graph callbacks (s, spinning.Batches): the recorder is drained and
#: a stop request seen between two batches. An idle group (observers waiting for a plant that
#: waits for this recorder's progress) still drains its recorder that often.
BATCH_PERIOD_S = 0.02
#: Graph callbacks taken between two batches of a free-running plant (no tendon to wait for).
FREE_RUN_SPINS = 64
#: A group without a main node, once stopped, runs what has reached it until nothing comes for
#: SETTLE_QUIET_S, at most SETTLE_MAX_S (wall s; its nodes' own timers are 1 s or slower).
SETTLE_QUIET_S = 0.1
SETTLE_MAX_S = 3.0


def settle(executor: Any, quiet_s: float = SETTLE_QUIET_S, max_s: float = SETTLE_MAX_S) -> None:
    """Run the callbacks already due: spin_once until one waits quiet_s (wall s) with nothing
    to run, at most max_s."""
    end = time.monotonic() + max_s
    while time.monotonic() < end:
        start = time.monotonic()
        executor.spin_once(timeout_sec=quiet_s)
        if time.monotonic() - start >= quiet_s:
            return


def load_class(path: str) -> type:
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bridge_bringup.node_group")
    parser.add_argument("spec", type=Path)
    parser.add_argument("--main", help="the node whose end ends the group (default: none)")
    parser.add_argument("--executor", choices=spinning.EXECUTORS, default=None)
    parser.add_argument("--record", type=Path, help="record the graph into this new bag folder")
    parser.add_argument("--namespace", default="", help="the graph's ROS namespace (recorder)")
    parser.add_argument(
        "--progress", action="store_true", help="the recorder reports how far it has written"
    )
    args = parser.parse_args(argv)
    try:
        kind = args.executor or spinning.executor_kind()
    except ValueError as exc:
        print(f"node_group: error: {exc}", file=sys.stderr)
        return 2
    specs = json.loads(args.spec.read_text())
    stop = spinning.StopRequest().install()
    faulthandler.register(signal.SIGUSR1)  # `kill -USR1 PID`: the stacks, into the log
    spinning.init([])
    nodes: dict[str, Node] = {}
    writer = None
    code = 0
    try:
        recorder = None
        if args.record is not None:
            try:
                writer = bag_writer.BagWriter(args.record)
                writer.open()
            except bag_types.BagError as exc:
                print(f"node_group: error: {exc}", file=sys.stderr)
                return 2
            recorder = Recorder(
                writer,
                TopicFilter(),
                graph_topics=True,
                cli_args=["--ros-args", *namespace_remaps(args.namespace)],
                progress=args.progress,
            )
            nodes["recorder"] = recorder
        for spec in specs:
            cls = load_class(spec["node_class"])
            try:
                nodes[spec["name"]] = cls(cli_args=spec["args"])
            except (ParameterException, ValueError) as exc:
                print(f"node_group: error: node {spec['name']}: {exc}", file=sys.stderr)
                return 2
        for name, node in nodes.items():
            if node.has_parameter(realtime.PARAMETER):
                priority = node.get_parameter(realtime.PARAMETER).value
                if priority:
                    print(
                        f"node_group: warning: node {name}: {realtime.PARAMETER} {priority} is "
                        "not applied in a node group, whose one process serves several nodes "
                        "(in single_process the monitor and the recorder too; run the "
                        "scenario with grouping processes)",
                        file=sys.stderr,
                        flush=True,
                    )
        # The recorder gets a single-threaded executor of its own (its raw subscriptions do not
        # work on the EventsExecutor), drained in the same loop, so that it always keeps up.
        rec_executor = None
        if recorder is not None:
            rec_executor = SingleThreadedExecutor()
            rec_executor.add_node(recorder)
        drain = None
        if rec_executor is not None and recorder is not None:
            drain = RecorderDrain(rec_executor, recorder)
        executor = spinning.make_executor(kind)
        print(f"node_group: executor: {kind} ({spinning.EXECUTOR_ENV} chooses)", flush=True)
        for node in nodes.values():
            if rec_executor is None or node is not recorder:
                executor.add_node(node)
        realtime.freeze_heap()  # before start(): a realtime plant's ticks are due from there
        for node in nodes.values():
            if hasattr(node, "start"):
                node.start()
        if args.main is not None and args.main not in nodes:
            print(f"node_group: error: --main {args.main}: no such node", file=sys.stderr)
            return 2
        # the spec's node class, duck-typed (free_run_batch); None: run until stopped
        main_node: Any = None if args.main is None else nodes[args.main]
        graph_nodes = [n for n in nodes.values() if n is not recorder]
        if not graph_nodes:
            print("node_group: error: the group has no node to run", file=sys.stderr)
            return 2
        batches = spinning.Batches(executor, main_node or graph_nodes[0], BATCH_PERIOD_S)
        while (
            not stop.requested
            and rclpy.ok()
            and not getattr(main_node, "finished", False)
            and (recorder is None or recorder.failure is None)
        ):
            if getattr(main_node, "free_running", False):
                # nothing waits on the graph's callbacks: take the ready ones, then step
                for _ in range(FREE_RUN_SPINS):
                    executor.spin_once(timeout_sec=0.0)
                main_node.free_run_batch()
            else:
                batches.spin()
            if drain is not None:
                drain()
        code = int(getattr(main_node, "exit_code", 0))
        batches.destroy()
        if main_node is None:
            # observers, stopped (by the runner at the end of a run): first what has reached
            # them, then the end of their data (the monitor's last statuses), as in one group
            settle(executor)
        if main_node is None or getattr(main_node, "finished", False):
            for node in nodes.values():  # the plant: its last samples acknowledged; the
                if hasattr(node, "flush"):  # monitor: its buffered samples applied
                    node.flush()
        if recorder is not None and recorder.failure is not None:
            print(f"node_group: error: recorder: {recorder.failure}", file=sys.stderr)
            return 1
        if recorder is not None:  # what is still queued for it, also when asked to stop
            assert rec_executor is not None  # a recorder has its executor
            drain_queued(rec_executor, recorder)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if recorder is not None:
            recorder.close()
        for node in nodes.values():
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
