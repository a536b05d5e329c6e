"""Every node process and node group freezes its start-up heap before its nodes start
(bridge_graph.realtime.freeze_heap): a realtime plant's ticks are due from start(), and the
freeze's collection (tens of ms) after it made the first ticks late. Each entry point runs in
a child process whose node's start() reports how many objects were frozen by then."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

CHILD = """
import gc, json, sys
seen = []
def record(self):
    seen.append(gc.get_freeze_count())
    self.finished = True  # the plant's loop ends at once
    if ENTRY == "tendon":
        raise KeyboardInterrupt  # spin_node's clean stop
ENTRY, NAME, SPEC = sys.argv[1], sys.argv[2], sys.argv[3]
ros_args = ["--ros-args", "-r", f"__node:={NAME}"]
if ENTRY == "tendon":
    from bridge_controller import node_main, tendon_node
    tendon_node.TendonNode.start = record
    node_main.spin_node(lambda: tendon_node.TendonNode(), "tendon",
                        ["tendon", *ros_args, "-p", "cable:=a_left"])
else:
    from bridge_plant import plant_node
    plant_node.PlantNode.start = record
    realtime = ["-p", "clock_mode:=realtime"]
    if ENTRY == "plant":
        plant_node.main(["plant", *ros_args, *realtime])
    else:
        from bridge_bringup import node_group
        with open(SPEC, "w") as f:
            json.dump([{"name": "plant", "node_class": "bridge_plant.plant_node:PlantNode",
                        "args": [*ros_args, *realtime]}], f)
        node_group.main([SPEC, "--main", "plant"])
print("SEEN " + json.dumps(seen))
"""


@pytest.mark.parametrize("entry", ["plant", "tendon", "node_group"])
def test_the_heap_is_frozen_before_the_nodes_start(entry: str, tmp_path: Path) -> None:
    name = f"freeze_{entry}_{os.getpid()}"
    out = subprocess.run(
        [sys.executable, "-c", CHILD, entry, name, str(tmp_path / "spec.json")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("SEEN ")]
    assert lines, out.stdout + out.stderr
    (frozen,) = json.loads(lines[-1][len("SEEN ") :])
    assert frozen > 10_000, frozen  # the start-up's objects, already frozen at start()
