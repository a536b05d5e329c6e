"""Run several nodes of a scenario in one OS process, on one executor.

    python -m bridge_plant.node_group GROUP.json --main NAME

GROUP.json lists {"name", "node_class": "module:Class", "args": [--ros-args ...]}. Each class
is built with ``cli_args`` (its name, parameters and remaps); a node with a ``start()`` method
is started after all are built. The process ends when the main node's ``finished`` attribute
becomes true (or on SIGINT), with the main node's ``exit_code``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
from pathlib import Path

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor


def load_class(path: str) -> type:
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bridge_plant.node_group")
    parser.add_argument("spec", type=Path)
    parser.add_argument("--main", required=True)
    args = parser.parse_args(argv)
    specs = json.loads(args.spec.read_text())
    rclpy.init()
    nodes = {}
    code = 0
    try:
        for spec in specs:
            cls = load_class(spec["node_class"])
            try:
                nodes[spec["name"]] = cls(cli_args=spec["args"])
            except (ParameterException, ValueError) as exc:
                print(f"node_group: error: node {spec['name']}: {exc}", file=sys.stderr)
                return 2
        if os.environ.get("BRIDGE_EXECUTOR") == "events":
            from rclpy.experimental import EventsExecutor

            executor = EventsExecutor()
        else:
            executor = SingleThreadedExecutor()
        for node in nodes.values():
            executor.add_node(node)
        for node in nodes.values():
            if hasattr(node, "start"):
                node.start()
        main_node = nodes[args.main]
        while rclpy.ok() and not getattr(main_node, "finished", False):
            executor.spin_once(timeout_sec=0.1)
        code = int(getattr(main_node, "exit_code", 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in nodes.values():
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
