"""The entry-point body shared by the project's spinning nodes (tendon, supervisor, monitor).

Imports rclpy, so it is for node modules only (the plain modules never import it).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

from rclpy.executors import ExternalShutdownException

from bridge_graph import realtime, spinning


def spin_node(make_node: Callable[[], Any], label: str, args: list[str] | None = None) -> None:
    """Init rclpy, build the node, start() it if it has one, spin until Ctrl-C or SIGTERM, shut
    down (bridge_graph.spinning: the EventsExecutor unless BRIDGE_EXECUTOR says otherwise). A
    node with a ``realtime_priority`` parameter gets its process under SCHED_FIFO first
    (bridge_graph.realtime).

    A node refused at construction (an invalid parameter) or at start() (a ValueError, e.g.
    gains outside eq 135), or an unknown BRIDGE_EXECUTOR, prints one line ``LABEL: reason`` and
    exits with code 2.
    """
    try:
        kind = spinning.executor_kind()
    except ValueError as err:
        print(f"{label}: {err}", file=sys.stderr)
        sys.exit(2)
    stop = spinning.StopRequest().install()
    spinning.init(sys.argv if args is None else args)
    node = None
    executor = spinning.make_executor(kind)
    code = 0
    try:
        try:
            node = make_node()
        except Exception as err:  # invalid parameter value on the command line or in a file
            print(f"{label}: {err}", file=sys.stderr)
            code = 2
            return
        realtime.freeze_heap()  # before start(): its timers are due from there
        if hasattr(node, "start"):
            try:
                node.start()
            except ValueError as err:
                print(f"{label}: {err}", file=sys.stderr)
                code = 2
                return
        spinning.enter_realtime(node)
        executor.add_node(node)
        spinning.announce(node, kind)
        spinning.spin(executor, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        spinning.close(executor, [node] if node is not None else [])
        if code:
            sys.exit(code)
