"""Read a bag of the graph's topics into arrays and compute the run report's summary.

`read_bag` reads, in one pass (graph_arrays), what the report needs of a bag (BagData: per-topic
arrays of header stamps in ns and SI values); `build_summary` computes from it the summary
(duration, samples per topic, wind range, max sigma_Z, peak and mean power in W and hp, slack
samples, final margins and prediction, divergence, the plant's command ages: sensor-to-ram
latency) and the time series the plots show. sigma_Z
and the control power come from /bridge/monitor/status when the bag has it, else they are
computed over sliding windows of the raw topics (running_stats, bridge_monitor.power).
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bridge_graph import contract
from bridge_graph.contract import CABLES, NS_PER_S, stamp_to_s
from bridge_monitor import bag_types
from bridge_monitor.bag_reader import bag_metadata
from bridge_monitor.graph_arrays import TopicArrays, read_graph_bag
from bridge_monitor.power import instantaneous_power, power_summary
from bridge_monitor.running_stats import batch_window_stats
from bridge_plant.command_age import BIN_EDGES_MS, parse_histogram, parse_percentiles
from bridge_plant.plant_status import DIVERGED_PREFIX

#: Prefix of the plant's diagnostic status names (plant node and simulator bags).
PLANT_DIAG_PREFIX = "bridge_plant"
#: Default window of the sigma_Z and power computed from the raw topics, s.
DEFAULT_WINDOW_S = 60.0
#: Number of window ends at which computed statistics are evaluated for the plots.
N_EVAL = 400


class ReportError(Exception):
    """A user-facing problem (bad bag, output folder exists, ...): one line, exit code 2."""


@dataclass
class BagData:
    """What the report needs from a bag: the graph's topics as arrays (graph_arrays: header
    stamps in ns, fields in SI units under their message field names) and, from the monitor
    status and diagnostics messages, the per-tendon power, the last status and the problems."""

    path: Path
    #: messages per topic, every topic of the bag
    topic_counts: dict[str, int]
    #: the ROS namespace the graph ran under ("/" for the root)
    namespace: str
    wind: TopicArrays
    deck: TopicArrays
    anchorage: dict[str, TopicArrays]
    command: dict[str, TopicArrays]
    status: TopicArrays
    #: each status's window mean power per tendon (W, order CABLES; NaN for a missing tendon)
    status_power: list[list[float]] = field(default_factory=list)
    #: the last status as a dict of fields (None without a status)
    status_last: dict[str, Any] | None = None
    #: (graph time ns, see graph_time_ns; level, name, message) of every non-OK diagnostic status
    diagnostics: list[tuple[int, int, str, str]] = field(default_factory=list)
    #: each diagnostic status name's key/values as last published (any level)
    diagnostic_values: dict[str, dict[str, str]] = field(default_factory=dict)
    #: (graph time ns, key/values) of every status of the plant (its command ages)
    plant_values: list[tuple[int, dict[str, str]]] = field(default_factory=list)
    #: the bag's metadata.yaml custom_data (rosbag2: string to string)
    custom_data: dict[str, str] = field(default_factory=dict)


#: The topics the report shows: a bag with none of them is not a bag of the graph's run.
SHOWN_PATTERNS = (
    contract.DECK_TOPIC,
    contract.WIND_TOPIC,
    contract.MONITOR_STATUS_TOPIC,
    contract.ANCHORAGE_PATTERN,
    contract.COMMAND_PATTERN,
)


def read_bag(path: str | Path, progress: Callable[[int, int], None] | None = None) -> BagData:
    """Read the graph's topics of a bag in one pass. Raises ReportError (one line)."""
    path = Path(path)
    try:
        graph = read_graph_bag(path, progress)
    except bag_types.BagError as exc:
        raise ReportError(str(exc)) from None
    if not any(contract.pattern_of(t) in SHOWN_PATTERNS for t in graph.topics):
        raise ReportError(
            f"bag {path} has none of the bridge topics ({contract.DECK_TOPIC}, "
            f"{contract.WIND_TOPIC}, {contract.ANCHORAGE_PATTERN}, ...)"
        )
    status = graph.topic(contract.MONITOR_STATUS_TOPIC)
    data = BagData(
        path,
        graph.topic_counts,
        graph.namespace or "/",
        wind=graph.topic(contract.WIND_TOPIC),
        deck=graph.topic(contract.DECK_TOPIC),
        anchorage={c: graph.topic(contract.anchorage_topic(c)) for c in CABLES},
        command={c: graph.topic(contract.command_topic(c)) for c in CABLES},
        status=status,
    )
    for msg in status.messages:
        by_cable = dict(
            zip(msg.cable_ids, np.asarray(msg.tendon_mean_power_w).tolist(), strict=False)
        )
        data.status_power.append([by_cable.get(c, math.nan) for c in CABLES])
    if status.messages:
        data.status_last = bag_types.to_dict(status.messages[-1])
    diagnostics = graph.topic(contract.DIAGNOSTICS_TOPIC)
    for t_ns, msg in zip(
        graph_time_ns(data.deck, diagnostics.log_ns), diagnostics.messages, strict=True
    ):
        for st in msg.status:
            if int(st.level) != contract.OK:
                data.diagnostics.append((t_ns, int(st.level), st.name, st.message))
            data.diagnostic_values[st.name] = {kv.key: kv.value for kv in st.values}
            if st.name.startswith(PLANT_DIAG_PREFIX):
                data.plant_values.append((t_ns, data.diagnostic_values[st.name]))
    with contextlib.suppress(bag_types.BagError, OSError, KeyError, TypeError):
        data.custom_data = {
            str(k): str(v) for k, v in (bag_metadata(path).get("custom_data") or {}).items()
        }
    return data


def graph_time_ns(deck: TopicArrays, log_ns: np.ndarray) -> list[int]:
    """The graph's clock at these bag times (ns): the deck samples' header stamps interpolated
    at their bag times, so sim time in a simulated run, however fast the lockstep ran (the
    recorder's bag times are wall-clock). Without two deck samples: the given bag times
    less the first of them."""
    if len(deck) >= 2:
        t = np.interp(log_ns.astype(float), deck.log_ns.astype(float), deck.stamp_ns.astype(float))
        return [int(round(x)) for x in t]
    base = int(log_ns[0]) if log_ns.size else 0
    return [int(x) - base for x in log_ns]


def flutter_speed(status: TopicArrays, side: str = "") -> tuple[np.ndarray, np.ndarray]:
    """(predicted flutter speed, its standard uncertainty) of each status, m/s, NaN where the
    prediction is not valid: side "" the output-only one, "lost" or "on" the control-lost or
    control-on one."""
    valid_key, key = (
        (f"control_{side}_prediction_valid", f"control_{side}_flutter_speed")
        if side
        else ("prediction_valid", "predicted_flutter_speed")
    )
    valid = status.fields[valid_key]
    return (
        np.where(valid, status.col(f"{key}_mps"), math.nan),
        np.where(valid, status.col(f"{key}_std_mps"), math.nan),
    )


# --------------------------------------------------------------------------------------------
# Statistics


def eval_times(t_s: np.ndarray, n: int = N_EVAL) -> np.ndarray:
    """Up to n window ends spread over the record (s), always including the last sample."""
    if t_s.size == 0:
        return t_s
    idx = np.unique(np.linspace(0, t_s.size - 1, min(n, t_s.size)).round().astype(int))
    result: np.ndarray = t_s[idx]
    return result


def sigma_series(data: BagData, window_s: float) -> tuple[np.ndarray, np.ndarray, str]:
    """(t_s, sigma (n, 2) left/right in m, source): from the status, else computed."""
    if len(data.status):
        sig = np.column_stack(
            [data.status.col("sigma_z_left_m"), data.status.col("sigma_z_right_m")]
        )
        return data.status.t_s, sig, contract.MONITOR_STATUS_TOPIC
    t = data.deck.t_s
    if t.size < 2:
        return np.zeros(0), np.zeros((0, 2)), "no data"
    z = np.column_stack([data.deck.col("z_left_m"), data.deck.col("z_right_m")])
    ends = eval_times(t)
    sig = np.array([batch_window_stats(t, z, te, window_s)[1] for te in ends])
    return ends, sig, f"computed from {contract.DECK_TOPIC} over {window_s:g} s windows"


def aligned_power(data: BagData) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(t_s, T (n, 4) N, dS/dt (n, 4) m/s) at the samples all four tendons answered.

    A command is matched to the AnchorageState of the sample it answers (same stamp); samples
    without a finite tension (no load cell) are left out. None when a tendon has no data.
    """
    per: list[dict[int, tuple[float, float]]] = []
    for c in CABLES:
        a, cmd = data.anchorage[c], data.command[c]
        if not len(a) or not len(cmd):
            return None
        tens = dict(zip(a.stamp_ns.tolist(), a.fields["stay_tension_n"].tolist(), strict=True))
        vel = zip(cmd.stamp_ns.tolist(), cmd.fields["ram_velocity_mps"].tolist(), strict=True)
        per.append({s: (tens[s], v) for s, v in vel if s in tens})
    stamps = sorted(set.intersection(*(set(p) for p in per)))
    if not stamps:
        return None
    tension = np.array([[p[s][0] for p in per] for s in stamps])
    velocity = np.array([[p[s][1] for p in per] for s in stamps])
    ok = np.all(np.isfinite(tension), axis=1)  # NaN tension: no load cell
    t = np.asarray(stamps, dtype=np.int64)[ok] / NS_PER_S
    return t, tension[ok], velocity[ok]


def power_series(
    data: BagData, window_s: float, aligned: tuple[Any, ...] | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """(t_s, per-tendon window mean (n, 4) W, total window mean (n,) W, source)."""
    if len(data.status):
        return (
            data.status.t_s,
            np.asarray(data.status_power, dtype=float),
            data.status.col("total_mean_power_w"),
            contract.MONITOR_STATUS_TOPIC,
        )
    if aligned is None:
        return np.zeros(0), np.zeros((0, 4)), np.zeros(0), "no data"
    t, tension, vel = aligned
    p = instantaneous_power(tension, vel)
    rows = np.column_stack([p, p.sum(axis=1)])
    ends = eval_times(t)
    means = np.array([batch_window_stats(t, rows, te, window_s)[0] for te in ends])
    return (
        ends,
        means[:, :4],
        means[:, 4],
        f"computed from stay tension and ram velocity over {window_s:g} s windows",
    )


def _finite(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _rate_hz(stamps_ns: np.ndarray) -> float | None:
    """The median sample rate of stamps (ns), Hz; None for fewer than two or no spacing."""
    if len(stamps_ns) < 2:
        return None
    d = np.diff(np.asarray(stamps_ns, dtype=np.int64))
    med = float(np.median(d))
    return NS_PER_S / med if med > 0 else None


def divergence_info(data: BagData) -> dict[str, Any]:
    """Plant ERRORs in /diagnostics (a divergence among them, or a ram guard's safe state) and
    whether the per-sample topics end early or have gaps."""
    plant_errors: list[dict[str, Any]] = []
    other_errors: dict[tuple[str, str], float] = {}
    for t_ns, level, name, message in data.diagnostics:
        if level != contract.ERROR:
            continue
        if name.startswith(PLANT_DIAG_PREFIX):
            if not any(e["message"] == message for e in plant_errors):
                plant_errors.append({"name": name, "message": message, "t_s": stamp_to_s(t_ns)})
        else:
            other_errors.setdefault((name, message), stamp_to_s(t_ns))
    streams = {contract.DECK_TOPIC: data.deck, contract.WIND_TOPIC: data.wind}
    streams.update({contract.anchorage_topic(c): data.anchorage[c] for c in CABLES})
    streams.update({contract.command_topic(c): data.command[c] for c in CABLES})
    last = {k: stamp_to_s(int(s.stamp_ns[-1])) for k, s in streams.items() if len(s)}
    rate = _rate_hz(data.deck.stamp_ns)
    ended_early: list[str] = []
    ended_at: dict[str, float] = {}
    gaps = 0
    if last and rate:
        t_end = max(last.values())
        ended_early = sorted(k for k, v in last.items() if v < t_end - 2.0 / rate)
        ended_at = {k: last[k] for k in ended_early}
        d: np.ndarray = np.diff(np.asarray(data.deck.stamp_ns, dtype=np.int64)) / NS_PER_S
        gaps = int(np.sum(d > 2.5 / rate))
    return {
        "diverged": any(e["message"].startswith(DIVERGED_PREFIX) for e in plant_errors),
        "plant_errors": plant_errors,
        "topics_ended_early": ended_early,
        "topics_ended_at_s": ended_at,
        "deck_gaps": gaps,
        "other_errors": [
            {"name": n, "message": m, "first_t_s": t}
            for (n, m), t in sorted(other_errors.items(), key=lambda kv: kv[1])
        ],
    }


#: Diagnostic value keys that count messages lost in transport (plant, tendons, monitor).
LOST_KEY_PREFIXES = ("commands_lost_", "samples_lost", "lost ")


def run_events(data: BagData) -> dict[str, Any]:
    """What went wrong during the run, with times: every diagnostic status that was ever WARN
    or ERROR (first and last graph time, worst level, last message; STALE, not yet known, is
    left out), the tendons the plant lost (its `tendons_lost`: cable and sim time), the
    messages counted lost in transport (nonzero final counters), and what the recorder missed
    per topic (the bag's custom_data)."""
    problems: dict[str, dict[str, Any]] = {}
    for t_ns, level, name, message in data.diagnostics:
        if level not in (contract.WARN, contract.ERROR):
            continue  # STALE: not yet known (the final status says so), not a fault
        t = stamp_to_s(t_ns)
        p = problems.setdefault(name, {"name": name, "level": level, "first_s": t})
        p["level"] = max(p["level"], level)
        p["last_s"], p["last_message"] = t, message
    for p in problems.values():
        p["level"] = "ERROR" if p["level"] == contract.ERROR else "WARN"
    lost_nodes = [v for vals in data.diagnostic_values.values() if (v := vals.get("tendons_lost"))]
    in_transport = {
        f"{name}: {key}": int(value)
        for name, vals in sorted(data.diagnostic_values.items())
        for key, value in vals.items()
        if key.startswith(LOST_KEY_PREFIXES) and value.isdigit() and int(value) > 0
    }
    recorder: dict[str, Any] = {}
    with contextlib.suppress(ValueError):
        raw = json.loads(data.custom_data.get("recorder_lost_messages", "{}"))
        recorder = {t: n for t, n in raw.items() if n} if isinstance(raw, dict) else {}
    return {
        "problems": sorted(problems.values(), key=lambda p: p["first_s"]),
        "tendons_lost": lost_nodes,
        "lost_in_transport": in_transport,
        "recorder_missed": recorder,
        "recorder_counted": "recorder_lost_messages" in data.custom_data,
    }


#: What the report says of a bag whose plant reported no command ages.
NO_LATENCY = (
    "no sensor-to-ram latency in this bag: the plant's /diagnostics carry no command ages "
    "(a bag of the in-process simulator has no transport to time)"
)


@dataclass
class LatencySeries:
    """The plant's command ages (sensor-to-ram latency) as its /diagnostics carried them.

    t_s (n,): graph time of each status with percentiles (s); p50_ms, p99_ms (n,): those of
    its recent ages; max_ms (n,): the largest so far; histogram: the counts of every age
    since start of the last status that had them (bins bridge_plant.command_age), None
    without; histogram_t_s: its graph time (s)."""

    t_s: np.ndarray
    p50_ms: np.ndarray
    p99_ms: np.ndarray
    max_ms: np.ndarray
    histogram: np.ndarray | None = None
    histogram_t_s: float | None = None

    def __len__(self) -> int:
        return int(self.t_s.size)


def latency_series(data: BagData) -> LatencySeries:
    """The command ages of the plant's statuses in the bag (empty when it has none)."""
    rows, hist, hist_t = [], None, None
    for t_ns, values in data.plant_values:
        pct = parse_percentiles(values)
        if pct is not None:
            rows.append((stamp_to_s(t_ns), *pct))
        h = parse_histogram(values)
        if h is not None:
            hist, hist_t = h, stamp_to_s(t_ns)
    arr = np.array(rows, dtype=float).reshape(-1, 4)
    return LatencySeries(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], hist, hist_t)


def latency_summary(lat: LatencySeries) -> dict[str, Any]:
    """The summary's command ages: the last percentiles, the run's maximum, the histogram
    (bin edges ms, counts), or only a reason."""
    if not len(lat) and lat.histogram is None:
        return {"available": False, "reason": NO_LATENCY}
    out: dict[str, Any] = {"available": True, "statuses": len(lat)}
    if len(lat):
        out.update(
            last_t_s=float(lat.t_s[-1]),
            p50_ms=float(lat.p50_ms[-1]),
            p99_ms=float(lat.p99_ms[-1]),
            max_ms=float(np.max(lat.max_ms)),
            p99_ms_max=float(np.max(lat.p99_ms)),
        )
    if lat.histogram is not None:
        out["histogram"] = {
            "t_s": lat.histogram_t_s,
            "bin_edges_ms": list(BIN_EDGES_MS),
            "counts": lat.histogram.tolist(),
            "total": int(lat.histogram.sum()),
        }
    return out


def build_summary(data: BagData, window_s: float) -> tuple[dict[str, Any], dict[str, Any]]:
    """(summary dict, series for the plots)."""
    d = data.deck
    all_t = [
        s.stamp_ns
        for s in (data.deck, data.wind, *data.anchorage.values(), *data.command.values())
        if len(s)
    ]
    t_first = stamp_to_s(min(int(s[0]) for s in all_t)) if all_t else None
    t_last = stamp_to_s(max(int(s[-1]) for s in all_t)) if all_t else None
    summary: dict[str, Any] = {
        "bag": str(data.path),
        "namespace": data.namespace,
        "start_s": t_first,
        "end_s": t_last,
        "duration_s": None if t_first is None or t_last is None else t_last - t_first,
        "deck_rate_hz": _rate_hz(d.stamp_ns),
        "samples_per_topic": dict(sorted(data.topic_counts.items())),
    }
    wm, wu = data.wind.col("mean_speed_mps"), data.wind.col("u_fluctuation_mps")
    summary["wind"] = (
        None
        if not wm.size
        else {
            "mean_min_mps": float(wm.min()),
            "mean_max_mps": float(wm.max()),
            "mean_start_mps": float(wm[0]),
            "mean_end_mps": float(wm[-1]),
            "total_min_mps": float((wm + wu).min()),
            "total_max_mps": float((wm + wu).max()),
        }
    )
    ts, sig, src = sigma_series(data, window_s)
    if sig.size and np.any(np.isfinite(sig)):
        flat = np.where(np.isfinite(sig), sig, -np.inf)
        i = int(np.argmax(flat.max(axis=1)))
        summary["sigma_z"] = {
            "source": src,
            "window_s": None if src.startswith("/") else window_s,
            "max_m": float(flat[i].max()),
            "max_t_s": float(ts[i]),
            "max_left_m": float(np.nanmax(sig[:, 0])),
            "max_right_m": float(np.nanmax(sig[:, 1])),
            "final_left_m": _finite(sig[-1, 0]),
            "final_right_m": _finite(sig[-1, 1]),
        }
    else:
        summary["sigma_z"] = None
    if len(d):
        z = np.column_stack([d.col("z_left_m"), d.col("z_right_m")])
        summary["deck"] = {
            "std_left_m": float(z[:, 0].std()),
            "std_right_m": float(z[:, 1].std()),
            "max_abs_m": float(np.abs(z).max()),
        }
    else:
        summary["deck"] = None
    aligned = aligned_power(data)
    if aligned is not None and aligned[0].size:
        summary["power"] = _power_stats(aligned[1], aligned[2])
    else:
        summary["power"] = None
    tp, pm, ptot, psrc = power_series(data, window_s, aligned)
    if summary["power"] is not None:
        summary["power"]["window_source"] = psrc
        fin = ptot[np.isfinite(ptot)]
        summary["power"]["max_window_mean_total_w"] = float(fin.max()) if fin.size else None
    slack = {
        c: int(np.sum(data.anchorage[c].col("slack"))) for c in CABLES if len(data.anchorage[c])
    }
    first = {}
    for c in slack:
        s = data.anchorage[c].col("slack")
        hit = np.flatnonzero(s > 0)
        first[c] = float(data.anchorage[c].t_s[hit[0]]) if hit.size else None
    summary["slack"] = {"samples": slack, "total": int(sum(slack.values())), "first_t_s": first}
    summary["tendon_modes"] = _modes_summary(data)
    summary["final_status"] = _final_status(data)
    summary["divergence"] = divergence_info(data)
    summary["events"] = run_events(data)
    lat = latency_series(data)
    summary["command_age"] = latency_summary(lat)
    series = {"sigma": (ts, sig, src), "power": (tp, pm, ptot, psrc), "latency": lat}
    return summary, series


def _power_stats(tension_n: np.ndarray, ram_velocity_mps: np.ndarray) -> dict[str, Any]:
    """Whole-record statistics of -T dS/dt (W and hp), bridge_monitor.power.power_summary."""
    ps = power_summary(tension_n, ram_velocity_mps)
    return {
        "samples": ps.count,
        "mean_w": dict(zip(CABLES, ps.mean_w.tolist(), strict=True)),
        "peak_w": dict(zip(CABLES, ps.peak_w.tolist(), strict=True)),
        "rms_w": dict(zip(CABLES, ps.rms_w.tolist(), strict=True)),
        "total_mean_w": ps.total_mean_w,
        "total_mean_hp": float(contract.watts_to_hp(ps.total_mean_w)),
        "total_rms_w": ps.total_rms_w,
        "total_peak_w": ps.total_peak_w,
        "total_peak_hp": float(contract.watts_to_hp(ps.total_peak_w)),
    }


def _modes_summary(data: BagData) -> dict[str, Any]:
    out = {}
    for c in CABLES:
        cmd = data.command[c]
        if not len(cmd):
            continue
        modes = cmd.col("mode").astype(int)
        changes = np.flatnonzero(np.diff(modes)) + 1
        out[c] = {
            "final": contract.mode_name(modes[-1]),
            "samples": {contract.mode_name(m): int(np.sum(modes == m)) for m in np.unique(modes)},
            "changes": [
                {"t_s": float(cmd.t_s[i]), "to": contract.mode_name(modes[i])} for i in changes[:50]
            ],
        }
    return out


def _final_status(data: BagData) -> dict[str, Any] | None:
    s = data.status_last
    if s is None:
        return None
    return {
        "t_s": contract.time_s(data.status.messages[-1].header.stamp),
        "window_s": s["window_s"],
        "window_filled_s": s["window_filled_s"],
        "mean_wind_mps": _finite(s["mean_wind_mps"]),
        "zw_margin": _finite(s["zw_margin"]),
        "zw_margin_std": _finite(s.get("zw_margin_std")),
        "hurwitz_margin": _finite(s["hurwitz_margin"]),
        "hurwitz_margin_std": _finite(s.get("hurwitz_margin_std")),
        "prediction_valid": bool(s["prediction_valid"]),
        "predicted_flutter_speed_mps": _finite(s["predicted_flutter_speed_mps"]),
        "predicted_flutter_speed_std_mps": _finite(s["predicted_flutter_speed_std_mps"]),
        "modes": {
            n: {"frequency_hz": _finite(f), "damping_ratio": _finite(z)}
            for n, f, z in zip(
                s["mode_names"], s["mode_frequency_hz"], s["mode_damping_ratio"], strict=False
            )
        },
        "control_lost": _side_summary(s, "lost"),
        "control_on": _side_summary(s, "on"),
        "level": contract.level_name(s["level"]),
        "message": s["message"],
    }


def _side_summary(s: dict[str, Any], side: str) -> dict[str, Any]:
    """Final control-lost or control-on margins, flutter speed and reason of a status dict."""
    key = f"control_{side}"
    valid = bool(s.get(f"{key}_prediction_valid", False))
    return {
        "zw_margin": _finite(s.get(f"{key}_zw_margin")),
        "zw_margin_std": _finite(s.get(f"{key}_zw_margin_std")),
        "hurwitz_margin": _finite(s.get(f"{key}_hurwitz_margin")),
        "hurwitz_margin_std": _finite(s.get(f"{key}_hurwitz_margin_std")),
        "flutter_speed_mps": _finite(s.get(f"{key}_flutter_speed_mps")) if valid else None,
        "flutter_speed_std_mps": _finite(s.get(f"{key}_flutter_speed_std_mps")) if valid else None,
        "reason": s.get(f"{key}_reason", "not in this bag"),
    }


def json_safe(x: Any) -> Any:
    """x with numpy numbers as Python ones and NaN or infinite floats as None (JSON null)."""
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x
