"""Tendon configurations from parameter values (the schema in bridge_controller.schema), and the
packaged parameter file.

config_from_params is the one route from parameter values to a TendonConfig: the tendon node,
the in-process simulator and the scenario checks all go through it, so a parameter means the
same thing, with the same default, in each. ``config/tendons.yaml`` (package data) is a
standard ROS 2 parameter file: a ``/**`` section shared by the four tendons and one
``tendon_<cable>`` section per cable; it can be passed to the node with ``--params-file`` and
read here with ``tendon_configs()``.

Plain Python: no rclpy.
"""

from __future__ import annotations

import importlib.resources
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from bridge_graph.contract import CABLES

from .dither import DitherConfig, default_bands, gain_band
from .schema import TENDON
from .tendon import SimulatorTendon, TendonConfig, TendonController

#: Parameters that are part of TendonConfig (the rest are the node's I/O).
CONTROLLER_PARAMS = (
    "sensor",
    "hold",
    "ram_output",
    "derive_from",
    "derivative_filter_s",
    "stroke_m",
    "velocity_mps",
    "t0_n",
    "stay_stiffness_npm",
    "sin_phi",
    "slack_fraction",
    "watchdog_timeout_s",
    "neutral_ramp_s",
    "recovery_samples",
    "max_stamp_lead_s",
    "resync_samples",
    "input_rate_hz",
)


def config_from_params(values: Mapping[str, Any]) -> TendonConfig:
    """Build (and validate) a TendonConfig from parameter values (missing ones at defaults).

    Raises ValueError (UnstableGainsError for gains outside eq 135) with a clear message.
    """
    merged = TENDON.merged(values)
    kw = {name: merged[name] for name in CONTROLLER_PARAMS}
    kw["derive_from"] = kw["derive_from"] or None
    kw["recovery_samples"] = int(kw["recovery_samples"])
    kw["resync_samples"] = int(kw["resync_samples"])
    if merged["gain_form"] == "nondimensional":
        kw.update(eps=merged["eps"], tau=merged["tau"], omega_f_radps=merged["omega_f_radps"])
    else:
        kw.update(
            r1_per_s=merged["r1_per_s"], r0=merged["r0"], omega_f_radps=merged["omega_f_radps"]
        )
    kw["dither"] = DitherConfig(
        bending_rms_m=merged["dither_bending_rms_m"],
        torsion_rms_m=merged["dither_torsion_rms_m"],
        period_s=merged["dither_period_s"],
        bending_band_hz=(merged["dither_bending_lo_hz"], merged["dither_bending_hi_hz"]),
        torsion_band_hz=(merged["dither_torsion_lo_hz"], merged["dither_torsion_hi_hz"]),
        fade_s=merged["dither_fade_s"],
        bending_gain_rms_m=merged["dither_bending_gain_rms_m"],
        torsion_gain_rms_m=merged["dither_torsion_gain_rms_m"],
        bending_gain_band_hz=(
            merged["dither_bending_gain_lo_hz"],
            merged["dither_bending_gain_hi_hz"],
        ),
        torsion_gain_band_hz=(
            merged["dither_torsion_gain_lo_hz"],
            merged["dither_torsion_gain_hi_hz"],
        ),
    )
    cfg = TendonConfig(**kw)
    cfg.validate()
    return cfg


def default_config_path() -> Path:
    """The packaged config/tendons.yaml."""
    return Path(str(importlib.resources.files("bridge_controller") / "config" / "tendons.yaml"))


def load_tendon_yaml(path: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """Per-cable parameter values from a ROS 2 parameter file (``/**`` merged under each
    ``tendon_<cable>`` section; sections are matched by their ``cable`` value or name)."""
    p = Path(path) if path is not None else default_config_path()
    with open(p, encoding="utf-8") as fh:
        doc = yaml.safe_load(fh) or {}
    if not isinstance(doc, dict):
        raise ValueError(f"{p}: expected a ROS 2 parameter file (a mapping of node names)")

    def section(key: str) -> dict[str, Any]:
        node = doc.get(key) or {}
        return dict(node.get("ros__parameters") or {})

    shared = section("/**")
    out: dict[str, dict[str, Any]] = {}
    for key in doc:
        if key == "/**":
            continue
        own = section(key)
        cable = own.get("cable", key.lstrip("/").removeprefix("tendon_"))
        if cable not in CABLES:
            raise ValueError(f"{p}: section {key!r} is not a tendon (cable {cable!r})")
        out[cable] = {**shared, **own, "cable": cable}
    for cable in CABLES:
        out.setdefault(cable, {**shared, "cable": cable})
    return out


def tendon_configs(
    path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> dict[str, TendonConfig]:
    """TendonConfig per cable from the YAML file, with `overrides` applied to all four."""
    per_cable = load_tendon_yaml(path)
    return {
        cable: config_from_params({**values, **(overrides or {})})
        for cable, values in per_cable.items()
    }


def simulator_tendons(
    overrides: Mapping[str, Any] | None = None,
    path: str | Path | None = None,
    active: bool = True,
) -> list[SimulatorTendon]:
    """Four TendonControllers (CABLES order) wrapped for the in-process simulator's protocol.

    overrides apply to all four (e.g. sensor, eps, tau, omega_f_radps and the bridge's t0_n,
    stay_stiffness_npm, sin_phi); the rest comes from the YAML file (default: the packaged one).
    """
    cfgs = tendon_configs(path, overrides)
    return [SimulatorTendon(TendonController(cfgs[c], c), active=active) for c in CABLES]


def dither_parameters(
    bending_hz: float,
    torsion_hz: float,
    bending_rms_m: float = 0.003,
    torsion_rms_m: float = 0.006,
    period_s: float = 50.0,
    bending_gain_rms_m: float = 0.008,
    torsion_gain_rms_m: float = 0.004,
) -> dict[str, float]:
    """Tendon parameters of the default probe dither for a bridge's mode-1 frequencies (Hz):
    resonance bands +-10 % around bending and +-6 % around torsion (the torsion band narrow,
    where its information on the near-flutter damping is), and both patterns' gain bands
    (`dither.gain_band`) above them. The amplitudes are those measured for Bridge 2 under the
    main job's acceleration law (BENCHMARKS.md, "The monitor under control"): 3 / 6 mm in the
    resonance bands, 8 / 4 mm in the gain bands."""
    b, _ = default_bands(bending_hz, torsion_hz, 0.10)
    _, t = default_bands(bending_hz, torsion_hz, 0.06)
    g = gain_band(t, torsion_hz)
    return {
        "dither_bending_rms_m": bending_rms_m,
        "dither_torsion_rms_m": torsion_rms_m,
        "dither_period_s": period_s,
        "dither_bending_lo_hz": b[0],
        "dither_bending_hi_hz": b[1],
        "dither_torsion_lo_hz": t[0],
        "dither_torsion_hi_hz": t[1],
        "dither_bending_gain_rms_m": bending_gain_rms_m,
        "dither_torsion_gain_rms_m": torsion_gain_rms_m,
        "dither_bending_gain_lo_hz": g[0],
        "dither_bending_gain_hi_hz": g[1],
        "dither_torsion_gain_lo_hz": g[0],
        "dither_torsion_gain_hi_hz": g[1],
    }


def tendon_law_fields(config: TendonConfig, r1_per_s: float, r0: float) -> dict[str, Any]:
    """The fields of a bridge_msgs/TendonLaw (without header and cable_id) for a tendon with
    this configuration and the gains (R1 in 1/s, R0i) its servo uses."""
    d = config.dither
    return {
        "sensor": config.sensor,
        "r1_per_s": float(r1_per_s),
        "r0": float(r0),
        "dither_period_s": float(d.period_s),
        "dither_bending_rms_m": float(d.bending_rms_m),
        "dither_torsion_rms_m": float(d.torsion_rms_m),
        "dither_bending_band_hz": [float(x) for x in d.bending_band_hz],
        "dither_torsion_band_hz": [float(x) for x in d.torsion_band_hz],
        "dither_bending_gain_rms_m": float(d.bending_gain_rms_m),
        "dither_torsion_gain_rms_m": float(d.torsion_gain_rms_m),
        "dither_bending_gain_band_hz": [float(x) for x in d.bending_gain_band_hz],
        "dither_torsion_gain_band_hz": [float(x) for x in d.torsion_gain_band_hz],
    }
