"""The parameter schema of the plant node.

One table: every parameter's name, default, meaning with units and range. The plant node
declares its ROS parameters from PLANT; the scenario loader checks a scenario's plant parameters
against it, and fills in the bridge, rate and duration it derives from the scenario (`derived`).
The ram guard's limits (bridge_plant.ram_guard) default to the tendons' own
(bridge_controller.schema.TENDON).
The per-channel sensor-noise values `noise.<channel>.<field>` default to the `sensor_noise`
preset's values (bridge_plant.sensors; the node declares them after reading the preset).

Plain Python: no rclpy.
"""

from __future__ import annotations

from bridge_controller.schema import TENDON
from bridge_graph.contract import COMMAND_LEASE_PARAM
from bridge_graph.realtime import CPU_LIMIT_PARAM, PRIORITY_PARAM
from bridge_graph.schema import NodeSchema, Param
from bridge_plant.ram_guard import MAX_COMMAND_AGE_S
from bridge_plant.sensors import CHANNEL_UNITS, CHANNELS, FIELDS, PRESETS


def noise_parameter(channel: str, field: str) -> str:
    """The plant node's parameter name of one sensor-noise value."""
    return f"noise.{channel}.{field}"


def realtime_priority_conflict(clock_mode: str, priority: int) -> str:
    """Why a plant in `clock_mode` cannot take this realtime_priority; empty when it can. The
    plant node refuses it at start, a scenario at load."""
    if clock_mode == "lockstep" and priority > 0:
        return (
            f"{PRIORITY_PARAM.name} {priority} needs clock_mode realtime: a lockstep plant runs "
            "flat out, and under SCHED_FIFO it would take a core from every other process for "
            f"the whole run (set {PRIORITY_PARAM.name} 0)"
        )
    return ""


def _off_is_false(value: object) -> object:
    """YAML reads an unquoted `off` as false: the preset 'off'."""
    return "off" if value is False else value


#: Every parameter of the plant node; all are read only (fixed for a run).
PLANT = NodeSchema(
    "plant",
    (
        Param(
            "preset",
            "flexible",
            "bridge preset: sitka, flexible, or a path to a preset YAML file",
            read_only=True,
            derived="preset",
        ),
        Param(
            "wind_mps",
            45.0,
            "constant mean wind at deck height, m/s (ignored with wind_schedule)",
            range=(0.0, 150.0),
            read_only=True,
        ),
        Param(
            "wind_schedule",
            "",
            "file of (time s, mean wind m/s at deck height) rows; empty = constant wind",
            read_only=True,
        ),
        Param("seed", 1, "buffeting seed", range=(0, 2**31 - 1), read_only=True),
        Param(
            "rate_hz",
            200.0,
            "sample rate, Hz",
            range=(1.0, 5000.0),
            read_only=True,
            derived="rate_hz",
        ),
        Param(
            "clock_mode",
            "lockstep",
            "lockstep (wait for the tendons' answers each step) or realtime (wall timer)",
            choices=("lockstep", "realtime"),
            read_only=True,
        ),
        PRIORITY_PARAM,
        CPU_LIMIT_PARAM,
        COMMAND_LEASE_PARAM,
        Param(
            "duration_s",
            0.0,
            "simulated duration, s; 0 runs until stopped",
            range=(0.0, 1e7),
            read_only=True,
            derived="duration_s",
        ),
        Param(
            "command_timeout_s",
            2.0,
            "lockstep: how long to wait for a tendon's answer before holding its last command "
            "(and for a recorder's progress before going on without it), s",
            range=(0.001, 600.0),
            read_only=True,
        ),
        Param(
            "startup_wait_s",
            10.0,
            "lockstep: how long to wait at start for the four tendons to appear; both modes: "
            "the longest wait for the startup_wait_for nodes, s",
            range=(0.0, 600.0),
            read_only=True,
        ),
        Param(
            "startup_wait_for",
            "",
            "names of nodes (comma-separated) to wait for before the first sample (realtime: "
            "these only, not the tendons): "
            "each must subscribe to every sample topic (e.g. a recorder on another host), but "
            "a tendon supervisor must reach every tendon's lifecycle services",
            read_only=True,
        ),
        Param(
            "recorder_max_lag_samples",
            200,
            "lockstep: the most samples the plant runs ahead of the last one a recorder that "
            "reports its progress (bridge_monitor record --progress) has written; 0: never "
            "wait for a recorder",
            range=(0, 5000),
            read_only=True,
        ),
        Param(
            "ram_stroke_m",
            TENDON.default("stroke_m"),
            "the ram guard's stroke limit |S|, m (default: the tendons' stroke_m)",
            range=TENDON.spec("stroke_m").range,
            read_only=True,
        ),
        Param(
            "ram_velocity_mps",
            TENDON.default("velocity_mps"),
            "the ram guard's velocity limit |dS/dt|, m/s (default: the tendons' velocity_mps)",
            range=TENDON.spec("velocity_mps").range,
            read_only=True,
        ),
        Param(
            "ram_hold_s",
            0.5,
            "the ram guard's safe state: hold the last valid position this long, s, then return "
            "to neutral",
            range=(0.0, 60.0),
            read_only=True,
        ),
        Param(
            "ram_neutral_ramp_s",
            TENDON.default("neutral_ramp_s"),
            "the ram guard's return to neutral (raised cosine), s",
            range=TENDON.spec("neutral_ramp_s").range,
            read_only=True,
        ),
        Param(
            "ram_max_command_age_s",
            MAX_COMMAND_AGE_S,
            "the ram guard refuses a command older than this (the plant's latest sample time "
            "minus the stamp of the sample it answers, or stamped this far ahead), and leaves "
            "one it follows once it is this old, s (default: beyond about 0.1 s of delay the "
            "main job's law harms the deck more than no control, bridge_plant.ram_guard)",
            range=(1e-3, 3600.0),
            read_only=True,
        ),
        Param(
            "sensor_noise",
            "off",
            f"sensor noise preset: {' or '.join(PRESETS)} (typical: datasheet-class structural "
            "instruments, bridge_plant.sensors); noise.<channel>.<field> override it",
            choices=PRESETS,
            read_only=True,
            coerce=_off_is_false,
        ),
        *(
            Param(
                noise_parameter(ch, field),
                0.0,
                f"{ch} sensor: {what}, {CHANNEL_UNITS[ch]}{per} (default: the sensor_noise "
                "preset's)",
                read_only=True,
            )
            for ch in CHANNELS
            for field, what, per in FIELDS
        ),
    ),
)

#: The per-channel noise parameters: {name: (channel, field)}.
NOISE_PARAMETERS: dict[str, tuple[str, str]] = {
    noise_parameter(ch, field): (ch, field) for ch in CHANNELS for field, _w, _p in FIELDS
}
