"""The run report's plots (matplotlib, PNG) from a bag's data and summary (report_data).

  wind.png          mean wind at deck height and the fluctuations u', w' (m/s)
  deck.png          midspan edge displacements z_left, z_right (m, up)
  sigma_z.png       sigma_Z of both edges (m): from /bridge/monitor/status when the bag has it,
                    else computed over a sliding window (running_stats)
  power.png         control power -T dS/dt (W): window mean per tendon and total, from the status
                    or computed from stay tension and ram velocity (bridge_monitor.power)
  flutter.png       Zimmerman-Weissenburger and normalized Hurwitz margins, predicted flutter
                    speed with its standard uncertainty (from the status; "no data" without)
  margins_vs_wind.png  control-lost and control-on Hurwitz margins and flutter speeds against
                    the window mean wind (from the status)
  tendon_modes.png  each tendon's mode (INACTIVE, ACTIVE, HOLD, FAULT) over time
  latency.png       the plant's sensor-to-ram latency (command ages, its /diagnostics): the
                    histogram of every age since start (the last status's, log-spaced bins
                    of bridge_plant.command_age) and the p50, p99 and max against time;
                    "no sensor-to-ram latency" where the bag has none (in-process simulator)

Times on the plots are the messages' header stamps (sim time), in s.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bridge_graph import contract
from bridge_graph.contract import CABLES, MODE_NAMES
from bridge_monitor.report_data import NO_LATENCY, BagData, LatencySeries, flutter_speed
from bridge_plant.command_age import BIN_EDGES_MS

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
    "latency.png",
)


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


def no_identification_text(statuses: Sequence[Any]) -> str:
    """Why flutter.png's margin panels are empty: the output-only identification is off while
    the tendons dither (the status's control_lost_source says the closed-loop one runs), or it
    has not run yet."""
    if any(getattr(m, "control_lost_source", "").startswith("closed-loop") for m in statuses):
        return (
            "no data (output-only identification is off while the tendons dither;\n"
            "margins_vs_wind.png has the margins under control)"
        )
    return "no data (no identification yet)"


def _no_data(ax: Any, text: str = "no data") -> None:
    ax.text(
        0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=14, color="0.4"
    )


def write_plots(
    data: BagData, summary: dict[str, Any], series: dict[str, Any], out: Path
) -> list[Path]:
    """The PNG files of PNG_FILES (see the module docstring); returns their paths."""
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
        mean, u = w.col("mean_speed_mps"), w.col("u_fluctuation_mps")
        a1.plot(*_envelope(t, mean + u), lw=0.5, color="0.6", label="mean + u'")
        a1.plot(t, mean, lw=1.5, label="mean")
        a2.plot(*_envelope(t, u), lw=0.5, label="u' (along-wind)")
        a2.plot(*_envelope(t, w.col("w_fluctuation_mps")), lw=0.5, label="w' (vertical)")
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
        ax.plot(*_envelope(d.t_s, d.col("z_left_m")), lw=0.5, label="z_left")
        ax.plot(*_envelope(d.t_s, d.col("z_right_m")), lw=0.5, label="z_right")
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
        # the conversions are elementwise: they take the axis's arrays as they take floats
        to_hp = (contract.watts_to_hp, contract.hp_to_watts)
        sec = ax.secondary_yaxis("right", functions=to_hp)  # type: ignore[arg-type]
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
    none_yet = no_identification_text(s.messages)
    if len(s):
        t = s.t_s
        for ax, key, label in (
            (a1, "zw_margin", "ZW margin F ((rad/s)^4)"),
            (a2, "hurwitz_margin", "Hurwitz margin (-)"),
        ):
            y = s.col(key)
            if np.any(np.isfinite(y)):
                ax.plot(t, y, ".-", ms=3)
                e = s.col_or_nan(f"{key}_std")
                if np.any(np.isfinite(e)):
                    ax.fill_between(t, y - e, y + e, alpha=0.3, label="+- 1 std")
                    ax.legend(loc="best")
                ax.axhline(0.0, color="r", lw=0.8)
            else:
                _no_data(ax, none_yet)
            ax.set_ylabel(label)
        v, e = flutter_speed(s)
        if np.any(np.isfinite(v)):
            a3.plot(t, v, label="predicted flutter speed")
            a3.fill_between(t, v - e, v + e, alpha=0.3, label="+- 1 std")
        else:
            _no_data(a3, "no data (no valid prediction)")
        if np.any(np.isfinite(s.col("mean_wind_mps"))):
            a3.plot(t, s.col("mean_wind_mps"), "k--", lw=0.8, label="mean wind (window)")
        a3.legend(loc="upper left")
    else:
        for ax in (a1, a2, a3):
            _no_data(ax, f"no data (no {contract.MONITOR_STATUS_TOPIC})")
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
        u = s.col("mean_wind_mps")
        for side, label, style in (
            ("lost", "control lost (open loop)", "C3"),
            ("on", "control on (closed loop)", "C0"),
        ):
            h = s.col(f"control_{side}_hurwitz_margin")
            if np.any(np.isfinite(h)):
                e = s.col_or_nan(f"control_{side}_hurwitz_margin_std")
                err = np.where(np.isfinite(e), e, 0.0)
                a1.errorbar(u, h, yerr=err, fmt=".", ms=3, color=style, alpha=0.6, label=label)
                drawn = True
            v, e = flutter_speed(s, side)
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
    a1.set_ylabel("normalized Hurwitz margin (-), +- 1 std")
    a2.set_ylabel("predicted flutter speed (m/s), +- 1 std")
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

    fig = latency_figure(plt, series["latency"])
    save(fig, "latency.png")
    return files


def latency_figure(plt: Any, lat: LatencySeries) -> Any:
    """The sensor-to-ram latency figure: histogram above, percentiles against time below."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 7))
    edges = np.asarray(BIN_EDGES_MS)
    if lat.histogram is not None and lat.histogram.sum():
        counts = lat.histogram
        # the bins between the edges; under the first and over the last are named in the title
        a1.bar(edges[:-1], counts[1:-1], width=np.diff(edges), align="edge", edgecolor="k", lw=0.3)
        a1.set_xscale("log")
        used = np.flatnonzero(counts[1:-1])  # the occupied bins, a bin either side
        lo, hi = (used[0], used[-1] + 1) if used.size else (0, edges.size - 1)
        a1.set_xlim(edges[max(0, lo - 1)], edges[min(edges.size - 1, hi + 1)])
        a1.set_xlabel("command age (ms)")
        a1.set_ylabel("commands")
        a1.set_title(
            f"Sensor-to-ram latency: {int(counts.sum())} commands since start (at "
            f"t = {lat.histogram_t_s:.1f} s); under {edges[0]:g} ms: {int(counts[0])}, "
            f"{edges[-1]:g} ms or more: {int(counts[-1])}",
            fontsize=9,
        )
    else:
        _no_data(a1, "no sensor-to-ram latency in this bag")
        a1.set_title(NO_LATENCY, fontsize=8)
    if len(lat):
        a2.semilogy(lat.t_s, lat.p50_ms, ".-", ms=3, label="p50 (recent)")
        a2.semilogy(lat.t_s, lat.p99_ms, ".-", ms=3, label="p99 (recent)")
        a2.semilogy(lat.t_s, lat.max_ms, "k--", lw=0.8, label="max (since start)")
        a2.legend(loc="upper left")
    else:
        _no_data(a2)
    a2.set_xlabel("time (s)")
    a2.set_ylabel("command age (ms)")
    return fig
