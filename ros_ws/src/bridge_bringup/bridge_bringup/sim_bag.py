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
fixed-size CDR layouts once their strings (frame ids, cable ids) are fixed per topic
(bridge_graph.wire.FixedCdr with contract.fixed_strings, as the plant and the tendons publish
them; each layout checked at start against rosbags' codec), so the eleven
messages of a sample are kept as numbers in a row buffer and encoded a block of samples at a
time with numpy (FixedCdr.pack_rows), their MCAP records and chunks built in bulk
(BagWriter.write_rows); the monitor is fed the same rows (MonitorCore.add_samples). The file
is byte for byte what one BagWriter.write per message gives (tested); chunks close by size
only, so a run's bag does not depend on how fast it was written.

The monitor's identification updates (an SSI of some 20 ms once a second of sample time, from
the window's half-fill on) are most of a long run's cost. With `identify_workers` (bridge-sim:
bridge_monitor.offload.PREFETCH_WORKERS) they run on worker processes: the samples wait
LOOKAHEAD_S of sample time in a delay line (_DelayLine) between the simulation and the
writer, the monitor's lookahead (MonitorCore.lookahead) starts the updates of the samples on
their way, and when the samples reach the monitor it takes those results (the same window,
compared bit for bit). The bag is the same, byte for byte, with any number of workers (tested).
Cost: BENCHMARKS.md, "Simulated bags".

No rclpy import.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bridge_controller.params import tendon_law_fields
from bridge_graph.contract import (
    BRIDGE_FRAME,
    CABLES,
    CLOCK_TOPIC,
    DECK_TOPIC,
    DIAGNOSTICS_TOPIC,
    MODE_ACTIVE,
    MODE_INACTIVE,
    MONITOR_STATUS_TOPIC,
    NS_PER_S,
    WIND_TOPIC,
    anchorage_topic,
    command_topic,
    law_topic,
    s_to_stamp_ns,
    sample_stamp_ns,
    tendon_frame,
)
from bridge_graph.wire import topic_packer
from bridge_monitor import bag_types, bag_writer
from bridge_monitor.bag_types import graph_topic_type as msgtype
from bridge_monitor.closed_loop_id import law_from_tendon_config
from bridge_monitor.monitor_core import MonitorConfig, MonitorCore, SampleBlock
from bridge_monitor.offload import Offload
from bridge_plant.bridge import Bridge
from bridge_plant.derived import mode_frequencies_hz
from bridge_plant.modal import ROW_ACC, ROW_DISP, ROW_DT, ROW_VZ, ROW_Z
from bridge_plant.plant_status import plant_status
from bridge_plant.sensors import SensorNoiseConfig
from bridge_plant.simulator import SimResult, check_run_arguments, run_simulation
from bridge_plant.timedomain import Plant, PlantOutputs
from bridge_plant.wind import WindSchedule

#: How often the plant's diagnostics are written, s of sample time (the node: once a wall second).
PLANT_DIAG_PERIOD_S = 1.0
#: How far, s of sample time, the simulation runs ahead of the bag and the monitor when the
#: updates run on workers: the updates of the samples on their way are under way meanwhile.
LOOKAHEAD_S = 20.0
#: Samples given to the monitor's lookahead at a time.
LOOKAHEAD_BLOCK = 256


class SimBagError(Exception):
    """The bag cannot be written (exists already, bad arguments, ...): one line."""


# --------------------------------------------------------------------------------------------
# Writer


@dataclass
class BagWriteReport:
    """What was written: bag folder, message counts per topic, size (bytes), wall time (s);
    the monitor's identification updates, and how many of them its lookahead had started."""

    path: Path
    counts: dict[str, int] = field(default_factory=dict)
    size_bytes: int = 0
    samples: int = 0
    wall_s: float = 0.0
    identify_updates: int = 0
    identify_prefetched: int = 0

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())


#: Columns of SimBagWriter's row buffer (SI units): per cable (order CABLES) anchorage
#: displacement (m), velocity (m/s), acceleration (m/s^2), stay tension (N) and slack (0/1);
#: the deck's z_left, z_right (m), vz_left, vz_right (m/s); the wind's mean, u', w' (m/s); per
#: cable the command's S (m), dS/dt (m/s), mode and dither (m); the sample time t_s (s).
_DISP, _VEL, _ACC, _TENSION, _SLACK = 0, 4, 8, 12, 16
_DECK, _WIND = 20, 24
_CMD_S, _CMD_V, _CMD_MODE, _CMD_DITHER = 27, 31, 35, 39
_T = 43  # the plant's sample time t_s (s), what the monitor is fed
_N_COLUMNS = 44
_SAMPLE_COLUMNS = _CMD_S  # what write_sample fills (and _T)
#: Rows (samples) buffered before they are encoded and written in one go.
ROW_BLOCK = 2048


def plant_row(plant: Plant, r: np.ndarray) -> None:
    """Fill row r (SimBagWriter's layout) with the plant's sample: its sample columns and _T,
    read from the plant's output vector (the numbers of Plant.outputs(), without building
    PlantOutputs: the per-sample cost of a long run)."""
    y = plant.y_measured
    r[_DISP:_TENSION] = y[ROW_DISP.start : ROW_ACC.stop]
    r[_TENSION:_SLACK] = plant.t0_n + y[ROW_DT]
    r[_SLACK:_DECK] = plant.slack_flags()
    r[_DECK:_WIND] = y[ROW_Z.start : ROW_VZ.stop]
    r[_WIND:_CMD_S] = plant.wind_now()
    r[_T] = plant.t_s


class SimBagWriter:
    """The graph's messages of a plant run, written from plain numbers (see module docstring).

    Use as a context manager. `write_sample(out, stamp_ns)` writes the plant's outputs of one
    sample (`write_sample_row(stamp_ns, row)` the same from a row that plant_row filled),
    `write_commands(stamp_ns, [(S, dS/dt, mode, dither)] * 4)` the tendons' answers
    (`write_commands_row` from a row), `write_rows` complete samples a block at a time,
    `write_status(stamp_ns, fields)` a MonitorStatus (dict of fields), `write_diagnostics`.

    The eleven per-sample messages are buffered as numbers (`rows`) and encoded in bulk
    (FixedCdr.pack_rows, BagWriter.write_rows) when ROW_BLOCK samples are in, before any other
    message and at close: the bag holds the messages in the order of the calls, byte for byte
    what writing each one with BagWriter.write gives (bulk=False does that, the reference the
    tests compare with). Chunks close by size only (chunk_interval_s infinite), so a run's bag
    does not depend on how fast it was written.
    """

    def __init__(
        self,
        path: str | Path,
        bridge: Bridge,
        bulk: bool = True,
        on_rows: Callable[[np.ndarray], None] | None = None,
    ) -> None:
        self._bag_types, self._bag_writer = bag_types, bag_writer
        self.path = Path(path)
        self.bridge = bridge
        self.bulk = bulk
        #: called with each block of complete rows (samples with their commands, columns as
        #: _DISP ... _T) once they are written: what the monitor is fed
        self.on_rows = on_rows
        try:
            self.writer = bag_writer.BagWriter(self.path, chunk_interval_s=math.inf)
        except bag_types.BagError as exc:
            raise SimBagError(str(exc)) from None
        self.station_x_m = 0.5 * bridge.span_m
        self.height_m = bridge.deck_height_m
        self._clock = topic_packer(CLOCK_TOPIC)
        self._anch = {c: topic_packer(anchorage_topic(c)) for c in CABLES}
        self._deck = topic_packer(DECK_TOPIC)
        self._wind = topic_packer(WIND_TOPIC)
        self._cmd = {c: topic_packer(command_topic(c)) for c in CABLES}
        self._sample_topics = [
            CLOCK_TOPIC,
            *(anchorage_topic(c) for c in CABLES),
            DECK_TOPIC,
            WIND_TOPIC,
        ]
        self._command_topics = [command_topic(c) for c in CABLES]
        self._cable_of = {
            **{anchorage_topic(c): i for i, c in enumerate(CABLES)},
            **{command_topic(c): i for i, c in enumerate(CABLES)},
        }
        #: the buffered samples: stamps (ns) and numbers (columns as _DISP ... above)
        self.stamps = np.zeros(ROW_BLOCK, dtype=np.int64)
        self.rows = np.zeros((ROW_BLOCK, _N_COLUMNS))
        self.n_rows = 0  # complete rows buffered
        self._partial = False  # row n_rows has its sample but not yet its commands
        self._partial_written = False  # ... and its sample's messages are in the bag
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
        for topic in self._sample_topics + self._command_topics:
            self.writer.add_topic(topic, msgtype(topic), qos)

    def close(self) -> None:
        """Finish the bag (the buffered samples, MCAP summary, metadata.yaml). Idempotent."""
        if self.writer.is_open:
            self.flush()
        self.writer.close()

    def write_sample(self, out: PlantOutputs, stamp_ns: int) -> None:
        """/clock, the four anchorages, the deck and the wind of one plant sample."""
        i = self._sample_slot(stamp_ns)
        an = [out.anchorage[c] for c in CABLES]
        self.rows[i, :_SAMPLE_COLUMNS] = (
            *(a.displacement_m for a in an),
            *(a.velocity_mps for a in an),
            *(a.acceleration_mps2 for a in an),
            *(a.tension_n for a in an),
            *(a.slack for a in an),
            out.z_left_m,
            out.z_right_m,
            out.vz_left_mps,
            out.vz_right_mps,
            out.wind_mean_mps,
            out.wind_u_mps,
            out.wind_w_mps,
        )
        self.rows[i, _T] = out.t_s
        self._sampled()

    def write_sample_row(self, stamp_ns: int, row: np.ndarray) -> None:
        """write_sample from a row of this buffer's layout (its sample columns and _T, as
        plant_row fills them)."""
        r = self.rows[self._sample_slot(stamp_ns)]
        r[:_SAMPLE_COLUMNS] = row[:_SAMPLE_COLUMNS]
        r[_T] = row[_T]
        self._sampled()

    def _sample_slot(self, stamp_ns: int) -> int:
        if self._partial:
            raise SimBagError("write_sample twice without write_commands")
        self.stamps[self.n_rows] = stamp_ns
        return self.n_rows

    def _sampled(self) -> None:
        self._partial = True
        self.samples += 1
        if not self.bulk:
            self._write_partial()

    def write_commands(
        self, stamp_ns: int, commands: list[tuple[float, float, int, float]]
    ) -> None:
        """The four tendons' answers (S m, dS/dt m/s, mode, dither m) to the sample stamped
        stamp_ns (the last one written)."""
        i = self._answer_slot(stamp_ns)
        s, v, mode, dither = zip(*commands, strict=True)
        self.rows[i, _CMD_S:_T] = (*s, *v, *mode, *dither)
        self._answered(i)

    def write_commands_row(self, stamp_ns: int, row: np.ndarray) -> None:
        """write_commands from a row of this buffer's layout (its command columns)."""
        i = self._answer_slot(stamp_ns)
        self.rows[i, _CMD_S:_T] = row[_CMD_S:_T]
        self._answered(i)

    def write_rows(self, stamps_ns: np.ndarray, rows: np.ndarray) -> None:
        """Complete samples (rows of this buffer's layout, stamps in ns): what write_sample_row
        and write_commands_row give them one by one, a block at a time."""
        if self._partial:
            raise SimBagError("write_rows between write_sample and write_commands")
        if not self.bulk:
            for stamp, row in zip(stamps_ns.tolist(), rows, strict=True):
                self.write_sample_row(stamp, row)
                self.write_commands_row(stamp, row)
            return
        a, n = 0, len(stamps_ns)
        while a < n:
            i = self.n_rows
            m = min(n - a, ROW_BLOCK - i)
            self.stamps[i : i + m] = stamps_ns[a : a + m]
            self.rows[i : i + m] = rows[a : a + m]
            self.n_rows += m
            self.samples += m
            a += m
            if self.n_rows == ROW_BLOCK:
                self.flush()

    def _answer_slot(self, stamp_ns: int) -> int:
        i = self.n_rows
        if not self._partial or stamp_ns != self.stamps[i]:
            raise SimBagError("write_commands answers the sample written last")
        return i

    def _answered(self, i: int) -> None:
        self._partial = False
        if self._partial_written:  # its sample is in the bag: the commands follow it now
            self._partial_written = False
            self._write_block(self._command_topics, i, i + 1)
            if self.on_rows is not None:
                self.on_rows(self.rows[i : i + 1])
            return
        self.n_rows += 1
        if self.n_rows == ROW_BLOCK:
            self.flush()

    def flush(self) -> None:
        """Write the buffered samples (and the sample part of a row waiting for its commands,
        so that a message written next follows it, as in the graph's order)."""
        n = self.n_rows
        if n:
            self._write_block(self._sample_topics + self._command_topics, 0, n)
            if self.on_rows is not None:
                self.on_rows(self.rows[:n])
            if self._partial:  # the pending row moves to the front of the buffer
                self.stamps[0] = self.stamps[n]
                self.rows[0] = self.rows[n]
            self.n_rows = 0
        self._write_partial()

    def _write_partial(self) -> None:
        if self._partial and not self._partial_written:
            self._write_block(self._sample_topics, self.n_rows, self.n_rows + 1)
            self._partial_written = True

    def _payloads(self, topics: Sequence[str], a: int, b: int) -> list[np.ndarray]:
        """The CDR bytes of rows a..b-1's messages on `topics` (uint8 arrays (b - a, size))."""
        sec, nsec = np.divmod(self.stamps[a:b], NS_PER_S)
        r = self.rows[a:b]
        out = []
        for topic in topics:
            if topic == CLOCK_TOPIC:
                out.append(self._clock.pack_rows(sec, nsec))
            elif topic == DECK_TOPIC:
                z = r[:, _DECK : _DECK + 4].T
                out.append(self._deck.pack_rows(sec, nsec, self.station_x_m, *z))
            elif topic == WIND_TOPIC:
                w = r[:, _WIND : _WIND + 3].T
                out.append(self._wind.pack_rows(sec, nsec, self.height_m, *w))
            else:
                c = self._cable_of[topic]
                if topic in self._command_topics:
                    out.append(
                        self._cmd[CABLES[c]].pack_rows(
                            sec,
                            nsec,
                            r[:, _CMD_S + c],
                            r[:, _CMD_V + c],
                            r[:, _CMD_MODE + c].astype(np.int64),
                            r[:, _CMD_DITHER + c],
                        )
                    )
                else:
                    out.append(
                        self._anch[CABLES[c]].pack_rows(
                            sec,
                            nsec,
                            r[:, _DISP + c],
                            r[:, _VEL + c],
                            r[:, _ACC + c],
                            r[:, _TENSION + c],
                            r[:, _SLACK + c],
                        )
                    )
        return out

    def _write_block(self, topics: Sequence[str], a: int, b: int) -> None:
        payloads = self._payloads(topics, a, b)
        if self.bulk:
            self.writer.write_rows(topics, self.stamps[a:b], payloads)
            return
        for i in range(b - a):  # the reference: one BagWriter.write per message
            for topic, p in zip(topics, payloads, strict=True):
                self.writer.write(topic, int(self.stamps[a + i]), p[i].tobytes())

    def write_status(self, stamp_ns: int, fields: Mapping[str, Any]) -> None:
        """A MonitorStatus (fields as MonitorCore.status() returns them) stamped stamp_ns."""
        self.flush()
        values = dict(fields)
        values["header"] = {"stamp": stamp_ns, "frame_id": BRIDGE_FRAME}
        self.writer.write_message(
            MONITOR_STATUS_TOPIC, msgtype(MONITOR_STATUS_TOPIC), stamp_ns, values
        )

    def write_law(self, stamp_ns: int, cable: str, fields: Mapping[str, Any]) -> None:
        """A tendon's TendonLaw (fields without header and cable_id), latched as the node's."""
        self.flush()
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
        self.flush()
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

    def __init__(
        self, bridge: Bridge, rate_hz: float, period_s: float, window_s: float, offload: Offload
    ) -> None:
        expected = mode_frequencies_hz(bridge)
        self.core = MonitorCore(
            MonitorConfig(expected_hz=expected, deck_rate_hz=rate_hz, window_s=window_s),
            offload,
        )  # node defaults
        self.period_ns = s_to_stamp_ns(period_s)
        self.next_ns = self.period_ns

    def set_laws(self, tendons: Sequence[Any]) -> None:
        """Give the core each controller tendon's law (the node graph's TendonLaw topics)."""

        for c, tend in zip(CABLES, tendons, strict=True):
            controller = getattr(tend, "controller", None)
            if controller is not None:
                self.core.set_law(c, *law_from_tendon_config(controller.config))

    def add_rows(self, rows: np.ndarray) -> None:
        """Samples as SimBagWriter buffers them (its on_rows): the core is fed each one's
        anchorages, deck, wind and commands, as the monitor node's StampOrderedFeed applies
        them (MonitorCore.add_samples: the same numbers as one call per input)."""
        self.core.add_samples(
            SampleBlock(
                t_s=rows[:, _T].copy(),
                tension_n=rows[:, _TENSION : _TENSION + 4],
                slack=rows[:, _SLACK : _SLACK + 4] != 0.0,
                displacement_m=rows[:, _DISP : _DISP + 4],
                z_m=rows[:, _DECK : _DECK + 2],
                wind_mps=rows[:, _WIND] + rows[:, _WIND + 1],
                ram_velocity_mps=rows[:, _CMD_V : _CMD_V + 4],
                ram_displacement_m=rows[:, _CMD_S : _CMD_S + 4],
                mode=rows[:, _CMD_MODE : _CMD_MODE + 4].astype(np.int64),
            )
        )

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


class _StopError(Exception):
    """run_to_bag's stop was set: the simulation ends at this sample."""


class _DelayLine:
    """The simulated samples on their way to the bag and the monitor, `depth` samples (at
    least LOOKAHEAD_BLOCK) behind the simulation, taken a block of LOOKAHEAD_BLOCK at a time:
    the monitor's lookahead is given each block, to start the identification updates of those
    samples on the workers while the bag is written (it does nothing with inline updates).
    What is written, and in which order, does not depend on the depth: per sample, its sample's
    messages, the tendons' laws with the first one, its commands, the monitor's status and
    diagnostics when due, the plant's diagnostics when due. The samples between two of those
    events go to the writer as one block."""

    def __init__(self, writer: SimBagWriter, monitor: _Monitor | None, depth: int) -> None:
        self.writer, self.monitor = writer, monitor
        self.depth = max(LOOKAHEAD_BLOCK, depth)
        cap = self.depth + LOOKAHEAD_BLOCK + 1
        self.stamps = np.zeros(cap, dtype=np.int64)
        self.rows = np.zeros((cap, _N_COLUMNS))
        self.made = self.written = 0  # samples simulated, written
        self.taken = 0  # samples taken as blocks (given to the lookahead)
        self._laws: dict[int, Sequence[Any]] = {}
        self._diagnostics: dict[int, tuple[int, str, str, str, dict[str, str]]] = {}

    def row(self, stamp_ns: int) -> np.ndarray:
        """The row of the next sample (stamp stamp_ns) to fill: plant_row, then its commands."""
        i = self.made % self.rows.shape[0]
        self.stamps[i] = stamp_ns
        row: np.ndarray = self.rows[i]
        return row

    def laws_with_this_sample(self, tendons: Sequence[Any]) -> None:
        self._laws[self.made] = tendons

    def diagnostic_after_this_sample(self, diag: tuple[int, str, str, str, dict[str, str]]) -> None:
        self._diagnostics[self.made] = diag

    def done(self) -> None:
        """The row is filled: every LOOKAHEAD_BLOCK samples, take them (look ahead at them)
        and write what is depth samples old."""
        self.made += 1
        if self.made - self.taken >= LOOKAHEAD_BLOCK:
            self._take()
            self._write_upto(self.made - self.depth)

    def drain(self) -> None:
        """Write every sample still on its way."""
        self._take()
        self._write_upto(self.made)

    def _ring(self, a: int, b: int) -> np.ndarray:
        """Ring indices of samples a .. b - 1."""
        return np.arange(a, b) % self.rows.shape[0]

    def _take(self) -> None:
        if self.monitor is not None and self.taken < self.made:
            rows = self.rows[self._ring(self.taken, self.made)]
            self.monitor.core.lookahead(rows[:, _T], rows[:, _DECK : _DECK + 2])
        self.taken = self.made

    def _write_upto(self, end: int) -> None:
        """Write samples up to end - 1: the runs without an event as blocks, the others one by
        one."""
        while self.written < end:
            k = self.written
            event = self._next_event(k, end)
            if event > k:
                idx = self._ring(k, event)
                self.writer.write_rows(self.stamps[idx], self.rows[idx])
                self.written = event
            if event < end:
                self._write_one(event)

    def _next_event(self, k: int, end: int) -> int:
        """The first sample from k on (end if none before it) with laws, plant diagnostics or
        a monitor status."""
        first = end
        if self._laws:
            first = min(first, min(self._laws))
        if self._diagnostics:
            first = min(first, min(self._diagnostics))
        if self.monitor is not None and first > k:
            due = self.stamps[self._ring(k, first)] >= self.monitor.next_ns
            if due.any():
                first = k + int(np.argmax(due))
        return max(k, first)

    def _write_one(self, k: int) -> None:
        i = k % self.rows.shape[0]
        row, stamp = self.rows[i], int(self.stamps[i])
        writer, monitor = self.writer, self.monitor
        writer.write_sample_row(stamp, row)
        tendons = self._laws.pop(k, None)
        if tendons is not None:
            _write_laws(writer, stamp, tendons)
            if monitor is not None:
                monitor.set_laws(tendons)
        writer.write_commands_row(stamp, row)
        if monitor is not None and monitor.due(stamp):
            writer.flush()  # the monitor has every sample up to this one
            writer.write_status(stamp, monitor.core.status())
            writer.write_diagnostics(stamp, monitor.diagnostics())
        diag = self._diagnostics.pop(k, None)
        if diag is not None:
            writer.write_diagnostics(stamp, [diag])
        self.written = k + 1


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
    identify_workers: int = 0,
    stop: threading.Event | None = None,
) -> tuple[SimResult, BagWriteReport]:
    """Simulate duration_s seconds (step engine) and write every sample to the bag folder `bag`.

    Same plant, tendons, statistics and SimResult as `simulator.run_simulation(...,
    engine="step")` with the same arguments (tested number for number).
    monitor_period_s: sample-time period of /bridge/monitor/status (s); 0 writes no status.
    monitor_window_s: the monitor's sliding window (s). sensor_noise: the plant's sensor noise
    (None = off). identify_workers: worker processes for the monitor's identification updates,
    started LOOKAHEAD_S of sample time ahead of the bag (0, the default: inline, no lookahead;
    bridge-sim uses bridge_monitor.offload.PREFETCH_WORKERS); the bag is the same either way.
    The workers are forkserver processes, which import the caller's main module: a script that
    calls this keeps its top level under `if __name__ == "__main__":`, and gives them one BLAS
    thread (OPENBLAS_NUM_THREADS=1, as bridge-sim does), or the workers' threads and the
    caller's overload the cores. stop: once set, the run ends at the next sample, the samples
    on their way are written with their statuses, the bag is closed, and KeyboardInterrupt is
    raised (what bridge-sim's Ctrl-C and SIGTERM do). Raises SimBagError when the bag cannot
    be written (e.g. it exists), ValueError for bad run parameters.
    """
    check_run_arguments(duration_s, warmup_s)  # before the bag is created
    if not (monitor_period_s >= 0.0 and math.isfinite(monitor_period_s)):
        raise ValueError(f"monitor period must be >= 0 s, got {monitor_period_s}")
    if identify_workers < 0:
        raise ValueError(f"identify workers must be >= 0, got {identify_workers}")
    offload = Offload("process", identify_workers) if identify_workers else Offload()
    monitor = (
        _Monitor(bridge, rate_hz, monitor_period_s, monitor_window_s, offload)
        if monitor_period_s > 0
        else None
    )
    diag_ns = s_to_stamp_ns(PLANT_DIAG_PERIOD_S)
    next_diag = 0
    s_prev = [0.0] * 4
    zero_cmds = [(0.0, 0.0, MODE_INACTIVE, 0.0)] * 4
    passive: bool | None = None  # known at the first sample
    last_plant: Plant | None = None  # the plant of the last sample written
    writer = SimBagWriter(bag, bridge, on_rows=None if monitor is None else monitor.add_rows)
    depth = 0
    if monitor is not None and offload.kind != "inline":
        depth = round(LOOKAHEAD_S * rate_hz)
        cfg = monitor.core.cfg
        if duration_s >= cfg.min_fill_fraction * cfg.window_s - LOOKAHEAD_S:
            offload.start(background=True)  # the run will identify: the workers are ready then
    line = _DelayLine(writer, monitor, depth)

    def write(k: int, plant: Plant, tendons: Sequence[Any], strokes: list[float]) -> None:
        nonlocal next_diag, passive, last_plant
        if stop is not None and stop.is_set():
            raise _StopError
        stamp = sample_stamp_ns(k, rate_hz)
        row = line.row(stamp)
        plant_row(plant, row)
        if passive is None:
            passive = all(getattr(t, "passive", False) for t in tendons)
            if not passive:
                line.laws_with_this_sample(tendons)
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
        sv, vv, mv, dv = zip(*cmds, strict=True)
        row[_CMD_S:_T] = (*sv, *vv, *mv, *dv)
        if stamp >= next_diag:
            line.diagnostic_after_this_sample(_plant_diagnostic(plant))
            next_diag += diag_ns
        line.done()
        last_plant = plant

    stopped = False
    try:
        with writer:
            try:
                try:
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
                except _StopError:  # at a sample's start: nothing is cut mid-way
                    stopped = True
                line.drain()
                # the end: the plant's final diagnostics (ERROR after a divergence), as the node's
                if last_plant is not None and not stopped:
                    stamp = sample_stamp_ns(res.steps, rate_hz)
                    writer.write_diagnostics(stamp, [_plant_diagnostic(last_plant)])
            except BaseException:  # interrupted (Ctrl-C): the bag is closed with the samples
                writer.on_rows = None  # written; the monitor, maybe cut mid-update, is not fed
                raise
    except bag_types.BagError as exc:  # a write error (disk full): the bag is closed
        raise SimBagError(str(exc)) from None
    finally:
        offload.close()
    if stopped:
        raise KeyboardInterrupt
    rep = writer.report()
    rep.wall_s = res.wall_s
    rep.identify_updates, rep.identify_prefetched = offload.submitted, offload.prefetch_hits
    return res, rep
