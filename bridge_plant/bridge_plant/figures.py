"""The thesis's figures 7-26 recomputed, and the chapter-VII comparison table.

Captions (appendix 3) give each figure's quantity; the plotted axes, ranges and most curve
parameters were lost with the figures, so the ranges below are our choice, stated on every
plot: figures 7-14 plot the flutter speed / frequency against tau for several eps (the text
names eps = 0.5-0.6, tau = 0.25-0.29 for the acceleration sensor); figures 15-18 use the
legends of the captions; figures 19-26 plot, at u = 45 m/s (chapter VII 3), the ratio
sigma_Z(l/2) controlled / uncontrolled and the average power against tau for several eps
(the text names eps = 0.1, 0.75 for Bridge 1 and 0.25, 0.4 for Bridge 2).

As in the thesis (chapter VII 2(ii)), flutter points beyond the flutter-derivative data
(Ur > 10) are not plotted.

Each figure is computed first (pure functions returning the numbers it shows, which the
comparison table reuses), then plotted (matplotlib), then written.

Plain module: no ROS import (matplotlib with the Agg backend).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from bridge_graph.contract import watts_to_hp
from bridge_plant.bridge import Bridge, load_bridge
from bridge_plant.flutter import FlutterResult, flutter, stability_map
from bridge_plant.response import ResponseResult, response

#: u of chapter VII 3 (m/s) for figures 19-26 and the sigma comparison.
U_DEMO = 45.0
FIG15_GAINS = {
    "sitka": (("acceleration", 0.1, 10.0), ("velocity", 0.5, 8.0), ("displacement", 1.0, -15.0)),
    "flexible": (("acceleration", 0.1, 10.0), ("velocity", 0.4, 3.64), ("displacement", 1.0, -2.8)),
}
FLUTTER_EPS = {
    "acceleration": (0.1, 0.25, 0.5, 0.6, 0.75, 1.0),
    "velocity": (0.1, 0.25, 0.5, 0.75, 1.0),
}
FLUTTER_TAU = {
    "acceleration": np.concatenate([np.linspace(0.0, 0.05, 11), np.linspace(0.06, 0.3, 13)]),
    "velocity": np.linspace(0.0, 1.0, 26),
}
RATIO_EPS = {
    "sitka": {"acceleration": (0.1, 0.25, 0.5, 1.0), "velocity": (0.1, 0.25, 0.5, 0.75)},
    "flexible": {"acceleration": (0.1, 0.25, 0.5, 1.0), "velocity": (0.1, 0.25, 0.4, 0.75)},
}
RATIO_TAU = np.concatenate([[0.0, 0.05, 0.1, 0.2, 0.3, 0.4], np.linspace(0.5, 10.0, 20)])
WINDS = np.arange(5.0, 100.01, 2.5)
LABEL = {"sitka": "Bridge 1", "flexible": "Bridge 2"}


@dataclass
class Row:
    """One line of the comparison table."""

    quantity: str
    where: str
    thesis: float
    ours: float | None
    unit: str
    note: str = ""

    @property
    def rel_diff(self) -> float | None:
        """(ours - thesis) / thesis, None when either is missing or infinite."""
        if self.ours is None or not math.isfinite(self.ours) or self.thesis == 0:
            return None
        return (self.ours - self.thesis) / self.thesis


def _flutter_curves(b: Bridge, sensor: str, grids: Grids) -> Curves:
    """Per eps, against tau: flutter speed 'u' (m/s), frequency 'w' (rad/s), 'ok' within data."""
    out = {}
    for e in grids.flutter_eps[sensor]:
        u, w, within = [], [], []
        for t in grids.flutter_tau[sensor]:
            r = flutter(b, sensor, e, float(t), u_max_mps=_u_data_max(b))
            ok = r.flutter_speed_mps is not None and r.flutter_speed_mps > 0 and r.within_data
            u.append(r.flutter_speed_mps if ok else np.nan)
            w.append(r.flutter_frequency_radps if ok else np.nan)
            within.append(ok)
        out[e] = {"u": np.array(u, float), "w": np.array(w, float), "ok": np.array(within)}
    return out


def _u_data_max(b: Bridge) -> float:
    """A search limit safely past the data's end (Ur_max at w* up to 1.5 w_f), m/s."""
    return b.flutter_derivatives.ur_max * b.width_m * 1.5 * b.omega_f_radps / (2 * math.pi)


def _first_tau_without_flutter(
    b: Bridge, sensor: str, eps: float, tau_hi: float, u_max_mps: float | None = None
) -> float:
    """Smallest tau with no flutter within the data (the curve leaves the plot: 'vertical').

    With u_max_mps given: smallest tau with no flutter at all up to u_max_mps, the
    derivatives extrapolated past the data.
    """

    def gone(t: float) -> bool:
        if u_max_mps is not None:
            return flutter(b, sensor, eps, t, u_max_mps=u_max_mps).flutter_speed_mps is None
        r = flutter(b, sensor, eps, t, u_max_mps=_u_data_max(b))
        return r.flutter_speed_mps is None or not r.within_data

    if not gone(tau_hi):
        return math.inf
    lo, hi = 0.0, tau_hi
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if gone(mid) else (mid, hi)
    return hi


def make_figures(
    out_dir: str | Path, progress: Callable[[str], None] | None = None, quick: bool = False
) -> dict[str, Any]:
    """Write fig07.png ... fig26.png, comparison.md and comparison.json into out_dir.

    Returns the comparison as a dict. progress(msg) is called before each step. quick=True
    uses coarse grids (every 4th tau, every 4th wind, fewer eps): a smoke test, not the
    figures.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if quick:
        grids = Grids(
            flutter_eps={k: v[::3] for k, v in FLUTTER_EPS.items()},
            flutter_tau={k: v[::4] for k, v in FLUTTER_TAU.items()},
            ratio_eps={
                "sitka": {"acceleration": (0.1,), "velocity": (0.75,)},
                "flexible": {"acceleration": (0.25,), "velocity": (0.4,)},
            },
            ratio_tau=RATIO_TAU[::5],
            winds=WINDS[::4],
        )
    else:
        grids = Grids(FLUTTER_EPS, FLUTTER_TAU, RATIO_EPS, RATIO_TAU, WINDS)
    return _make(out, progress, grids)


@dataclass
class Grids:
    """Parameter grids of the figures."""

    flutter_eps: dict[str, Any]
    flutter_tau: dict[str, Any]
    ratio_eps: dict[str, Any]
    ratio_tau: np.ndarray
    winds: np.ndarray


#: Figures of the flutter speed and frequency against tau (figures 7-14), per (bridge, sensor).
FLUTTER_FIGURES: dict[tuple[str, str], tuple[int, int]] = {
    ("sitka", "acceleration"): (7, 9),
    ("sitka", "velocity"): (8, 10),
    ("flexible", "acceleration"): (11, 13),
    ("flexible", "velocity"): (12, 14),
}
#: Figures of sigma_Z(l/2) and of the mean power against the wind (figures 15-18), per bridge.
SWEEP_FIGURES: dict[str, tuple[int, int]] = {"sitka": (15, 16), "flexible": (17, 18)}
#: Figures of the sigma_Z ratio and of the power at U_DEMO against tau (figures 19-26).
RATIO_FIGURES: dict[tuple[str, str], tuple[int, int]] = {
    ("sitka", "acceleration"): (19, 21),
    ("sitka", "velocity"): (20, 22),
    ("flexible", "acceleration"): (23, 25),
    ("flexible", "velocity"): (24, 26),
}
#: Sensors of the eq-135 stability maps, one panel each.
MAP_SENSORS: tuple[str, ...] = ("displacement", "velocity", "acceleration")
#: The chapter-VII 3 reduction points of the table: (bridge, sensor, eps, thesis reduction in %,
#: thesis power bound in hp, figures).
REDUCTION_POINTS: tuple[tuple[str, str, float, float, float, str], ...] = (
    ("sitka", "acceleration", 0.1, 50.0, 10.0, "19/21"),
    ("sitka", "velocity", 0.75, 40.0, 10.0, "20/22"),
    ("flexible", "acceleration", 0.25, 82.0, 20.0, "23/25"),
    ("flexible", "velocity", 0.4, 84.0, 20.0, "24/26"),
)

#: A control case of the wind sweeps: (sensor, eps, tau); ("none", 0, 0) is no control.
Case = tuple[str, float, float]
#: A wind sweep: each case's response at each mean wind of the grid.
Sweep = dict[Case, list[ResponseResult]]
#: Curves against tau, per eps: {eps: {quantity: values over the tau grid}}.
Curves = dict[float, dict[str, np.ndarray]]


def _make(out: Path, progress: Callable[[str], None] | None, grids: Grids) -> dict[str, Any]:
    """Every figure (computed, then plotted) and the comparison table; see make_figures."""
    say = progress or (lambda _m: None)
    bridges = {n: load_bridge(n) for n in ("sitka", "flexible")}
    steps = 2 * len(FLUTTER_FIGURES) + 2 * len(SWEEP_FIGURES) + 2 * len(RATIO_FIGURES)
    steps += len(bridges) + 1
    k = 0

    def step(msg: str) -> None:
        nonlocal k
        k += 1
        say(f"[{k:2d}/{steps}] {msg}")

    base = {n: flutter(b) for n, b in bridges.items()}
    max_gain: dict[tuple[str, str], float] = {}
    for (name, sensor), nums in FLUTTER_FIGURES.items():
        b = bridges[name]
        step(f"figures {nums[0]} and {nums[1]}: {LABEL[name]}, {sensor} sensor, flutter iteration")
        curves = _flutter_curves(b, sensor, grids)
        u0 = base[name].flutter_speed_mps
        assert u0 is not None  # the uncontrolled bridges flutter
        _plot_flutter(
            out, name, sensor, nums, grids.flutter_tau[sensor], curves, u0, b.omega_f_radps
        )
        max_gain[(name, sensor)] = _max_flutter_gain(curves, u0)
        step(f"figure {nums[1]} done; flutter frequency trends recorded")

    sweeps: dict[str, Sweep] = {}
    for name, (fs, fp) in SWEEP_FIGURES.items():
        step(f"figures {fs} and {fp}: {LABEL[name]}, sigma_Z and power against wind")
        cases: list[Case] = [("none", 0.0, 0.0), *FIG15_GAINS[name]]
        sweeps[name] = _wind_sweep(bridges[name], cases, grids.winds)
        _plot_sweep_sigma(out / f"fig{fs}.png", name, fs, grids.winds, sweeps[name])
        step(f"figure {fs} written")
        _plot_sweep_power(out / f"fig{fp}.png", name, fp, grids.winds, sweeps[name])

    ratio_data: dict[tuple[str, str], Curves] = {}
    for (name, sensor), (fr, fp) in RATIO_FIGURES.items():
        step(f"figures {fr} and {fp}: {LABEL[name]}, {sensor}, ratio and power at {U_DEMO:g} m/s")
        data = _ratio_curves(bridges[name], sensor, grids.ratio_eps[name][sensor], grids.ratio_tau)
        ratio_data[(name, sensor)] = data
        _plot_ratio(out, name, sensor, (fr, fp), grids.ratio_tau, data)
        step(f"figures {fr} and {fp} written")

    eps_grid, tau_grid = _stability_grids(grids)
    for name, b in bridges.items():
        step(f"eq 135: stable regions of {LABEL[name]} at {U_DEMO:g} m/s")
        maps = {s: stability_map(b, s, eps_grid, tau_grid, U_DEMO) for s in MAP_SENSORS}
        _plot_stability(out / f"eq135_{name}.png", name, eps_grid, tau_grid, maps)

    step("comparison table")
    rows = _comparison_rows(bridges, base, sweeps, ratio_data, max_gain, grids.ratio_tau)
    return _write_comparison(out, rows)


# ---- compute steps: the numbers each figure and the table need ---------------------------------
def _max_flutter_gain(curves: Curves, u0_mps: float) -> float:
    """Largest flutter speed of the curves (within the data) over the uncontrolled one u0."""
    allu = np.concatenate([c["u"] for c in curves.values()])
    return float(np.nanmax(allu)) / u0_mps


def _wind_sweep(b: Bridge, cases: list[Case], winds: np.ndarray) -> Sweep:
    """The frequency-domain response (sigma_Z, power) of each case at each mean wind (m/s)."""
    return {c: [response(b, float(u), *c) for u in winds] for c in cases}


def _ratio_curves(
    b: Bridge, sensor: str, eps_values: tuple[float, ...], taus: np.ndarray
) -> Curves:
    """Per eps, against tau at U_DEMO: 'ratio' sigma_Zc(l/2) / sigma_Z0(l/2) and 'hp' (hp)."""
    s0 = response(b, U_DEMO).sigma_z_m
    data = {}
    for e in eps_values:
        rr = [response(b, U_DEMO, sensor, e, float(t)) for t in taus]
        data[e] = {
            "ratio": np.array([r.sigma_z_m / s0 for r in rr]),
            "hp": np.array([watts_to_hp(r.mean_power_w) for r in rr]),
        }
    return data


def _stability_grids(grids: Grids) -> tuple[np.ndarray, np.ndarray]:
    """(eps, tau) grids of the eq-135 maps: coarse with the quick grids, fine otherwise."""
    eps_grid = np.linspace(-0.25, 2.0, 19 if grids.winds.size < 20 else 46)
    tau_grid = np.linspace(-15.0, 15.0, 31 if grids.winds.size < 20 else 61)
    return eps_grid, tau_grid


def _comparison_rows(
    bridges: dict[str, Bridge],
    base: dict[str, FlutterResult],
    sweeps: dict[str, Sweep],
    ratio_data: dict[tuple[str, str], Curves],
    max_gain: dict[tuple[str, str], float],
    ratio_tau: np.ndarray,
) -> list[Row]:
    """The chapter-VII comparison: the thesis's numbers against ours, in table order."""
    b1, b2 = bridges["sitka"], bridges["flexible"]
    sigma0 = {"sitka": response(b1, U_DEMO).sigma_z_m, "flexible": response(b2, U_DEMO).sigma_z_m}
    return [
        *_uncontrolled_flutter_rows(base),
        *_uncontrolled_sigma_rows(sigma0),
        *_reduction_rows(ratio_data, ratio_tau),
        *_fig15_gain_rows(bridges, sigma0),
        _max_power_row(sweeps),
        *_vertical_tau_rows(b1),
        *_flutter_gain_rows(max_gain),
        _infinite_flutter_row(b2),
    ]


def _uncontrolled_flutter_rows(base: dict[str, FlutterResult]) -> list[Row]:
    """Flutter speed (m/s) and frequency (rad/s) without control, chapter VII 2(i)."""
    return [
        Row(
            "uncontrolled flutter speed",
            "VII 2(i), Bridge 1",
            69.52,
            base["sitka"].flutter_speed_mps,
            "m/s",
        ),
        Row(
            "uncontrolled flutter frequency",
            "VII 2(i), Bridge 1",
            8.589,
            base["sitka"].flutter_frequency_radps,
            "rad/s",
        ),
        Row(
            "uncontrolled flutter speed",
            "VII 2(i), Bridge 2",
            46.02,
            base["flexible"].flutter_speed_mps,
            "m/s",
        ),
        Row(
            "uncontrolled flutter frequency",
            "VII 2(i), Bridge 2",
            5.6863,
            base["flexible"].flutter_frequency_radps,
            "rad/s",
        ),
    ]


def _uncontrolled_sigma_rows(sigma0: dict[str, float]) -> list[Row]:
    """sigma_Z0(l/2) (m) at U_DEMO without control, and its Bridge 2 / Bridge 1 ratio (VII 3)."""
    sz1, sz2 = sigma0["sitka"], sigma0["flexible"]
    return [
        Row(
            "sigma_Z0(l/2) at 45 m/s, no control",
            "VII 3, Bridge 1",
            0.0274,
            sz1,
            "m",
            "independent check of the reconstruction: ~0.026",
        ),
        Row(
            "sigma_Z0(l/2) at 45 m/s, no control",
            "VII 3, Bridge 2",
            0.18,
            sz2,
            "m",
            "independent check of the reconstruction: ~0.20",
        ),
        Row(
            "ratio sigma_Z0 Bridge 2 / Bridge 1",
            "VII 3",
            8.0,
            sz2 / sz1,
            "-",
            "thesis: 'approximately 8 times'",
        ),
    ]


def _reduction_rows(ratio_data: dict[tuple[str, str], Curves], ratio_tau: np.ndarray) -> list[Row]:
    """Largest sigma_Z reduction (%) within the thesis's power bound, and its power (hp)."""
    rows = []
    for name, sensor, eps, thesis_pct, hp_lim, figs in REDUCTION_POINTS:
        d = ratio_data[(name, sensor)][eps]
        ok = np.isfinite(d["ratio"]) & (d["hp"] < hp_lim)
        if ok.any():
            i = int(np.nanargmin(np.where(ok, d["ratio"], np.nan)))
            red, hp, tau = 100 * (1 - d["ratio"][i]), d["hp"][i], ratio_tau[i]
        else:
            red, hp, tau = None, None, None
        rows.append(
            Row(
                f"max reduction of sigma_Z(l/2), {sensor}, eps = {eps:g}, < {hp_lim:g} hp",
                f"VII 3, figs {figs}, {LABEL[name]}",
                thesis_pct,
                red,
                "%",
                f"at tau = {tau:g} (grid 0..10)" if tau is not None else "none",
            )
        )
        rows.append(
            Row(
                f"average power at that point (thesis: < {hp_lim:g} hp)",
                f"VII 3, figs {figs}, {LABEL[name]}",
                hp_lim,
                hp,
                "hp",
                "upper bound",
            )
        )
    return rows


def _fig15_gain_rows(bridges: dict[str, Bridge], sigma0: dict[str, float]) -> list[Row]:
    """sigma_Z reduction (%) at U_DEMO with the acceleration gains of figures 15/17."""
    rows = []
    for name in ("sitka", "flexible"):
        r = response(bridges[name], U_DEMO, "acceleration", 0.1, 10.0)
        rows.append(
            Row(
                "reduction with acceleration eps = 0.1, tau = 10 (figs 15/17 gains)",
                f"VII 3, {LABEL[name]}",
                50.0 if name == "sitka" else 82.0,
                100 * (1 - r.sigma_z_m / sigma0[name]),
                "%",
                "independent check: ~50 % / ~87 %; thesis range 50-60 % / 82-84 %; "
                f"power {watts_to_hp(r.mean_power_w):.2f} hp",
            )
        )
    return rows


def _max_power_row(sweeps: dict[str, Sweep]) -> Row:
    """Largest mean power (hp) of the controlled, stable points of the figure 16/18 sweeps."""
    pmax = watts_to_hp(
        max(
            r.mean_power_w
            for s in sweeps.values()
            for c, lst in s.items()
            if c[0] != "none"
            for r in lst
            if r.stable and math.isfinite(r.mean_power_w)
        )
    )
    return Row(
        "max average power over figs 16/18 sweeps (5-100 m/s)",
        "VII 3",
        1000.0,
        pmax,
        "hp",
        "thesis: 'smaller than 10^3 horsepower'",
    )


def _vertical_tau_rows(b1: Bridge) -> list[Row]:
    """tau where the figure-7 curves go 'vertical' (no flutter), within and past the data."""
    rows = []
    for eps, tau_th in ((0.6, 0.25), (0.5, 0.29)):
        t_inf = _first_tau_without_flutter(b1, "acceleration", eps, 1.0)
        rows.append(
            Row(
                f"tau where u_f leaves the data ('vertical'), acceleration eps = {eps:g}",
                "VII 2(ii), fig 7, Bridge 1",
                tau_th,
                t_inf,
                "-",
                "ours: smallest tau with no flutter at Ur <= 10",
            )
        )
        t_ext = _first_tau_without_flutter(b1, "acceleration", eps, 1.0, u_max_mps=1000.0)
        rows.append(
            Row(
                f"tau with no flutter below 1000 m/s, acceleration eps = {eps:g}",
                "VII 2(ii), fig 7, Bridge 1",
                tau_th,
                t_ext,
                "-",
                "ours: derivatives extrapolated linearly past Ur = 10",
            )
        )
    return rows


def _flutter_gain_rows(max_gain: dict[tuple[str, str], float]) -> list[Row]:
    """Largest controlled / uncontrolled flutter speed within the data, per figure 7-14 pair."""
    return [
        Row(
            f"max flutter-speed gain within the data, {sensor}",
            f"VII 2(ii), {LABEL[name]}",
            2.0,
            g,
            "x",
            "thesis: 'raised more than 100 %' (>= 2x)",
        )
        for (name, sensor), g in max_gain.items()
    ]


def _infinite_flutter_row(b2: Bridge) -> Row:
    """Bridge 2's flutter speed (m/s) with the acceleration gains of figure 17."""
    r2 = flutter(b2, "acceleration", 0.1, 10.0)
    return Row(
        "flutter speed with acceleration eps = 0.1, tau = 10",
        "VII 3, Bridge 2",
        math.inf,
        math.inf if r2.flutter_speed_mps is None or not r2.within_data else r2.flutter_speed_mps,
        "m/s",
        "thesis: 'up to infinity'; ours: " + r2.message,
    )


# ---- plot and write steps (matplotlib, Agg) ----------------------------------------------------
def _pyplot() -> ModuleType:
    """matplotlib.pyplot on the Agg backend (imported here: the analysis itself needs no plots)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _new_axes() -> tuple[Any, Any]:
    """A (figure, axes) pair of the single-panel figures' size."""
    result: tuple[Any, Any] = _pyplot().subplots(figsize=(6.4, 4.8))
    return result


def _save(fig: Any, path: Path, dpi: int = 110) -> None:
    """Lay out, write the PNG and close the figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    _pyplot().close(fig)


def _plot_eps_curves(ax: Any, taus: np.ndarray, curves: Curves, key: str) -> None:
    """One line per eps of curves[eps][key] against tau."""
    for e, c in curves.items():
        ax.plot(taus, c[key], marker=".", label=f"eps = {e:g}")


def _plot_flutter(
    out: Path,
    name: str,
    sensor: str,
    nums: tuple[int, int],
    taus: np.ndarray,
    curves: Curves,
    u0_mps: float,
    wf_radps: float,
) -> None:
    """Figures nums = (u_f, w_f against tau) of one bridge and sensor, with the uncontrolled
    flutter speed u0 (m/s) and the torsion frequency w_f (rad/s) as the eps = 0 lines."""
    for num, key, ylabel, title in (
        (nums[0], "u", "critical wind velocity u_f (m/s)", "Critical Wind Velocities"),
        (nums[1], "w", "flutter frequency w_f* (rad/s)", "Flutter Frequencies"),
    ):
        fig, ax = _new_axes()
        _plot_eps_curves(ax, taus, curves, key)
        ref = u0_mps if key == "u" else wf_radps
        ax.axhline(ref, color="k", lw=0.8, ls="--", label="no control (eps = 0)")
        ax.set_xlabel("tau = R0 w_f^2")
        ax.set_ylabel(ylabel)
        ax.set_title(f"Figure {num}: {title} for {LABEL[name]} ({sensor.title()} Sensor)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        ax.text(
            0.01,
            0.01,
            "points beyond the data (Ur > 10) not plotted",
            transform=ax.transAxes,
            fontsize=7,
        )
        _save(fig, out / f"fig{num:02d}.png")


def _case_label(i: int, c: Case) -> str:
    """Legend of the i-th control case of a wind sweep."""
    return f"{i}. {c[0]} (eps={c[1]:g}, tau={c[2]:g})"


def _plot_sweep_sigma(path: Path, name: str, num: int, winds: np.ndarray, res: Sweep) -> None:
    """Figure 15/17: sigma_Z(l/2) (m) against the mean wind, one line per case."""
    lines = [
        ("no control" if c[0] == "none" else _case_label(i, c), [r.sigma_z_m for r in rr])
        for i, (c, rr) in enumerate(res.items())
    ]
    title = f"Figure {num}: Standard Deviation for {LABEL[name]}"
    _plot_sweep(path, winds, lines, "sigma_Z(l/2) (m)", title)


def _plot_sweep_power(path: Path, name: str, num: int, winds: np.ndarray, res: Sweep) -> None:
    """Figure 16/18: mean power (hp, 4 cables) against the mean wind, one line per control."""
    lines = [
        (_case_label(i, c), [watts_to_hp(r.mean_power_w) for r in rr])
        for i, (c, rr) in enumerate(list(res.items())[1:], start=1)
    ]
    title = f"Figure {num}: Average Power Requirement for {LABEL[name]}"
    _plot_sweep(path, winds, lines, "average power (hp), 4 cables", title)


def _plot_sweep(
    path: Path, winds: np.ndarray, lines: list[tuple[str, list[float]]], ylabel: str, title: str
) -> None:
    """A figure of 15-18: one semilog line per (label, values at the mean winds, m/s)."""
    fig, ax = _new_axes()
    for label, values in lines:
        ax.semilogy(winds, values, marker=".", label=label)
    ax.set_xlabel("mean wind velocity u (m/s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    _save(fig, path)


def _plot_ratio(
    out: Path,
    name: str,
    sensor: str,
    nums: tuple[int, int],
    taus: np.ndarray,
    data: Curves,
) -> None:
    """Figures nums = (sigma_Z ratio, power against tau at U_DEMO) of one bridge and sensor."""
    for num, key, ylabel, title in (
        (nums[0], "ratio", "sigma_Zc(l/2) / sigma_Z0(l/2)", "Standard Deviation"),
        (nums[1], "hp", "average power (hp), 4 cables", "Average Power Requirement"),
    ):
        fig, ax = _new_axes()
        _plot_eps_curves(ax, taus, data, key)
        ax.set_xlabel("tau = R0 w_f^2")
        ax.set_ylabel(ylabel)
        ax.set_title(
            f"Figure {num}: {title} for {LABEL[name]} ({sensor.title()} Sensor)", fontsize=10
        )
        ax.text(0.01, 0.01, f"u = {U_DEMO:g} m/s", transform=ax.transAxes, fontsize=8)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        _save(fig, out / f"fig{num}.png")


def _plot_stability(
    path: Path, name: str, eps_grid: np.ndarray, tau_grid: np.ndarray, maps: dict[str, np.ndarray]
) -> None:
    """Eq 135: stable (green) and unstable (red) gains over (tau, eps), a panel per sensor."""
    fig, axes = _pyplot().subplots(1, len(maps), figsize=(12, 4), sharey=True)
    for ax, (sensor, m) in zip(axes, maps.items(), strict=True):
        ax.contourf(
            tau_grid,
            eps_grid,
            m.astype(float),
            levels=[-0.5, 0.5, 1.5],
            colors=["#f4c7c3", "#c7e9c0"],
        )
        ax.axhline(0, color="k", lw=0.6)
        ax.axvline(0, color="k", lw=0.6)
        ax.set_title(f"{sensor} sensor", fontsize=10)
        ax.set_xlabel("tau = R0 w_f^2")
    axes[0].set_ylabel("eps = R1 / w_f")
    fig.suptitle(
        f"Eq 135: stable (green) and unstable (red) gains, {LABEL[name]}, u = {U_DEMO:g} m/s"
    )
    _save(fig, path, dpi=100)


def _write_comparison(out: Path, rows: list[Row]) -> dict[str, Any]:
    """Write comparison.json and comparison.md into out; return the table (the JSON's dict)."""
    table = {
        "rows": [
            {
                "quantity": r.quantity,
                "where": r.where,
                "thesis": _j(r.thesis),
                "ours": _j(r.ours),
                "unit": r.unit,
                "rel_diff": _j(r.rel_diff),
                "note": r.note,
            }
            for r in rows
        ],
        "reconstruction": "presets 'sitka', 'flexible' (reasons: bridge_plant/README.md)",
    }
    (out / "comparison.json").write_text(json.dumps(table, indent=2) + "\n")
    lines = [
        "| quantity | where | thesis | ours | unit | rel. diff | note |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        rd = "" if r.rel_diff is None else f"{100 * r.rel_diff:+.1f} %"
        lines.append(
            f"| {r.quantity} | {r.where} | {_fmt(r.thesis)} | {_fmt(r.ours)} | "
            f"{r.unit} | {rd} | {r.note} |"
        )
    (out / "comparison.md").write_text("\n".join(lines) + "\n")
    return table


def _j(x: float | None) -> float | str | None:
    if x is None:
        return None
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    if isinstance(x, float) and math.isnan(x):
        return None
    return float(x)


def _fmt(x: float | None) -> str:
    if x is None:
        return "-"
    if math.isinf(x):
        return "inf"
    return f"{x:.4g}"
