"""`bridge-report BAG [-o DIR] [--json] [--window S] [--force]`: plots and a summary of a run.

    bridge-report run/bag                 # -> run/bag_report/ (a fresh folder if it exists)
    ros2 run bridge_monitor report BAG -o DIR

BAG is a rosbag2 bag (folder with metadata.yaml, MCAP or sqlite3 storage) of the graph's
topics (DESIGN section 4), recorded from a graph run or written by `bridge-sim --bag`. Times on
the plots are the messages' header stamps (sim time), in s. Written to DIR:

  wind.png          mean wind at deck height and the fluctuations u', w' (m/s)
  deck.png          midspan edge displacements z_left, z_right (m, up)
  sigma_z.png       sigma_Z of both edges (m): from /bridge/monitor/status when the bag has it,
                    else computed over a sliding window of --window s (running_stats)
  power.png         control power -T dS/dt (W): window mean per tendon and total, from the status
                    or computed from stay tension and ram velocity (bridge_monitor.power)
  flutter.png       Zimmerman-Weissenburger and normalized Hurwitz margins, predicted flutter
                    speed with its standard uncertainty (from the status; "no data" without)
  tendon_modes.png  each tendon's mode (INACTIVE, ACTIVE, HOLD, FAULT) over time
  summary.json, summary.md
                    duration, samples per topic, wind range, max sigma_Z, peak and mean power
                    (W and hp), slack samples, final margins and prediction, divergence (the
                    plant's /diagnostics ERROR, or the per-sample topics ending early)

The output folder is never overwritten silently: an explicit -o DIR that holds files needs
--force; the default folder <BAG>_report gets a numbered sibling (<BAG>_report_2, ...) if it
exists. Reading shows progress on a terminal. A missing or corrupt bag, or a user mistake, is one
line on stderr and exit code 2.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bridge_monitor import bag_cli, bag_reader, bag_types
from bridge_monitor.power import CABLES, instantaneous_power, power_summary, watts_to_hp
from bridge_monitor.running_stats import batch_window_stats

PROG = "bridge-report"
MODE_NAMES = {0: "INACTIVE", 1: "ACTIVE", 2: "HOLD", 3: "FAULT"}
LEVEL_NAMES = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}
#: Prefix of the plant's diagnostic status names (plant node and simulator bags).
PLANT_DIAG_PREFIX = "bridge_plant"
#: Default window of the sigma_Z and power computed from the raw topics, s.
DEFAULT_WINDOW_S = 60.0
#: Number of window ends at which computed statistics are evaluated for the plots.
N_EVAL = 400
#: Most points per line on a plot (min/max envelope beyond that).
MAX_PLOT_POINTS = 4000
PNG_FILES = (
    "wind.png",
    "deck.png",
    "sigma_z.png",
    "power.png",
    "flutter.png",
    "margins_vs_wind.png",
    "tendon_modes.png",
)


class ReportError(Exception):
    """A user-facing problem (bad bag, output folder exists, ...): one line, exit code 2."""


# --------------------------------------------------------------------------------------------
# Reading


def _stamp_ns(msg: Any) -> int:
    st = msg.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


@dataclass
class Series:
    """Rows of numbers of one topic: stamps (ns) and columns (name -> list, then arrays)."""

    stamp_ns: list[int] = field(default_factory=list)
    cols: dict[str, list[float]] = field(default_factory=dict)

    def add(self, stamp_ns: int, **values: float) -> None:
        self.stamp_ns.append(stamp_ns)
        for k, v in values.items():
            self.cols.setdefault(k, []).append(v)

    def __len__(self) -> int:
        return len(self.stamp_ns)

    @property
    def t_s(self) -> np.ndarray:
        return np.asarray(self.stamp_ns, dtype=np.int64) / 1e9

    def col(self, name: str) -> np.ndarray:
        return np.asarray(self.cols.get(name, []), dtype=float)


@dataclass
class BagData:
    """What the report needs from a bag (SI units; stamps in ns)."""

    path: Path
    topic_counts: dict[str, int]
    topic_types: dict[str, str]
    wind: Series = field(default_factory=Series)
    deck: Series = field(default_factory=Series)
    anchorage: dict[str, Series] = field(default_factory=lambda: {c: Series() for c in CABLES})
    command: dict[str, Series] = field(default_factory=lambda: {c: Series() for c in CABLES})
    status: Series = field(default_factory=Series)
    status_power: list[list[float]] = field(default_factory=list)  # per tendon mean, W
    status_last: dict[str, Any] | None = None
    #: (bag time ns, level, name, message) of every non-OK diagnostic status
    diagnostics: list[tuple[int, int, str, str]] = field(default_factory=list)
    diagnostic_count: int = 0


def _topic_cable(topic: str, head: str, tail: str = "") -> str | None:
    if topic.startswith(head) and topic.endswith(tail):
        cable = topic[len(head) : len(topic) - len(tail)] if tail else topic[len(head) :]
        return cable if cable in CABLES else None
    return None


def read_bag(path: str | Path, progress: Callable[[int, int], None] | None = None) -> BagData:
    """Read the graph's topics of a bag in one pass. Raises ReportError (one line)."""
    path = Path(path)
    try:
        reader = bag_reader.open_reader(path)  # one open: rosbags parses every topic's QoS YAML
    except bag_types.BagError as exc:
        raise ReportError(str(exc)) from None
    try:
        data = BagData(path, {}, {})
        for conn in reader.connections:
            data.topic_counts[conn.topic] = data.topic_counts.get(conn.topic, 0) + conn.msgcount
            data.topic_types[conn.topic] = conn.msgtype
        conns = [c for c in reader.connections if _wanted(c.topic, c.msgtype)]
        if not any(c.topic.startswith("/bridge/") for c in conns):
            raise ReportError(
                f"bag {path} has none of the bridge topics (/bridge/deck/midspan, "
                "/bridge/wind, /bridge/anchorage/<cable>, ...)"
            )
        total = sum(c.msgcount for c in conns)
        store = bag_types.typestore()
        for done, (conn, log_ns, raw) in enumerate(reader.messages(connections=conns), 1):
            if progress is not None and done % 2000 == 0:
                progress(done, total)
            _take(data, conn.topic, log_ns, bag_types.deserialize(conn.msgtype, raw, store))
    except ReportError:
        raise
    except (AttributeError, TypeError) as exc:  # a topic with an unexpected type
        raise ReportError(f"bag {path}: unexpected message content ({exc})") from None
    except Exception as exc:  # rosbags raises several types for damaged storage
        raise ReportError(f"bag {path} is corrupt: {_one_line(exc)}") from None
    finally:
        reader.close()
    if progress is not None:
        progress(total, total)
    return data


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _wanted(topic: str, msgtype: str) -> bool:
    return (
        topic in ("/bridge/wind", "/bridge/deck/midspan", "/bridge/monitor/status", "/diagnostics")
        or _topic_cable(topic, "/bridge/anchorage/") is not None
        or _topic_cable(topic, "/bridge/tendon/", "/command") is not None
    ) and msgtype.split("/")[0] in ("bridge_msgs", "diagnostic_msgs")


def _control_fields(msg: Any) -> dict[str, float]:
    """The control-lost / control-on margins and flutter speeds of a MonitorStatus (NaN where
    not valid, or in a bag written before they existed)."""
    nan = math.nan
    out = {}
    for side in ("lost", "on"):
        valid = bool(getattr(msg, f"control_{side}_prediction_valid", False))
        out[f"{side}_hurwitz"] = float(getattr(msg, f"control_{side}_hurwitz_margin", nan))
        out[f"{side}_speed"] = (
            float(getattr(msg, f"control_{side}_flutter_speed_mps", nan)) if valid else nan
        )
        out[f"{side}_speed_std"] = (
            float(getattr(msg, f"control_{side}_flutter_speed_std_mps", nan)) if valid else nan
        )
    return out


def _take(data: BagData, topic: str, log_ns: int, msg: Any) -> None:
    if topic == "/bridge/deck/midspan":
        data.deck.add(_stamp_ns(msg), z_left=msg.z_left_m, z_right=msg.z_right_m)
    elif topic == "/bridge/wind":
        data.wind.add(
            _stamp_ns(msg),
            mean=msg.mean_speed_mps,
            u=msg.u_fluctuation_mps,
            w=msg.w_fluctuation_mps,
        )
    elif topic == "/bridge/monitor/status":
        data.status.add(
            _stamp_ns(msg),
            sigma_left=msg.sigma_z_left_m,
            sigma_right=msg.sigma_z_right_m,
            mean_wind=msg.mean_wind_mps,
            total_mean_power=msg.total_mean_power_w,
            total_peak_power=msg.total_peak_power_w,
            zw=msg.zw_margin,
            hurwitz=msg.hurwitz_margin,
            speed=msg.predicted_flutter_speed_mps if msg.prediction_valid else math.nan,
            speed_std=msg.predicted_flutter_speed_std_mps if msg.prediction_valid else math.nan,
            level=msg.level,
            **_control_fields(msg),
        )
        by_cable = dict(
            zip(msg.cable_ids, np.asarray(msg.tendon_mean_power_w).tolist(), strict=False)
        )
        data.status_power.append([by_cable.get(c, math.nan) for c in CABLES])
        data.status_last = bag_types.to_dict(msg)
    elif topic == "/diagnostics":
        data.diagnostic_count += 1
        for st in msg.status:
            if int(st.level) != 0:
                data.diagnostics.append((log_ns, int(st.level), st.name, st.message))
    elif (c := _topic_cable(topic, "/bridge/anchorage/")) is not None:
        data.anchorage[c].add(
            _stamp_ns(msg), tension=msg.stay_tension_n, slack=float(bool(msg.slack))
        )
    elif (c := _topic_cable(topic, "/bridge/tendon/", "/command")) is not None:
        data.command[c].add(
            _stamp_ns(msg), s=msg.ram_displacement_m, v=msg.ram_velocity_mps, mode=float(msg.mode)
        )


# --------------------------------------------------------------------------------------------
# Statistics


def eval_times(t_s: np.ndarray, n: int = N_EVAL) -> np.ndarray:
    """Up to n window ends spread over the record (s), always including the last sample."""
    if t_s.size == 0:
        return t_s
    idx = np.unique(np.linspace(0, t_s.size - 1, min(n, t_s.size)).round().astype(int))
    return t_s[idx]


def sigma_series(data: BagData, window_s: float) -> tuple[np.ndarray, np.ndarray, str]:
    """(t_s, sigma (n, 2) left/right in m, source): from the status, else computed."""
    if len(data.status):
        sig = np.column_stack([data.status.col("sigma_left"), data.status.col("sigma_right")])
        return data.status.t_s, sig, "/bridge/monitor/status"
    t = data.deck.t_s
    if t.size < 2:
        return np.zeros(0), np.zeros((0, 2)), "no data"
    z = np.column_stack([data.deck.col("z_left"), data.deck.col("z_right")])
    ends = eval_times(t)
    sig = np.array([batch_window_stats(t, z, te, window_s)[1] for te in ends])
    return ends, sig, f"computed from /bridge/deck/midspan over {window_s:g} s windows"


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
        tens = dict(zip(a.stamp_ns, a.cols["tension"], strict=True))
        per.append(
            {s: (tens[s], v) for s, v in zip(cmd.stamp_ns, cmd.cols["v"], strict=True) if s in tens}
        )
    stamps = sorted(set.intersection(*(set(p) for p in per)))
    if not stamps:
        return None
    tension = np.array([[p[s][0] for p in per] for s in stamps])
    vel = np.array([[p[s][1] for p in per] for s in stamps])
    ok = np.all(np.isfinite(tension), axis=1)  # NaN tension: no load cell
    t = np.asarray(stamps, dtype=np.int64)[ok] / 1e9
    return t, tension[ok], vel[ok]


def power_series(
    data: BagData, window_s: float, aligned: tuple | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """(t_s, per-tendon window mean (n, 4) W, total window mean (n,) W, source)."""
    if len(data.status):
        return (
            data.status.t_s,
            np.asarray(data.status_power, dtype=float),
            data.status.col("total_mean_power"),
            "/bridge/monitor/status",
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


def _rate_hz(stamps_ns: Sequence[int]) -> float | None:
    if len(stamps_ns) < 2:
        return None
    d = np.diff(np.asarray(stamps_ns, dtype=np.int64))
    med = float(np.median(d))
    return 1e9 / med if med > 0 else None


def divergence_info(data: BagData) -> dict:
    """Plant ERRORs in /diagnostics and whether the per-sample topics end early or have gaps."""
    plant_errors = []
    other_errors: dict[tuple[str, str], float] = {}
    for log_ns, level, name, message in data.diagnostics:
        if level != 2:
            continue
        if name.startswith(PLANT_DIAG_PREFIX):
            if not any(e["message"] == message for e in plant_errors):
                plant_errors.append({"name": name, "message": message, "bag_time_s": log_ns / 1e9})
        else:
            other_errors.setdefault((name, message), log_ns / 1e9)
    streams = {"/bridge/deck/midspan": data.deck, "/bridge/wind": data.wind}
    streams.update({f"/bridge/anchorage/{c}": data.anchorage[c] for c in CABLES})
    streams.update({f"/bridge/tendon/{c}/command": data.command[c] for c in CABLES})
    last = {k: s.stamp_ns[-1] / 1e9 for k, s in streams.items() if len(s)}
    rate = _rate_hz(data.deck.stamp_ns)
    ended_early = []
    gaps = 0
    if last and rate:
        t_end = max(last.values())
        ended_early = sorted(k for k, v in last.items() if v < t_end - 2.0 / rate)
        d = np.diff(np.asarray(data.deck.stamp_ns, dtype=np.int64)) / 1e9
        gaps = int(np.sum(d > 2.5 / rate))
    return {
        "diverged": bool(plant_errors),
        "plant_errors": plant_errors,
        "topics_ended_early": ended_early,
        "deck_gaps": gaps,
        "other_errors": [
            {"name": n, "message": m, "first_bag_time_s": t}
            for (n, m), t in sorted(other_errors.items(), key=lambda kv: kv[1])
        ],
    }


def build_summary(data: BagData, window_s: float) -> tuple[dict, dict]:
    """(summary dict, series for the plots)."""
    d = data.deck
    all_t = [
        s.stamp_ns
        for s in (data.deck, data.wind, *data.anchorage.values(), *data.command.values())
        if len(s)
    ]
    t_first = min(s[0] for s in all_t) / 1e9 if all_t else None
    t_last = max(s[-1] for s in all_t) / 1e9 if all_t else None
    summary: dict[str, Any] = {
        "bag": str(data.path),
        "start_s": t_first,
        "end_s": t_last,
        "duration_s": None if t_first is None else t_last - t_first,
        "deck_rate_hz": _rate_hz(d.stamp_ns),
        "samples_per_topic": dict(sorted(data.topic_counts.items())),
    }
    wm, wu = data.wind.col("mean"), data.wind.col("u")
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
    if d.stamp_ns:
        z = np.column_stack([d.col("z_left"), d.col("z_right")])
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
    series = {"sigma": (ts, sig, src), "power": (tp, pm, ptot, psrc)}
    return summary, series


def _power_stats(tension_n: np.ndarray, ram_velocity_mps: np.ndarray) -> dict:
    """Whole-record statistics of -T dS/dt (W and hp), bridge_monitor.power.power_summary."""
    ps = power_summary(tension_n, ram_velocity_mps)
    return {
        "samples": ps.count,
        "mean_w": dict(zip(CABLES, ps.mean_w.tolist(), strict=True)),
        "peak_w": dict(zip(CABLES, ps.peak_w.tolist(), strict=True)),
        "rms_w": dict(zip(CABLES, ps.rms_w.tolist(), strict=True)),
        "total_mean_w": ps.total_mean_w,
        "total_mean_hp": float(watts_to_hp(ps.total_mean_w)),
        "total_rms_w": ps.total_rms_w,
        "total_peak_w": ps.total_peak_w,
        "total_peak_hp": float(watts_to_hp(ps.total_peak_w)),
    }


def _modes_summary(data: BagData) -> dict:
    out = {}
    for c in CABLES:
        cmd = data.command[c]
        if not len(cmd):
            continue
        modes = cmd.col("mode").astype(int)
        changes = np.flatnonzero(np.diff(modes)) + 1
        out[c] = {
            "final": MODE_NAMES.get(int(modes[-1]), str(modes[-1])),
            "samples": {
                MODE_NAMES.get(int(m), str(m)): int(np.sum(modes == m)) for m in np.unique(modes)
            },
            "changes": [
                {"t_s": float(cmd.t_s[i]), "to": MODE_NAMES.get(int(modes[i]), str(modes[i]))}
                for i in changes[:50]
            ],
        }
    return out


def _final_status(data: BagData) -> dict | None:
    s = data.status_last
    if s is None:
        return None
    st = s["header"]["stamp"]
    return {
        "t_s": st["sec"] + 1e-9 * st["nanosec"],
        "window_s": s["window_s"],
        "window_filled_s": s["window_filled_s"],
        "mean_wind_mps": _finite(s["mean_wind_mps"]),
        "zw_margin": _finite(s["zw_margin"]),
        "hurwitz_margin": _finite(s["hurwitz_margin"]),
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
        "level": LEVEL_NAMES.get(int(s["level"]), str(s["level"])),
        "message": s["message"],
    }


def _side_summary(s: dict, side: str) -> dict:
    """Final control-lost or control-on margins, flutter speed and reason of a status dict."""
    key = f"control_{side}"
    valid = bool(s.get(f"{key}_prediction_valid", False))
    return {
        "zw_margin": _finite(s.get(f"{key}_zw_margin")),
        "hurwitz_margin": _finite(s.get(f"{key}_hurwitz_margin")),
        "flutter_speed_mps": _finite(s.get(f"{key}_flutter_speed_mps")) if valid else None,
        "flutter_speed_std_mps": _finite(s.get(f"{key}_flutter_speed_std_mps")) if valid else None,
        "reason": s.get(f"{key}_reason", "not in this bag"),
    }


# --------------------------------------------------------------------------------------------
# Plots


def _envelope(
    t: np.ndarray, x: np.ndarray, n: int = MAX_PLOT_POINTS
) -> tuple[np.ndarray, np.ndarray]:
    """At most ~n points that keep each bin's min and max (for plotting long records)."""
    if t.size <= n:
        return t, x
    bins = n // 2
    edges = np.linspace(0, t.size, bins + 1).astype(int)
    tt, xx = [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if b <= a:
            continue
        seg = x[a:b]
        i, j = int(np.argmin(seg)), int(np.argmax(seg))
        for k in sorted((i, j)):
            tt.append(t[a + k])
            xx.append(seg[k])
    return np.asarray(tt), np.asarray(xx)


def _no_data(ax: Any, text: str = "no data") -> None:
    ax.text(
        0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=14, color="0.4"
    )


def write_plots(data: BagData, summary: dict, series: dict, out: Path) -> list[Path]:
    """The six PNG files (see the module docstring); returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []

    def save(fig: Any, name: str) -> None:
        fig.tight_layout()
        p = out / name
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)

    # wind
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    w = data.wind
    if len(w):
        t = w.t_s
        a1.plot(*_envelope(t, w.col("mean") + w.col("u")), lw=0.5, color="0.6", label="mean + u'")
        a1.plot(t, w.col("mean"), lw=1.5, label="mean")
        a2.plot(*_envelope(t, w.col("u")), lw=0.5, label="u' (along-wind)")
        a2.plot(*_envelope(t, w.col("w")), lw=0.5, label="w' (vertical)")
        a1.legend(loc="upper left")
        a2.legend(loc="upper left")
    else:
        _no_data(a1)
        _no_data(a2)
    a1.set_ylabel("wind at deck height (m/s)")
    a2.set_ylabel("fluctuation (m/s)")
    a2.set_xlabel("time (s)")
    a1.set_title("Wind")
    save(fig, "wind.png")

    # deck
    fig, ax = plt.subplots(figsize=(9, 4))
    d = data.deck
    if len(d):
        ax.plot(*_envelope(d.t_s, d.col("z_left")), lw=0.5, label="z_left")
        ax.plot(*_envelope(d.t_s, d.col("z_right")), lw=0.5, label="z_right")
        ax.legend(loc="upper left")
    else:
        _no_data(ax)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("midspan displacement (m, up)")
    ax.set_title("Deck motion at midspan")
    save(fig, "deck.png")

    # sigma_Z
    fig, ax = plt.subplots(figsize=(9, 4))
    ts, sig, src = series["sigma"]
    if sig.size and np.any(np.isfinite(sig)):
        ax.plot(ts, sig[:, 0], label="sigma z_left")
        ax.plot(ts, sig[:, 1], "--", label="sigma z_right")
        ax.legend(loc="upper left")
    else:
        _no_data(ax)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("sigma_Z (m)")
    ax.set_title(f"sigma_Z at midspan ({src})", fontsize=10)
    save(fig, "sigma_z.png")

    # power
    fig, ax = plt.subplots(figsize=(9, 4))
    tp, pm, ptot, psrc = series["power"]
    if tp.size and np.any(np.isfinite(ptot)):
        for i, c in enumerate(CABLES):
            ax.plot(tp, pm[:, i], lw=0.8, label=c)
        ax.plot(tp, ptot, "k", lw=1.5, label="total")
        ax.legend(loc="upper left", ncol=5)
        sec = ax.secondary_yaxis("right", functions=(watts_to_hp, lambda hp: hp * 745.69987))
        sec.set_ylabel("hp")
    else:
        _no_data(ax)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("window mean of -T dS/dt (W)")
    ax.set_title(f"Control power ({psrc})", fontsize=10)
    save(fig, "power.png")

    # flutter margin and prediction
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    s = data.status
    if len(s):
        t = s.t_s
        for ax, key, label in (
            (a1, "zw", "ZW margin F ((rad/s)^4)"),
            (a2, "hurwitz", "Hurwitz margin (-)"),
        ):
            y = s.col(key)
            if np.any(np.isfinite(y)):
                ax.plot(t, y, ".-", ms=3)
                ax.axhline(0.0, color="r", lw=0.8)
            else:
                _no_data(ax, "no data (no identification yet)")
            ax.set_ylabel(label)
        v, e = s.col("speed"), s.col("speed_std")
        if np.any(np.isfinite(v)):
            a3.plot(t, v, label="predicted flutter speed")
            a3.fill_between(t, v - e, v + e, alpha=0.3, label="+- 1 std")
        else:
            _no_data(a3, "no data (no valid prediction)")
        if np.any(np.isfinite(s.col("mean_wind"))):
            a3.plot(t, s.col("mean_wind"), "k--", lw=0.8, label="mean wind (window)")
        a3.legend(loc="upper left")
    else:
        for ax in (a1, a2, a3):
            _no_data(ax, "no data (no /bridge/monitor/status)")
        a1.set_ylabel("ZW margin F ((rad/s)^4)")
        a2.set_ylabel("Hurwitz margin (-)")
    a3.set_ylabel("speed (m/s)")
    a3.set_xlabel("time (s)")
    a1.set_title("Flutter margin and predicted flutter speed")
    save(fig, "flutter.png")

    # both margins and flutter speeds against the mean wind
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    drawn = speeds = False
    if len(s):
        u = s.col("mean_wind")
        for side, label, style in (
            ("lost", "control lost (open loop)", "C3"),
            ("on", "control on (closed loop)", "C0"),
        ):
            h = s.col(f"{side}_hurwitz")
            if np.any(np.isfinite(h)):
                a1.plot(u, h, ".", ms=3, color=style, label=label)
                drawn = True
            v, e = s.col(f"{side}_speed"), s.col(f"{side}_speed_std")
            if np.any(np.isfinite(v)):
                a2.errorbar(u, v, yerr=e, fmt=".", ms=3, color=style, alpha=0.6, label=label)
                speeds = True
        a1.axhline(0.0, color="k", lw=0.8)
        if np.any(np.isfinite(u)):
            lim = [np.nanmin(u), np.nanmax(u)]
            a2.plot(lim, lim, "k--", lw=0.8, label="mean wind")
    if drawn:
        a1.legend(loc="best")
        a2.legend(loc="best")
    else:
        _no_data(a1, "no data (no control-lost / control-on margins)")
    if not speeds:
        _no_data(a2, "no predicted flutter speed yet (the trend needs four independent windows)")
    a1.set_ylabel("normalized Hurwitz margin (-)")
    a2.set_ylabel("predicted flutter speed (m/s)")
    a2.set_xlabel("window mean wind (m/s)")
    a1.set_title("Flutter margins with control lost and with control on")
    save(fig, "margins_vs_wind.png")

    # tendon modes
    fig, ax = plt.subplots(figsize=(9, 3.5))
    drawn = False
    for i, c in enumerate(CABLES):
        cmd = data.command[c]
        if not len(cmd):
            continue
        modes = cmd.col("mode")
        t = cmd.t_s
        keep = np.concatenate([[0], np.flatnonzero(np.diff(modes)) + 1, [modes.size - 1]])
        ax.step(t[keep], modes[keep] + 0.06 * (i - 1.5), where="post", label=c)
        drawn = True
    if drawn:
        ax.legend(loc="upper left", ncol=4)
    else:
        _no_data(ax)
    ax.set_yticks(list(MODE_NAMES), list(MODE_NAMES.values()))
    ax.set_ylim(-0.5, 3.5)
    ax.set_xlabel("time (s)")
    ax.set_title("Tendon modes")
    save(fig, "tendon_modes.png")
    return files


# --------------------------------------------------------------------------------------------
# Summary text


def _f(x: Any, spec: str = ".4g") -> str:
    return "no data" if x is None else format(x, spec)


def summary_markdown(s: dict) -> str:
    """The summary as a short markdown page."""
    lines = [f"# Run report: {s['bag']}", ""]
    lines += [
        f"- duration: {_f(s['duration_s'], '.3f')} s (stamps {_f(s['start_s'], '.3f')} to "
        f"{_f(s['end_s'], '.3f')} s), deck rate {_f(s['deck_rate_hz'], '.5g')} Hz"
    ]
    w = s["wind"]
    if w:
        lines.append(
            f"- mean wind {w['mean_min_mps']:.2f} to {w['mean_max_mps']:.2f} m/s "
            f"(with u': {w['total_min_mps']:.2f} to {w['total_max_mps']:.2f} m/s)"
        )
    sz = s["sigma_z"]
    if sz:
        lines.append(
            f"- max sigma_Z {sz['max_m']:.5g} m at t = {sz['max_t_s']:.1f} s "
            f"(left {sz['max_left_m']:.5g}, right {sz['max_right_m']:.5g}; "
            f"{sz['source']})"
        )
    p = s["power"]
    if p:
        lines.append(
            f"- control power over the record: mean {p['total_mean_w']:.5g} W "
            f"({p['total_mean_hp']:.4g} hp), RMS {p['total_rms_w']:.5g} W, peak "
            f"{p['total_peak_w']:.5g} W ({p['total_peak_hp']:.4g} hp)"
        )
    else:
        lines.append("- control power: no data")
    sl = s["slack"]
    lines.append(f"- slack samples (|dT| >= T0): {sl['total']} {sl['samples']}")
    modes = s["tendon_modes"]
    if modes:
        lines.append(
            "- tendon modes (final): " + ", ".join(f"{c} {m['final']}" for c, m in modes.items())
        )
    fs = s["final_status"]
    if fs:
        pred = (
            f"{_f(fs['predicted_flutter_speed_mps'])} +- "
            f"{_f(fs['predicted_flutter_speed_std_mps'])} m/s"
            if fs["prediction_valid"]
            else "no valid prediction"
        )
        lines.append(
            f"- final monitor status (t = {fs['t_s']:.1f} s): ZW margin "
            f"{_f(fs['zw_margin'])}, Hurwitz margin {_f(fs['hurwitz_margin'])}, "
            f"predicted flutter speed {pred}; {fs['level']}: {fs['message']}"
        )
        for side, label in (("control_lost", "control lost"), ("control_on", "control on")):
            c = fs[side]
            speed = (
                f"{_f(c['flutter_speed_mps'])} +- {_f(c['flutter_speed_std_mps'])} m/s"
                if c["flutter_speed_mps"] is not None
                else f"n/a ({c['reason']})"
            )
            lines.append(
                f"- {label}: Hurwitz margin {_f(c['hurwitz_margin'])}, ZW margin "
                f"{_f(c['zw_margin'])}, predicted flutter speed {speed}"
            )
    else:
        lines.append("- monitor status: no data (no /bridge/monitor/status)")
    dv = s["divergence"]
    if dv["diverged"]:
        lines.append("- **DIVERGED**: " + "; ".join(e["message"] for e in dv["plant_errors"]))
    if dv["topics_ended_early"]:
        lines.append("- topics ending early: " + ", ".join(dv["topics_ended_early"]))
    if dv["deck_gaps"]:
        lines.append(f"- gaps in the deck samples: {dv['deck_gaps']}")
    if not (dv["diverged"] or dv["topics_ended_early"] or dv["deck_gaps"]):
        lines.append("- no divergence, no early end")
    lines += ["", "| topic | messages |", "|---|---|"]
    lines += [f"| `{t}` | {n} |" for t, n in s["samples_per_topic"].items()]
    lines += ["", "Plots: " + ", ".join(f"[{n}]({n})" for n in PNG_FILES), ""]
    return "\n".join(lines)


def _json_safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


# --------------------------------------------------------------------------------------------
# Output folder and command line


def output_dir(bag: Path, out: str | None, force: bool) -> Path:
    """The folder to write (created). Never overwrites files silently (see module docstring)."""
    if out is not None:
        p = Path(out)
        if p.exists() and not p.is_dir():
            raise ReportError(f"output {p} exists and is not a folder")
        if p.is_dir() and any(p.iterdir()) and not force:
            raise ReportError(
                f"output folder {p} exists and is not empty (use --force to "
                "overwrite the report files in it, or another -o)"
            )
        p.mkdir(parents=True, exist_ok=True)
        return p
    base = bag.resolve().parent / f"{bag.resolve().name}_report"
    p, n = base, 1
    while p.exists() and not force:
        n += 1
        p = base.with_name(f"{base.name}_{n}")
    p.mkdir(parents=True, exist_ok=True)
    return p


def make_report(
    bag: str | Path,
    out: str | None = None,
    window_s: float = DEFAULT_WINDOW_S,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[dict, Path, list[Path]]:
    """Read bag, write the plots and summaries; return (summary, folder, files written)."""
    if not (window_s > 0 and math.isfinite(window_s)):
        raise ReportError(f"--window must be a positive number of seconds, got {window_s}")
    bag = Path(bag)
    data = read_bag(bag, progress)
    folder = output_dir(bag, out, force)
    summary, series = build_summary(data, window_s)
    summary = _json_safe(summary)
    files = write_plots(data, summary, series, folder)
    (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (folder / "summary.md").write_text(summary_markdown(summary))
    files += [folder / "summary.json", folder / "summary.md"]
    return summary, folder, files


def _tty_progress(stream: Any = sys.stderr) -> Callable[[int, int], None] | None:
    if not (hasattr(stream, "isatty") and stream.isatty()):
        return None
    last = [0.0]

    def show(done: int, total: int) -> None:
        now = time.monotonic()
        if done < total and now - last[0] < 0.1:
            return
        last[0] = now
        frac = done / total if total else 1.0
        n = int(frac * 30)
        stream.write(f"\rreading bag [{'#' * n}{'.' * (30 - n)}] {done}/{total} messages")
        if done >= total:
            stream.write("\n")
        stream.flush()

    return show


def build_parser() -> bag_cli.ArgumentParser:
    """The bridge-report argument parser (usage errors: one line, exit 2)."""
    p = bag_cli.ArgumentParser(
        prog=PROG,
        description=("Plots (PNG) and a summary (JSON, markdown) of a recorded bridge run."),
    )
    p.add_argument("bag", help="rosbag2 bag folder")
    p.add_argument(
        "-o",
        "--output",
        default=None,
        metavar="DIR",
        help="output folder (default: <BAG>_report, numbered if it exists)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument(
        "--window",
        type=float,
        default=DEFAULT_WINDOW_S,
        metavar="S",
        help="window of sigma_Z and power computed from the raw topics when the bag "
        f"has no monitor status, s (default {DEFAULT_WINDOW_S:g})",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="write into an existing output folder, overwriting the report files",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of bridge-report / `ros2 run bridge_monitor report`."""
    args = build_parser().parse_args(argv)
    try:
        summary, folder, files = make_report(
            args.bag, args.output, args.window, args.force, _tty_progress()
        )
    except ReportError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2
    except OSError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(summary_markdown(summary).split("\n| topic")[0].rstrip())
        print(f"report: {folder} ({len(files)} files)")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
