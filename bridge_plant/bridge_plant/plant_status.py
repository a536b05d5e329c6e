"""The plant's /diagnostics status from its state, written once for the plant node and the
simulated bags (bridge_bringup.sim_bag).

Level: ERROR once the response diverged (flutter) or while a ram's guard is out of FOLLOW (its
safe state: the message names the ram and why), WARN after command timeouts or stay-slack
samples, else OK. Keys: clock_mode, sample, sim_time_s, mean_wind_mps, mean_power_w,
slack_samples; with the node's counters also missed_steps, tendons_lost, per cable
timeouts_<c>, rejected_commands_<c>, incompatible_publishers_<c>, ram_guard_<c>,
ram_guard_trips_<c> and stale_commands_<c> (refused for their age, ram_guard's
max_command_age_s), and with command ages command_age_p50_ms, _p99_ms (of the ages given: the
plant node's last 10 s) and _max_ms (the run's largest, when given), and with a histogram of
the ages since start command_age_histogram (its fixed bins: bridge_plant.command_age), and
with a recorder's back-pressure recorder_lag_samples, recorder_waits, recorder_wait_s,
recorder_keepalives and recorder_timeouts (bridge_plant.recorder_pacing; WARN after a timeout:
the bag may miss messages).

Plain module: no ROS import.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from bridge_graph.contract import CABLES, ERROR, OK, WARN
from bridge_plant.command_age import HISTOGRAM_KEY, CommandAgeHistogram
from bridge_plant.ram_guard import GuardMode, RamGuard
from bridge_plant.recorder_pacing import RecorderPacing
from bridge_plant.timedomain import Plant

#: How the status's message begins once the response diverged (a report tells divergence from
#: the plant's other errors, e.g. a ram guard's, by it).
DIVERGED_PREFIX = "diverged (flutter)"
#: Name and hardware id of the plant's diagnostic status.
PLANT_STATUS_NAME = "bridge_plant: plant"
PLANT_HARDWARE_ID = "simulated_bridge"


class PlantStatus(NamedTuple):
    """One diagnostic_msgs/DiagnosticStatus as plain values (level as in the contract)."""

    level: int
    name: str
    message: str
    hardware_id: str
    values: dict[str, str]


def plant_status(
    plant: Plant,
    clock_mode: str,
    timeouts: Mapping[str, int] | None = None,
    rejected: Mapping[str, int] | None = None,
    missed_steps: int | None = None,
    latency_s: Sequence[float] = (),
    guards: Mapping[str, RamGuard] | None = None,
    lost: Sequence[tuple[float, str]] = (),
    incompatible: Mapping[str, int] | None = None,
    commands_lost: Mapping[str, int] | None = None,
    latency_max_s: float | None = None,
    age_histogram: CommandAgeHistogram | None = None,
    recorder: RecorderPacing | None = None,
) -> PlantStatus:
    """The plant's status now. timeouts, rejected: per cable counts of command timeouts and
    refused commands; missed_steps: realtime steps missed; latency_s: command ages (s), whose
    percentiles are reported; latency_max_s: the largest command age (s) over the run (default:
    the largest of latency_s);
    guards: the rams' guards; lost: (sim time s, cable) of every tendon lost; incompatible: per
    cable command publishers refused for their QoS; commands_lost: per cable commands lost in
    transport (gaps in their sample stamps); age_histogram: every command age since start
    (written once it holds one); recorder: the lockstep back-pressure from a recorder (its keys
    written when it is enabled). The counters' keys are written only when given (the
    in-process run has none)."""
    tripped = {c: g for c, g in (guards or {}).items() if g.mode is not GuardMode.FOLLOW}
    div = plant.divergence
    slack = plant.slack.total
    n_timeouts = sum(timeouts.values()) if timeouts else 0
    n_lost = sum(commands_lost.values()) if commands_lost else 0
    n_rec = recorder.timeouts if recorder is not None else 0
    if div is not None:
        level = ERROR
        message = f"{DIVERGED_PREFIX} at t={div.t_s:.3f} s, wind {div.wind_mps:.2f} m/s"
    elif tripped:
        level = ERROR
        message = "; ".join(f"ram {c} {g.mode.value}: {g.reason}" for c, g in tripped.items())
    elif n_timeouts or slack or n_lost or n_rec:
        level = WARN
        message = f"{n_timeouts} command timeouts, {slack} stay-slack samples"
        if n_lost:
            message += f", {n_lost} commands lost in transport"
        if n_rec and recorder is not None:
            message += (
                f", the recorder did not keep up {n_rec} times (no progress within "
                f"{recorder.timeout_s:g} s: the bag may miss messages)"
            )
    else:
        level, message = OK, "running"
    values = {
        "clock_mode": clock_mode,
        "sample": str(plant.k),
        "sim_time_s": f"{plant.t_s:.3f}",
        "mean_wind_mps": f"{plant.wind(plant.t_s):.3f}",
        "mean_power_w": f"{plant.mean_power_w:.3f}",
        "slack_samples": str(slack),
    }
    if missed_steps is not None:
        values["missed_steps"] = str(missed_steps)
    if lost:
        values["tendons_lost"] = ", ".join(f"{c} at t={t:.3f} s" for t, c in lost)
    if timeouts is not None and rejected is not None:
        for c in CABLES:
            values[f"timeouts_{c}"] = str(timeouts[c])
            values[f"rejected_commands_{c}"] = str(rejected[c])
            if incompatible is not None:
                values[f"incompatible_publishers_{c}"] = str(incompatible[c])
            if commands_lost is not None:
                values[f"commands_lost_{c}"] = str(commands_lost[c])
            if guards is not None:
                values[f"ram_guard_{c}"] = guards[c].mode.value
                values[f"ram_guard_trips_{c}"] = str(guards[c].trips)
                values[f"stale_commands_{c}"] = str(guards[c].stale)
    if len(latency_s):
        lat = np.asarray(latency_s)
        values["command_age_p50_ms"] = f"{1e3 * np.percentile(lat, 50):.3f}"
        values["command_age_p99_ms"] = f"{1e3 * np.percentile(lat, 99):.3f}"
        top = lat.max() if latency_max_s is None else max(latency_max_s, lat.max())
        values["command_age_max_ms"] = f"{1e3 * top:.3f}"
    if age_histogram is not None and age_histogram.total:
        values[HISTOGRAM_KEY] = age_histogram.value()
    if recorder is not None and recorder.enabled:
        values.update(recorder.values(plant.k))
    return PlantStatus(level, PLANT_STATUS_NAME, message, PLANT_HARDWARE_ID, values)
