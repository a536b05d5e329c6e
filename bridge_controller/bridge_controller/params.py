"""Tendon parameters: one table of names, defaults, ranges and meanings, and the YAML file.

The same table declares the tendon node's ROS parameters (with descriptors and ranges) and
builds TendonConfig objects for the in-process simulator, so a parameter means the same thing
in both. ``config/tendons.yaml`` (package data) is a standard ROS 2 parameter file: a ``/**``
section shared by the four tendons and one ``tendon_<cable>`` section per cable; it can be
passed to the node with ``--params-file`` and read here with ``tendon_configs()``.

Plain Python: no rclpy.
"""

from __future__ import annotations

import importlib.resources
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from bridge_graph.contract import CABLES

from .dither import DitherConfig, default_bands
from .tendon import SimulatorTendon, TendonConfig, TendonController


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default (its type is the parameter's type), meaning with units,
    an inclusive numeric range (lo, hi) or None, and allowed string values or None.
    read_only parameters take effect at configure time; the others may change at run time."""

    name: str
    default: Any
    description: str
    range: tuple[float, float] | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False


INF = math.inf

#: Every parameter of a tendon node (the controller's own and the node's I/O).
PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("cable", "a_left", "stay cable id", choices=CABLES, read_only=True),
    ParamSpec(
        "input_type",
        "anchorage",
        "input message: bridge_msgs/AnchorageState or sensor_msgs/Imu",
        choices=("anchorage", "imu"),
        read_only=True,
    ),
    ParamSpec("input_topic", "", "input topic; empty = /bridge/anchorage/<cable>", read_only=True),
    ParamSpec(
        "command_topic", "", "output topic; empty = /bridge/tendon/<cable>/command", read_only=True
    ),
    ParamSpec(
        "input_qos",
        "reliable",
        "input QoS reliability (best_effort for sensor drivers)",
        choices=("reliable", "best_effort"),
        read_only=True,
    ),
    ParamSpec("input_depth", 100, "input QoS keep-last depth", range=(1, 10000), read_only=True),
    ParamSpec(
        "imu_axis",
        "z",
        "IMU linear_acceleration axis that is vertical",
        choices=("x", "y", "z"),
        read_only=True,
    ),
    ParamSpec(
        "imu_sign", 1.0, "+1 if that axis points up, -1 if down", range=(-1.0, 1.0), read_only=True
    ),
    ParamSpec(
        "imu_gravity_mps2",
        0.0,
        "gravity to remove from the IMU axis reading, m/s^2 (0 if the driver removes it)",
        range=(0.0, 20.0),
        read_only=True,
    ),
    ParamSpec(
        "use_measured_tension",
        True,
        "use stay_tension_n for slack protection (NaN in a message = no load cell)",
    ),
    ParamSpec(
        "sensor",
        "acceleration",
        "sensor operator L_i (eq 11)",
        choices=("displacement", "velocity", "acceleration"),
        read_only=True,
    ),
    ParamSpec(
        "gain_form",
        "nondimensional",
        "gains as eps/tau (eq 134, with omega_f_radps) or direct r1_per_s/r0",
        choices=("nondimensional", "direct"),
    ),
    ParamSpec("eps", 0.1, "eps = R1 / w_f (eq 134), >= 0", range=(0.0, 1000.0)),
    ParamSpec("tau", 10.0, "tau = R0i w_f^2 (eq 134); sign per eq 135", range=(-1e6, 1e6)),
    ParamSpec(
        "omega_f_radps", 8.589, "torsional frequency w_f of eq 134, rad/s", range=(1e-3, 1000.0)
    ),
    ParamSpec("r1_per_s", 0.8589, "loop gain R1, 1/s (gain_form direct)", range=(0.0, 1e5)),
    ParamSpec(
        "r0",
        0.13556,
        "R0i = P_i / R (unit per sensor: 1, s, s^2; gain_form direct)",
        range=(-1e6, 1e6),
    ),
    ParamSpec(
        "hold", "foh", "servo input hold between samples", choices=("foh", "zoh"), read_only=True
    ),
    ParamSpec(
        "ram_output",
        "interval_mean",
        "commanded value: mean of S over the held interval or the servo state S_k",
        choices=("interval_mean", "state"),
        read_only=True,
    ),
    ParamSpec(
        "derive_from",
        "",
        "empty: use the sensor's measured quantity; else differentiate "
        "this lower quantity (filtered)",
        choices=("", "displacement", "velocity"),
        read_only=True,
    ),
    ParamSpec(
        "derivative_filter_s",
        0.05,
        "derivative filter time constant, s",
        range=(1e-4, 10.0),
        read_only=True,
    ),
    ParamSpec("stroke_m", 0.5, "ram stroke limit |S|, m", range=(1e-6, 10.0)),
    ParamSpec("velocity_mps", 0.5, "ram velocity limit |dS/dt|, m/s", range=(1e-6, 100.0)),
    ParamSpec(
        "t0_n",
        2.772e6,
        "dead-load stay tension T0, N (0 disables slack protection)",
        range=(0.0, 1e9),
    ),
    ParamSpec(
        "stay_stiffness_npm", 3.0162e7, "stay axial stiffness E0 A0 / l0, N/m", range=(0.0, 1e12)
    ),
    ParamSpec("sin_phi", 0.5547, "sine of the stay angle phi", range=(1e-3, 1.0)),
    ParamSpec("slack_fraction", 0.8, "keep |dT| <= slack_fraction T0", range=(1e-3, 1.0)),
    ParamSpec(
        "watchdog_timeout_s", 0.5, "no valid sample for this long -> FAULT, s", range=(1e-3, 3600.0)
    ),
    ParamSpec(
        "neutral_ramp_s", 2.0, "shortest return of the ram to neutral, s", range=(1e-3, 3600.0)
    ),
    ParamSpec("recovery_samples", 3, "valid samples that end a FAULT", range=(1, 100000)),
    ParamSpec(
        "dither_bending_rms_m",
        0.0,
        "probe dither: RMS of the bending multisine at this ram (all rams in phase), m; 0 = off",
        range=(0.0, 0.1),
    ),
    ParamSpec(
        "dither_torsion_rms_m",
        0.0,
        "probe dither: RMS of the torsion multisine at this ram (left +, right -), m; 0 = off",
        range=(0.0, 0.1),
    ),
    ParamSpec(
        "dither_period_s",
        50.0,
        "probe dither period (line spacing 1/period), s",
        range=(1.0, 3600.0),
    ),
    ParamSpec(
        "dither_bending_lo_hz", 0.728, "bending dither band low edge, Hz", range=(0.0, 100.0)
    ),
    ParamSpec(
        "dither_bending_hi_hz", 0.890, "bending dither band high edge, Hz", range=(0.0, 100.0)
    ),
    ParamSpec(
        "dither_torsion_lo_hz", 1.285, "torsion dither band low edge, Hz", range=(0.0, 100.0)
    ),
    ParamSpec(
        "dither_torsion_hi_hz", 1.449, "torsion dither band high edge, Hz", range=(0.0, 100.0)
    ),
    ParamSpec("dither_fade_s", 10.0, "dither fade-in after activation, s", range=(0.0, 3600.0)),
    ParamSpec(
        "watchdog_period_s",
        0.05,
        "watchdog timer period (node clock), s",
        range=(1e-3, 60.0),
        read_only=True,
    ),
    ParamSpec(
        "diagnostics_period_s", 1.0, "/diagnostics period, s", range=(0.01, 3600.0), read_only=True
    ),
    ParamSpec("auto_configure", True, "configure the lifecycle node at start", read_only=True),
    ParamSpec(
        "auto_activate",
        False,
        "also activate it at start (else the supervisor does)",
        read_only=True,
    ),
)

SPECS: dict[str, ParamSpec] = {p.name: p for p in PARAMETERS}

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
)


def defaults() -> dict[str, Any]:
    """All parameters at their defaults."""
    return {p.name: p.default for p in PARAMETERS}


def check_value(name: str, value: Any) -> None:
    """Raise ValueError with one clear line if value is not valid for parameter `name`."""
    spec = SPECS.get(name)
    if spec is None:
        raise ValueError(f"unknown tendon parameter {name!r}")
    if spec.choices is not None and value not in spec.choices:
        raise ValueError(f"{name}={value!r}: expected one of {', '.join(map(repr, spec.choices))}")
    if spec.range is not None:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{name}={value!r}: expected a number")
        lo, hi = spec.range
        if not (math.isfinite(value) and lo <= value <= hi):
            raise ValueError(f"{name}={value!r}: expected a number in [{lo:g}, {hi:g}]")


def config_from_params(values: Mapping[str, Any]) -> TendonConfig:
    """Build (and validate) a TendonConfig from parameter values (missing ones at defaults).

    Raises ValueError (UnstableGainsError for gains outside eq 135) with a clear message.
    """
    merged = defaults()
    merged.update(values)
    for name, value in values.items():
        check_value(name, value)
    kw = {name: merged[name] for name in CONTROLLER_PARAMS}
    kw["derive_from"] = kw["derive_from"] or None
    kw["recovery_samples"] = int(kw["recovery_samples"])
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
) -> dict[str, float]:
    """Tendon parameters of the default probe dither for a bridge's mode-1 frequencies (Hz):
    bands +-10 % around bending and +-6 % around torsion (the torsion band narrow, where its
    information on the near-flutter damping is; see dither.py)."""
    b, _ = default_bands(bending_hz, torsion_hz, 0.10)
    _, t = default_bands(bending_hz, torsion_hz, 0.06)
    return {
        "dither_bending_rms_m": bending_rms_m,
        "dither_torsion_rms_m": torsion_rms_m,
        "dither_period_s": period_s,
        "dither_bending_lo_hz": b[0],
        "dither_bending_hi_hz": b[1],
        "dither_torsion_lo_hz": t[0],
        "dither_torsion_hi_hz": t[1],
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
    }
