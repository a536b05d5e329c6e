"""Write an in-process simulator run as a rosbag2 (MCAP) bag of the lockstep graph's topics.

`run_to_bag` drives the time-domain plant and the tendon models in the order of the plant
node's lockstep mode and of `simulator.run_simulation`'s step engine, and writes, per
sample k (stamp t_k = bridge_graph.contract.sample_stamp_ns(k, rate)):

  /clock                              rosgraph_msgs/Clock
  /bridge/anchorage/<cable>           bridge_msgs/AnchorageState   (4 cables)
  /bridge/deck/midspan                bridge_msgs/DeckState
  /bridge/wind                        bridge_msgs/WindState
  /bridge/tendon/<cable>/command      bridge_msgs/TendonCommand    (4, stamped with t_k)

for k = 0 .. n (the lockstep plant publishes sample n and the tendons answer it before the run
ends; after a divergence, up to the last good sample), plus
  /bridge/monitor/status              bridge_msgs/MonitorStatus (every monitor_period_s of
                                      sample time, computed with bridge_monitor's MonitorCore)
  /diagnostics                        diagnostic_msgs/DiagnosticArray (the plant's status once
                                      per simulated second and at the end: ERROR on divergence;
                                      the monitor's entries with each MonitorStatus)
The sensor topics carry the plant's measured outputs (`Plant.outputs()`: with `sensor_noise`
on, what the noisy sensors report, as the plant node publishes them; the monitor is fed the
same). Every bag record's log time is the message's sample stamp (what a recorder stamping
with /clock writes). Control topics are never decimated: a replay needs every sample.

Passive runs (sensor none) write the commands an inactive tendon node publishes: S = 0,
dS/dt = 0, mode INACTIVE. Controller tendons write their Command (S, dS/dt, mode) as the tendon
node does. The "ideal" stand-ins have no velocity output: their dS/dt is the held ram's mean
velocity over the previous interval, (S_k - S_k-1) * rate, with mode ACTIVE.

Bags are written with bridge_monitor.bag_writer. The five per-sample message types have
fixed-size CDR layouts once their strings (frame ids, cable ids) are fixed per topic, so they are
packed with precompiled `struct` formats, each checked at start against bag_types' (rosbags')
serializer; that is what makes a 600 s run at 200 Hz (1.3 M messages) affordable.

No rclpy import.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype

from bridge_controller.params import tendon_law_fields
from bridge_graph.contract import (
    BRIDGE_FRAME,
    CABLES,
    CLOCK_TOPIC,
    DECK_FRAME,
    DECK_TOPIC,
    DIAGNOSTICS_TOPIC,
    MODE_ACTIVE,
    MODE_INACTIVE,
    MONITOR_STATUS_TOPIC,
    WIND_FRAME,
    WIND_TOPIC,
    anchorage_frame,
    anchorage_topic,
    command_topic,
    law_topic,
    s_to_stamp_ns,
    sample_stamp_ns,
    split_stamp,
    tendon_frame,
)
from bridge_monitor import bag_types, bag_writer
from bridge_monitor.bag_types import graph_topic_type as msgtype
from bridge_monitor.closed_loop_id import law_from_tendon_config
from bridge_monitor.monitor_core import MonitorConfig, MonitorCore
from bridge_plant.bridge import Bridge
from bridge_plant.derived import mode_frequencies_hz
from bridge_plant.plant_status import plant_status
from bridge_plant.sensors import SensorNoiseConfig
from bridge_plant.simulator import SimResult, check_run_arguments, run_simulation
from bridge_plant.timedomain import Plant, PlantOutputs
from bridge_plant.wind import WindSchedule

#: How often the plant's diagnostics are written, s of sample time (the node: once a wall second).
PLANT_DIAG_PERIOD_S = 1.0


class SimBagError(Exception):
    """The bag cannot be written (exists already, bad arguments, ...): one line."""


# --------------------------------------------------------------------------------------------
# Fixed-layout CDR packing

_BASE = {
    "bool": "?",
    "byte": "B",
    "char": "B",
    "uint8": "B",
    "int8": "b",
    "uint16": "H",
    "int16": "h",
    "uint32": "I",
    "int32": "i",
    "uint64": "Q",
    "int64": "q",
    "float32": "f",
    "float64": "d",
}


class FixedCdr:
    """CDR (little endian) packer of one message type whose strings are fixed.

    strings: every string field's value by dotted path (e.g. {'header.frame_id': 'wind'}); the
    other fields (numbers and bools, by dotted path in definition order: `fields`) are given to
    `pack` positionally. Sequences are not supported (use bag_types.serialize for those). The
    layout is checked against bag_types.serialize on a probe message at construction.
    """

    def __init__(self, msgtype: str, strings: Mapping[str, str]) -> None:
        self.msgtype = msgtype
        self._store = bag_types.typestore()
        fmt = ["<4s"]  # encapsulation header: CDR little endian
        self._args: list[Any] = [b"\x00\x01\x00\x00"]
        self._slots: list[int] = []
        self.fields: list[str] = []
        self._types: list[str] = []
        self._pos = 0  # offset from the start of the CDR payload (after the 4 bytes)
        self._strings = dict(strings)
        self._used: set[str] = set()
        self._walk(msgtype, "", fmt)
        unused = set(self._strings) - self._used
        if unused:
            raise ValueError(f"{msgtype} has no string field(s) {sorted(unused)}")
        self._struct = struct.Struct("".join(fmt))
        self._check(bag_types)

    def _align(self, size: int, fmt: list[str]) -> None:
        pad = -self._pos % size
        if pad:
            fmt.append(f"{pad}x")
            self._pos += pad

    def _walk(self, msgtype: str, prefix: str, fmt: list[str]) -> None:

        _, fields = self._store.fielddefs[msgtype]
        for name, (nodetype, arg) in fields:
            path = f"{prefix}{name}"
            if nodetype == Nodetype.NAME:
                assert isinstance(arg, str)  # a NAME field's argument is the type's name
                self._walk(arg, path + ".", fmt)
            elif nodetype == Nodetype.BASE and arg[0] == "string":
                if path not in self._strings:
                    raise ValueError(f"{msgtype}: string field {path} needs a fixed value")
                data = self._strings[path].encode() + b"\x00"
                self._used.add(path)
                self._align(4, fmt)
                fmt.append(f"I{len(data)}s")
                self._args += [len(data), data]
                self._pos += 4 + len(data)
            elif nodetype == Nodetype.BASE and arg[0] in _BASE:
                code = _BASE[arg[0]]
                size = struct.calcsize(code)
                self._align(min(size, 8), fmt)
                fmt.append(code)
                self._slots.append(len(self._args))
                self._args.append(None)
                self.fields.append(path)
                self._types.append(arg[0])
                self._pos += size
            else:
                raise ValueError(f"{msgtype}: field {path} is not fixed-size")

    def pack(self, *values: Any) -> bytes:
        """CDR bytes of the message with the non-string fields `values` (order of `fields`)."""
        args = self._args.copy()
        for i, v in zip(self._slots, values, strict=True):
            args[i] = v
        return self._struct.pack(*args)

    def _check(self, bag_types: Any) -> None:
        probe: list[float] = []
        for i, t in enumerate(self._types):
            if t == "bool":
                probe.append(True)
            elif t.startswith("float"):
                probe.append(0.5 + i)
            else:
                probe.append(1 + i)
        nested: dict[str, Any] = {}
        for path, value in list(zip(self.fields, probe, strict=True)) + list(self._strings.items()):
            parts = path.split(".")
            d = nested
            for p in parts[:-1]:
                d = d.setdefault(p, {})
            d[parts[-1]] = value
        ref = bag_types.serialize(self.msgtype, nested, self._store)
        if ref != self.pack(*probe):  # pragma: no cover - a layout bug, not a user mistake
            raise AssertionError(f"FixedCdr layout of {self.msgtype} differs from rosbags'")


# --------------------------------------------------------------------------------------------
# Writer


@dataclass
class BagWriteReport:
    """What was written: bag folder, message counts per topic, size (bytes), wall time (s)."""

    path: Path
    counts: dict[str, int] = field(default_factory=dict)
    size_bytes: int = 0
    samples: int = 0
    wall_s: float = 0.0

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())


class SimBagWriter:
    """The graph's messages of a plant run, written from plain numbers (see module docstring).

    Use as a context manager. `write_sample(out, stamp_ns)` writes the plant's outputs of one
    sample, `write_commands(stamp_ns, [(S, dS/dt, mode, dither)] * 4)` the tendons' answers,
    `write_status(stamp_ns, fields)` a MonitorStatus (dict of fields), `write_diagnostics`.
    """

    def __init__(self, path: str | Path, bridge: Bridge) -> None:
        self._bag_types, self._bag_writer = bag_types, bag_writer
        self.path = Path(path)
        self.bridge = bridge
        try:
            self.writer = bag_writer.BagWriter(self.path)
        except bag_types.BagError as exc:
            raise SimBagError(str(exc)) from None
        self.station_x_m = 0.5 * bridge.span_m
        self.height_m = bridge.deck_height_m
        self._clock = FixedCdr(msgtype(CLOCK_TOPIC), {})
        self._anch = {
            c: FixedCdr(
                msgtype(anchorage_topic(c)),
                {"header.frame_id": anchorage_frame(c), "cable_id": c},
            )
            for c in CABLES
        }
        self._deck = FixedCdr(msgtype(DECK_TOPIC), {"header.frame_id": DECK_FRAME})
        self._wind = FixedCdr(msgtype(WIND_TOPIC), {"header.frame_id": WIND_FRAME})
        self._cmd = {
            c: FixedCdr(
                msgtype(command_topic(c)),
                {"header.frame_id": tendon_frame(c), "cable_id": c},
            )
            for c in CABLES
        }
        self.samples = 0

    def __enter__(self) -> SimBagWriter:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        """Create the bag and declare the per-sample topics (in the graph's publishing order)."""
        bag_types, bag_writer = self._bag_types, self._bag_writer
        try:
            self.writer.open()
        except bag_types.BagError as exc:
            raise SimBagError(str(exc)) from None
        except OSError as exc:
            raise SimBagError(f"cannot create bag {self.path}: {exc.strerror or exc}") from None
        qos = [bag_writer.make_qos()]
        self.writer.add_topic(CLOCK_TOPIC, msgtype(CLOCK_TOPIC), qos)
        for c in CABLES:
            self.writer.add_topic(anchorage_topic(c), msgtype(anchorage_topic(c)), qos)
        self.writer.add_topic(DECK_TOPIC, msgtype(DECK_TOPIC), qos)
        self.writer.add_topic(WIND_TOPIC, msgtype(WIND_TOPIC), qos)
        for c in CABLES:
            self.writer.add_topic(command_topic(c), msgtype(command_topic(c)), qos)

    def close(self) -> None:
        """Finish the bag (MCAP summary, metadata.yaml). Idempotent."""
        self.writer.close()

    def write_sample(self, out: PlantOutputs, stamp_ns: int) -> None:
        """/clock, the four anchorages, the deck and the wind of one plant sample."""
        sec, nsec = split_stamp(stamp_ns)
        w = self.writer.write
        w(CLOCK_TOPIC, stamp_ns, self._clock.pack(sec, nsec))
        for c in CABLES:
            a = out.anchorage[c]
            w(
                anchorage_topic(c),
                stamp_ns,
                self._anch[c].pack(
                    sec,
                    nsec,
                    a.displacement_m,
                    a.velocity_mps,
                    a.acceleration_mps2,
                    a.tension_n,
                    a.slack,
                ),
            )
        w(
            DECK_TOPIC,
            stamp_ns,
            self._deck.pack(
                sec,
                nsec,
                self.station_x_m,
                out.z_left_m,
                out.z_right_m,
                out.vz_left_mps,
                out.vz_right_mps,
            ),
        )
        w(
            WIND_TOPIC,
            stamp_ns,
            self._wind.pack(
                sec, nsec, self.height_m, out.wind_mean_mps, out.wind_u_mps, out.wind_w_mps
            ),
        )
        self.samples += 1

    def write_commands(
        self, stamp_ns: int, commands: list[tuple[float, float, int, float]]
    ) -> None:
        """The four tendons' answers (S m, dS/dt m/s, mode, dither m) to the sample stamped
        stamp_ns."""
        sec, nsec = split_stamp(stamp_ns)
        for c, (s, v, mode, dither) in zip(CABLES, commands, strict=True):
            self.writer.write(
                command_topic(c), stamp_ns, self._cmd[c].pack(sec, nsec, s, v, mode, dither)
            )

    def write_status(self, stamp_ns: int, fields: Mapping[str, Any]) -> None:
        """A MonitorStatus (fields as MonitorCore.status() returns them) stamped stamp_ns."""
        values = dict(fields)
        values["header"] = {"stamp": stamp_ns, "frame_id": BRIDGE_FRAME}
        self.writer.write_message(
            MONITOR_STATUS_TOPIC, msgtype(MONITOR_STATUS_TOPIC), stamp_ns, values
        )

    def write_law(self, stamp_ns: int, cable: str, fields: Mapping[str, Any]) -> None:
        """A tendon's TendonLaw (fields without header and cable_id), latched as the node's."""
        values = {
            **fields,
            "header": {"stamp": stamp_ns, "frame_id": tendon_frame(cable)},
            "cable_id": cable,
        }
        self.writer.write_message(
            law_topic(cable),
            msgtype(law_topic(cable)),
            stamp_ns,
            values,
            qos=[self._bag_writer.make_qos(transient_local=True)],
        )

    def write_diagnostics(
        self, stamp_ns: int, statuses: list[tuple[int, str, str, str, dict[str, str]]]
    ) -> None:
        """A DiagnosticArray of (level, name, message, hardware_id, values) stamped stamp_ns."""
        arr = {
            "header": {"stamp": stamp_ns, "frame_id": ""},
            "status": [
                {
                    "level": lvl,
                    "name": name,
                    "message": msg,
                    "hardware_id": hw,
                    "values": [{"key": k, "value": v} for k, v in vals.items()],
                }
                for lvl, name, msg, hw, vals in statuses
            ],
        }
        self.writer.write_message(DIAGNOSTICS_TOPIC, msgtype(DIAGNOSTICS_TOPIC), stamp_ns, arr)

    def report(self) -> BagWriteReport:
        """Counts per topic and the bag size (after close)."""
        counts = {t: e.count for t, e in self.writer.topics.items()}
        size = sum(p.stat().st_size for p in self.path.glob("*.mcap")) if self.path.is_dir() else 0
        return BagWriteReport(self.path, counts, size, self.samples)


# --------------------------------------------------------------------------------------------
# The run


def _plant_diagnostic(plant: Plant) -> tuple[int, str, str, str, dict[str, str]]:
    """The plant's diagnostic status (the plant node's, without the node's counters)."""
    return plant_status(plant, "in-process")


def _write_laws(writer: SimBagWriter, stamp_ns: int, tendons: Sequence[Any]) -> None:
    """Each controller tendon's law and dither, as its node latches them on .../law."""

    for c, tend in zip(CABLES, tendons, strict=True):
        controller = getattr(tend, "controller", None)
        if controller is None:
            continue
        fields = tendon_law_fields(controller.config, *controller.gains)
        for key in (
            "dither_bending_band_hz",
            "dither_torsion_band_hz",
            "dither_bending_gain_band_hz",
            "dither_torsion_gain_band_hz",
        ):
            fields[key] = np.array(fields[key])  # a fixed-size array field for rosbags
        writer.write_law(stamp_ns, c, fields)


class _Monitor:
    """bridge_monitor's MonitorCore fed with the samples, as the monitor node feeds it."""

    def __init__(self, bridge: Bridge, rate_hz: float, period_s: float, window_s: float) -> None:
        expected = mode_frequencies_hz(bridge)
        self.core = MonitorCore(
            MonitorConfig(expected_hz=expected, deck_rate_hz=rate_hz, window_s=window_s)
        )  # node defaults
        self.period_ns = s_to_stamp_ns(period_s)
        self.next_ns = self.period_ns

    def set_laws(self, tendons: Sequence[Any]) -> None:
        """Give the core each controller tendon's law (the node graph's TendonLaw topics)."""

        for c, tend in zip(CABLES, tendons, strict=True):
            controller = getattr(tend, "controller", None)
            if controller is not None:
                self.core.set_law(c, *law_from_tendon_config(controller.config))

    def add(
        self, t_s: float, out: PlantOutputs, cmds: list[tuple[float, float, int, float]]
    ) -> None:
        core = self.core
        for c in CABLES:
            a = out.anchorage[c]
            core.add_anchorage(c, t_s, a.tension_n, a.slack, a.displacement_m)
        core.add_deck(t_s, out.z_left_m, out.z_right_m)
        core.add_wind(t_s, out.wind_mean_mps + out.wind_u_mps)
        for c, (s, v, mode, _) in zip(CABLES, cmds, strict=True):
            core.add_command(c, t_s, v, s, mode)

    def due(self, stamp_ns: int) -> bool:
        if stamp_ns >= self.next_ns:
            self.next_ns += self.period_ns * max(1, (stamp_ns - self.next_ns) // self.period_ns + 1)
            return True
        return False

    def diagnostics(self) -> list[tuple[int, str, str, str, dict[str, str]]]:
        return [
            (d.level, f"monitor: {d.name}", d.message, "bridge", dict(d.values))
            for d in self.core.diagnostics()
        ]


def run_to_bag(
    bridge: Bridge,
    wind: WindSchedule | float,
    duration_s: float,
    bag: str | Path,
    sensor: str = "none",
    eps: float = 0.1,
    tau: float = 10.0,
    seed: int = 0,
    rate_hz: float = 200.0,
    warmup_s: float = 0.0,
    tendon_kind: str = "controller",
    dither: bool = False,
    monitor_period_s: float = 1.0,
    monitor_window_s: float = 600.0,
    progress: Callable[[float, float], None] | None = None,
    sensor_noise: SensorNoiseConfig | None = None,
) -> tuple[SimResult, BagWriteReport]:
    """Simulate duration_s seconds (step engine) and write every sample to the bag folder `bag`.

    Same plant, tendons, statistics and SimResult as `simulator.run_simulation(...,
    engine="step")` with the same arguments (tested number for number).
    monitor_period_s: sample-time period of /bridge/monitor/status (s); 0 writes no status.
    monitor_window_s: the monitor's sliding window (s). sensor_noise: the plant's sensor noise
    (None = off). Raises SimBagError when the bag cannot
    be written (e.g. it exists), ValueError for bad run parameters.
    """
    check_run_arguments(duration_s, warmup_s)  # before the bag is created
    if not (monitor_period_s >= 0.0 and math.isfinite(monitor_period_s)):
        raise ValueError(f"monitor period must be >= 0 s, got {monitor_period_s}")
    monitor = (
        _Monitor(bridge, rate_hz, monitor_period_s, monitor_window_s)
        if monitor_period_s > 0
        else None
    )
    diag_ns = s_to_stamp_ns(PLANT_DIAG_PERIOD_S)
    next_diag = 0
    s_prev = [0.0] * 4
    zero_cmds = [(0.0, 0.0, MODE_INACTIVE, 0.0)] * 4
    passive: bool | None = None  # known at the first sample
    last_plant: Plant | None = None  # the plant of the last sample written
    writer = SimBagWriter(bag, bridge)

    def write(k: int, plant: Plant, tendons: Sequence[Any], strokes: list[float]) -> None:
        nonlocal next_diag, passive, last_plant
        out = plant.outputs()
        stamp = sample_stamp_ns(k, rate_hz)
        writer.write_sample(out, stamp)
        if passive is None:
            passive = all(getattr(t, "passive", False) for t in tendons)
            if not passive:
                _write_laws(writer, stamp, tendons)
                if monitor is not None:
                    monitor.set_laws(tendons)
        if passive:
            cmds = zero_cmds
        else:
            cmds = []
            for c, tend in enumerate(tendons):
                s = strokes[c]
                command = getattr(tend, "last_command", None)
                if command is not None:
                    cmds.append(
                        (
                            s,
                            command.ram_velocity_mps,
                            int(command.mode),
                            getattr(command, "dither_m", 0.0),
                        )
                    )
                else:  # the ideal stand-in: held-ram mean velocity
                    cmds.append((s, (s - s_prev[c]) * rate_hz, MODE_ACTIVE, 0.0))
                s_prev[c] = s
        writer.write_commands(stamp, cmds)
        if monitor is not None:
            monitor.add(out.t_s, out, cmds)
            if monitor.due(stamp):
                writer.write_status(stamp, monitor.core.status())
                writer.write_diagnostics(stamp, monitor.diagnostics())
        if stamp >= next_diag:
            writer.write_diagnostics(stamp, [_plant_diagnostic(plant)])
            next_diag += diag_ns
        last_plant = plant

    try:
        with writer:
            res, _ = run_simulation(
                bridge,
                wind,
                duration_s,
                sensor=sensor,
                eps=eps,
                tau=tau,
                seed=seed,
                rate_hz=rate_hz,
                warmup_s=warmup_s,
                engine="step",
                tendon_kind=tendon_kind,
                progress=progress,
                on_sample=write,
                dither=dither,
                sensor_noise=sensor_noise,
            )
            # the end: the plant's final diagnostics (ERROR after a divergence), as the node's
            if last_plant is not None:
                stamp = sample_stamp_ns(res.steps, rate_hz)
                writer.write_diagnostics(stamp, [_plant_diagnostic(last_plant)])
    except bag_types.BagError as exc:  # a write error (disk full): the bag is closed
        raise SimBagError(str(exc)) from None
    rep = writer.report()
    rep.wall_s = res.wall_s
    return res, rep
