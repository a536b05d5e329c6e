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

Plain module: no ROS import (matplotlib with the Agg backend).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bridge_graph.contract import watts_to_hp
from bridge_plant.bridge import Bridge, load_bridge
from bridge_plant.flutter import flutter, stability_map
from bridge_plant.response import response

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


def _flutter_curves(b: Bridge, sensor: str, grids: Grids) -> dict[float, dict[str, np.ndarray]]:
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
) -> dict:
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

    flutter_eps: dict
    flutter_tau: dict
    ratio_eps: dict
    ratio_tau: np.ndarray
    winds: np.ndarray


def _make(out: Path, progress: Callable[[str], None] | None, grids: Grids) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    say = progress or (lambda _m: None)
    bridges = {n: load_bridge(n) for n in ("sitka", "flexible")}
    steps = 8 + 4 + 8 + 2 + 1
    k = 0

    def step(msg: str) -> None:
        nonlocal k
        k += 1
        say(f"[{k:2d}/{steps}] {msg}")

    rows: list[Row] = []
    base = {n: flutter(b) for n, b in bridges.items()}
    # ---- figures 7-14: flutter speed and frequency against tau -------------------------------
    fig_no = {
        ("sitka", "acceleration"): (7, 9),
        ("sitka", "velocity"): (8, 10),
        ("flexible", "acceleration"): (11, 13),
        ("flexible", "velocity"): (12, 14),
    }
    max_gain = {}
    for (name, sensor), (fu, fw) in fig_no.items():
        b = bridges[name]
        step(f"figures {fu} and {fw}: {LABEL[name]}, {sensor} sensor, flutter iteration")
        curves = _flutter_curves(b, sensor, grids)
        taus = grids.flutter_tau[sensor]
        for num, key, ylabel, title in (
            (fu, "u", "critical wind velocity u_f (m/s)", "Critical Wind Velocities"),
            (fw, "w", "flutter frequency w_f* (rad/s)", "Flutter Frequencies"),
        ):
            fig, ax = plt.subplots(figsize=(6.4, 4.8))
            for e, c in curves.items():
                ax.plot(taus, c[key], marker=".", label=f"eps = {e:g}")
            ref = base[name].flutter_speed_mps if key == "u" else b.omega_f_radps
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
            fig.tight_layout()
            fig.savefig(out / f"fig{num:02d}.png", dpi=110)
            plt.close(fig)
        allu = np.concatenate([c["u"] for c in curves.values()])
        max_gain[(name, sensor)] = float(np.nanmax(allu)) / base[name].flutter_speed_mps
        step(f"figure {fw} done; flutter frequency trends recorded")

    # ---- figures 15-18: sigma_Z(l/2) and mean power against wind ----------------------------
    sweeps: dict[str, dict] = {}
    for name, (fs, fp) in {"sitka": (15, 16), "flexible": (17, 18)}.items():
        b = bridges[name]
        step(f"figures {fs} and {fp}: {LABEL[name]}, sigma_Z and power against wind")
        cases = [("none", 0.0, 0.0), *FIG15_GAINS[name]]
        res = {c: [response(b, float(u), *c) for u in grids.winds] for c in cases}
        sweeps[name] = res
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
        for i, c in enumerate(cases):
            sz = [r.sigma_z_m for r in res[c]]
            lab = "no control" if c[0] == "none" else f"{i}. {c[0]} (eps={c[1]:g}, tau={c[2]:g})"
            ax.semilogy(grids.winds, sz, marker=".", label=lab)
        ax.set_xlabel("mean wind velocity u (m/s)")
        ax.set_ylabel("sigma_Z(l/2) (m)")
        ax.set_title(f"Figure {fs}: Standard Deviation for {LABEL[name]}")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
        fig.tight_layout()
        fig.savefig(out / f"fig{fs}.png", dpi=110)
        plt.close(fig)
        step(f"figure {fs} written")
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
        for i, c in enumerate(cases[1:], start=1):
            ax.semilogy(
                grids.winds,
                [watts_to_hp(r.mean_power_w) for r in res[c]],
                marker=".",
                label=f"{i}. {c[0]} (eps={c[1]:g}, tau={c[2]:g})",
            )
        ax.set_xlabel("mean wind velocity u (m/s)")
        ax.set_ylabel("average power (hp), 4 cables")
        ax.set_title(f"Figure {fp}: Average Power Requirement for {LABEL[name]}")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
        fig.tight_layout()
        fig.savefig(out / f"fig{fp}.png", dpi=110)
        plt.close(fig)

    # ---- figures 19-26: ratio and power at 45 m/s against tau ------------------------------
    ratio_data: dict[tuple[str, str], dict] = {}
    nums = {
        ("sitka", "acceleration"): (19, 21),
        ("sitka", "velocity"): (20, 22),
        ("flexible", "acceleration"): (23, 25),
        ("flexible", "velocity"): (24, 26),
    }
    for (name, sensor), (fr, fp) in nums.items():
        b = bridges[name]
        step(f"figures {fr} and {fp}: {LABEL[name]}, {sensor}, ratio and power at {U_DEMO:g} m/s")
        s0 = response(b, U_DEMO).sigma_z_m
        data = {}
        for e in grids.ratio_eps[name][sensor]:
            rr = [response(b, U_DEMO, sensor, e, float(t)) for t in grids.ratio_tau]
            data[e] = {
                "ratio": np.array([r.sigma_z_m / s0 for r in rr]),
                "hp": np.array([watts_to_hp(r.mean_power_w) for r in rr]),
            }
        ratio_data[(name, sensor)] = data
        for num, key, ylabel, title in (
            (fr, "ratio", "sigma_Zc(l/2) / sigma_Z0(l/2)", "Standard Deviation"),
            (fp, "hp", "average power (hp), 4 cables", "Average Power Requirement"),
        ):
            fig, ax = plt.subplots(figsize=(6.4, 4.8))
            for e, d in data.items():
                ax.plot(grids.ratio_tau, d[key], marker=".", label=f"eps = {e:g}")
            ax.set_xlabel("tau = R0 w_f^2")
            ax.set_ylabel(ylabel)
            ax.set_title(
                f"Figure {num}: {title} for {LABEL[name]} ({sensor.title()} Sensor)", fontsize=10
            )
            ax.text(0.01, 0.01, f"u = {U_DEMO:g} m/s", transform=ax.transAxes, fontsize=8)
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3)
            fig.tight_layout()
            fig.savefig(out / f"fig{num}.png", dpi=110)
            plt.close(fig)
        step(f"figures {fr} and {fp} written")

    # ---- eq 135: stable regions over (eps, tau), an extra figure per bridge ---------------
    eps_grid = np.linspace(-0.25, 2.0, 19 if grids.winds.size < 20 else 46)
    tau_grid = np.linspace(-15.0, 15.0, 31 if grids.winds.size < 20 else 61)
    for name, b in bridges.items():
        step(f"eq 135: stable regions of {LABEL[name]} at {U_DEMO:g} m/s")
        fig, axes = plt.subplots(1, 3, figsize=(12, 4), sharey=True)
        for ax, sensor in zip(axes, ("displacement", "velocity", "acceleration"), strict=True):
            m = stability_map(b, sensor, eps_grid, tau_grid, U_DEMO)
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
        fig.tight_layout()
        fig.savefig(out / f"eq135_{name}.png", dpi=100)
        plt.close(fig)

    # ---- comparison table ---------------------------------------------------------------------
    step("comparison table")
    b1, b2 = bridges["sitka"], bridges["flexible"]
    rows += [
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
    sz1 = response(b1, U_DEMO).sigma_z_m
    sz2 = response(b2, U_DEMO).sigma_z_m
    rows += [
        Row(
            "sigma_Z0(l/2) at 45 m/s, no control",
            "VII 3, Bridge 1",
            0.0274,
            sz1,
            "m",
            "DESIGN independent check: ~0.026",
        ),
        Row(
            "sigma_Z0(l/2) at 45 m/s, no control",
            "VII 3, Bridge 2",
            0.18,
            sz2,
            "m",
            "DESIGN independent check: ~0.20",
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
    for name, sensor, eps, thesis_pct, hp_lim, figs in (
        ("sitka", "acceleration", 0.1, 50.0, 10.0, "19/21"),
        ("sitka", "velocity", 0.75, 40.0, 10.0, "20/22"),
        ("flexible", "acceleration", 0.25, 82.0, 20.0, "23/25"),
        ("flexible", "velocity", 0.4, 84.0, 20.0, "24/26"),
    ):
        d = ratio_data[(name, sensor)][eps]
        ok = np.isfinite(d["ratio"]) & (d["hp"] < hp_lim)
        if ok.any():
            i = int(np.nanargmin(np.where(ok, d["ratio"], np.nan)))
            red, hp, tau = 100 * (1 - d["ratio"][i]), d["hp"][i], grids.ratio_tau[i]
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
    for name in ("sitka", "flexible"):
        r = response(bridges[name], U_DEMO, "acceleration", 0.1, 10.0)
        s0 = sz1 if name == "sitka" else sz2
        rows.append(
            Row(
                "reduction with acceleration eps = 0.1, tau = 10 (figs 15/17 gains)",
                f"VII 3, {LABEL[name]}",
                50.0 if name == "sitka" else 82.0,
                100 * (1 - r.sigma_z_m / s0),
                "%",
                "DESIGN check: ~50 % / ~87 %; thesis range 50-60 % / 82-84 %; "
                f"power {watts_to_hp(r.mean_power_w):.2f} hp",
            )
        )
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
    rows.append(
        Row(
            "max average power over figs 16/18 sweeps (5-100 m/s)",
            "VII 3",
            1000.0,
            pmax,
            "hp",
            "thesis: 'smaller than 10^3 horsepower'",
        )
    )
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
    for (name, sensor), g in max_gain.items():
        rows.append(
            Row(
                f"max flutter-speed gain within the data, {sensor}",
                f"VII 2(ii), {LABEL[name]}",
                2.0,
                g,
                "x",
                "thesis: 'raised more than 100 %' (>= 2x)",
            )
        )
    r2 = flutter(b2, "acceleration", 0.1, 10.0)
    rows.append(
        Row(
            "flutter speed with acceleration eps = 0.1, tau = 10",
            "VII 3, Bridge 2",
            math.inf,
            math.inf
            if r2.flutter_speed_mps is None or not r2.within_data
            else r2.flutter_speed_mps,
            "m/s",
            "thesis: 'up to infinity'; ours: " + r2.message,
        )
    )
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
        "reconstruction": "DESIGN section 5 (presets 'sitka', 'flexible')",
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
