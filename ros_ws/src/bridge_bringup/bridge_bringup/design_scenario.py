"""The scenario `bridge-analyze design --write-scenario` writes: the chosen law on the node graph.

Built on the packaged storm scenario's nodes, at the design's constant wind, the tendons active
from the start; read back through the scenario loader, so that what is written is what
`bridge-run` runs.
"""

from __future__ import annotations

import copy
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from bridge_bringup.scenario import load_scenario
from bridge_controller.params import config_from_params
from bridge_controller.schema import TENDON
from bridge_plant import design as dz
from bridge_plant.bridge import Bridge


def design_scenario(
    bridge_arg: str,
    bridge: Bridge,
    d: dz.Design,
    c: dz.Constraints,
    duration_s: float = 600.0,
    seed: int = 1,
    rate_hz: float = 200.0,
) -> dict[str, Any]:
    """A scenario mapping (bridge_bringup.scenario's schema) running the law at the design wind.

    Built on the packaged storm scenario's nodes (plant, four tendons, monitor): constant wind
    c.wind_mps, the tendons active from the start (no supervisor), the tendon parameter file
    plus this law's parameters.
    """
    tmpl = yaml.safe_load(
        resources.files("bridge_bringup").joinpath("scenarios", "storm.yaml").read_text("utf-8")
    )
    preset = bridge_arg if bridge_arg in ("sitka", "flexible") else str(Path(bridge_arg).resolve())
    dz.tendon_parameters(bridge, d, c)  # the law is valid on this bridge (eq 135, ranges)
    tendon = {"time_source": "stamps", **dz.law_parameters(d, c)}
    nodes: dict[str, Any] = {}
    for name, spec in tmpl["nodes"].items():
        if name == "supervisor":
            continue
        spec = copy.deepcopy(spec)
        if name == "plant":
            p = spec["parameters"]
            p.pop("wind_schedule", None)
            p.update(wind_mps=float(c.wind_mps), seed=int(seed))
        elif name.startswith("tendon_"):
            spec["parameters"] = dict(tendon)
        nodes[name] = spec
    return {
        "name": f"design-{d.sensor}",
        "description": f"bridge-analyze design: {bridge.name} at a constant {c.wind_mps:g} m/s, "
        + dz.one_line_summary(d, c),
        "bridge": preset,
        "rate_hz": float(rate_hz),
        "duration_s": float(duration_s),
        "grouping": tmpl["grouping"],
        "executor": tmpl["executor"],
        "main": "plant",
        "clean_exit_codes": [0],
        "startup_timeout_s": tmpl["startup_timeout_s"],
        "record": True,
        "report": True,
        "nodes": nodes,
    }


def write_scenario(path: str | Path, mapping: dict[str, Any]) -> Path:
    """Write the scenario YAML and load it back with the scenario loader (raises on error)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    text = "# Written by bridge-analyze design; run with: bridge-run " + str(p) + "\n"
    p.write_text(text + yaml.safe_dump(mapping, sort_keys=False), encoding="utf-8")
    load_scenario(str(p))
    return p


def scenario_tendon_parameters(path: str | Path) -> dict[str, Any]:
    """The tendon parameters (bridge_controller.schema names only, derived ones included) of a
    scenario's tendon_a_left node, validated: what a tendon node would run with."""
    sc = load_scenario(str(path))
    node = next(n for n in sc.nodes if n.name == "tendon_a_left")
    values = {k: v for k, v in node.parameters.items() if k in TENDON}
    config_from_params(values)
    return values
