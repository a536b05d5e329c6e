"""The Cramer-Rao floor of the control-lost flutter-speed prediction in the hour-long storm.

From the linear theory (no simulation; `dither_design.Case`): per 50 s dither period at mean
wind U, the Fisher information of the torsion mode's (ln w_n, zeta, c) that the default dither's
torsion lines carry through the main job's loop (acceleration, eps 0.1, tau 10), against the
open-loop buffeting response and the displacement sensors' noise. Over the storm of
storm_watch_wind.csv (U = 20 + t / 120 m/s) the periods are summed into the information a
600 s window holds (wind varying across it), each window's marginal std of zeta (w_n and c
free per window) is the floor of the identifier's reported std, and a weighted straight line
zeta = a + b U through independent windows gives the floor of the predicted flutter speed's
std, sigma(U_f) = sigma(a + b U_f) / |b|. Three bounds at each time T:

- "chain": non-overlapping windows of --window s ending at T, T - window, ... back to the
  first identification at half a window (what `FlutterPredictor` fits; each point's std the
  window's floor; the oldest window partial);
- "all periods": every period since the dither started, zeta's line (a, b) and each period's
  own (ln w_n, c) free; the best any estimator of a straight-line trend can do from these data
  when the frequency and gain may drift;
- "shared w_n, c": the same with w_n and c constant over the storm (they are, in the theory:
  the torsion frequency stays 0.905 Hz), a lower bound for a global fit.

Also: the torsion dither amplitude that the floor says the goal needs (sigma scales as
1 / amplitude: the information is quadratic in the line amplitudes and the buffeting does not
depend on them), and the lag of a k-sigma ERROR rule on the trend behind the window-mean wind
passing U_f, k sigma(U_f) / (dU/dt). A prediction; storm_watch_controlled.py measures.
Run (about 1 minute):

    source ros_ws/activate
    python bridge_monitor/benchmarks/storm_trend_floor.py [--window 600]
"""

from __future__ import annotations

import argparse
import math

import blas_threads  # noqa: F401  (pins BLAS threads before numpy is imported)
import numpy as np
from dither_design import Case

from bridge_controller.dither import band_lines
from bridge_controller.params import dither_parameters
from bridge_monitor.sim_experiment import theory_modes
from bridge_plant import flutter
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import mode_frequencies_hz

PERIOD_S = 50.0
FIRST_PERIOD = 1  # the monitor fits periods after one whole period of steady dither
RAMP_MPS_PER_S = 30.0 / 3600.0  # storm_watch_wind.csv: 20 to 50 m/s over 3600 s


def wind_at(t_s: float) -> float:
    """storm_watch_wind.csv's mean wind (m/s) at t_s."""
    return min(50.0, 20.0 + RAMP_MPS_PER_S * t_s)


def period_fisher(winds: np.ndarray) -> np.ndarray:
    """(len(winds), 3, 3) Fisher information of torsion's (ln w_n, zeta, c) per dither period."""
    b = load_bridge("flexible")
    hz = mode_frequencies_hz(b)
    d = dither_parameters(hz["bending"], hz["torsion"])
    out = []
    for u in winds:
        case = Case(float(u), "acceleration", period_s=PERIOD_S, periods=1)
        fisher = np.zeros((3, 3))
        for band in ("torsion", "torsion_gain"):
            rms = d[f"dither_{band}_rms_m"]
            f = band_lines(PERIOD_S, (d[f"dither_{band}_lo_hz"], d[f"dither_{band}_hi_hz"]))
            f = f / PERIOD_S
            _, info = case.lines(1, f)
            fisher += 2 * rms**2 / f.size * info.sum(axis=0)
        out.append(fisher)
    return np.array(out)


def line_std_at(u: np.ndarray, var: np.ndarray, u_at: float) -> float:
    """Std of a + b u_at of the weighted line through points at u with variances var."""
    g = np.column_stack([np.ones_like(u), u])
    cov = np.linalg.inv(g.T @ (g / var[:, None]))
    x = np.array([1.0, u_at])
    return float(math.sqrt(x @ cov @ x))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--window", type=float, default=600.0, help="window, s")
    p.add_argument("--blas-threads", type=int, default=1, help="BLAS threads (0: keep)")
    args = p.parse_args()
    b = load_bridge("flexible")
    u_f = flutter.flutter(b).flutter_speed_mps
    z1, z2 = theory_modes(b, 30.0)[1][1], theory_modes(b, 44.0)[1][1]
    dzdu = (z2 - z1) / 14.0
    grid = np.arange(18.0, 52.1, 2.0)
    fis_grid = period_fisher(grid)
    n_per = int(round(3700.0 / PERIOD_S))
    t_mid = (np.arange(n_per) + 0.5) * PERIOD_S
    u_mid = np.array([wind_at(t) for t in t_mid])

    def fisher_at(u: float) -> np.ndarray:
        return np.array(
            [[np.interp(u, grid, fis_grid[:, i, j]) for j in range(3)] for i in range(3)]
        )

    fis = np.array([fisher_at(u) for u in u_mid])
    per_window = int(round(args.window / PERIOD_S))
    print(
        f"theory: U_f {u_f:.2f} m/s, d zeta_t / dU {dzdu:.3e} per m/s; the default dither, "
        f"{PERIOD_S:.0f} s periods, {args.window:.0f} s windows"
    )
    print("per-window floor of the torsional damping's std (constant wind, one window):")
    for u in (25.0, 30.0, 35.0, 38.0, 41.4, 43.0, 46.0):
        f = fisher_at(u)
        sd = math.sqrt(np.linalg.inv(per_window * f)[1, 1])
        print(
            f"  {u:4.1f} m/s: marginal {sd:.4f}, with w_n and c known "
            f"{1 / math.sqrt(per_window * f[1, 1]):.4f} ({sd / abs(dzdu):.1f} m/s of wind)"
        )
    t90 = (0.9 * u_f - 20.0) / RAMP_MPS_PER_S + args.window / 2
    tf = (u_f - 20.0) / RAMP_MPS_PER_S + args.window / 2
    print(f"window-mean wind at 90 % of U_f: t = {t90:.0f} s; at U_f: t = {tf:.0f} s")
    for label, t_end in (("90 %", t90), ("U_f", tf), ("end", 3700.0)):
        k_end = int(t_end // PERIOD_S)  # periods [0, k_end) are complete
        # the monitor's chain: non-overlapping windows back from the newest, down to the
        # first identification (at half a window), the first period left out (the monitor
        # waits one period of steady dither)
        u_pts, v_pts = [], []
        k = k_end
        while k >= per_window // 2 and k - FIRST_PERIOD >= 3:
            sl = slice(max(FIRST_PERIOD, k - per_window), k)
            cov = np.linalg.inv(fis[sl].sum(axis=0))
            u_pts.append(u_mid[sl].mean())
            v_pts.append(cov[1, 1])
            k -= per_window
        chain = line_std_at(np.array(u_pts), np.array(v_pts), u_f) / abs(dzdu)
        # all periods, (ln w_n, c) free per period: zeta's marginal per period
        v_each = np.array([np.linalg.inv(f)[1, 1] for f in fis[FIRST_PERIOD:k_end]])
        allp = line_std_at(u_mid[FIRST_PERIOD:k_end], v_each, u_f) / abs(dzdu)
        # all periods, w_n and c shared: parameters (ln w_n, c, a, b)
        big = np.zeros((4, 4))
        for f, u in zip(fis[FIRST_PERIOD:k_end], u_mid[FIRST_PERIOD:k_end], strict=True):
            j = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, u], [0, 1.0, 0, 0]])  # d(lnw, z, c)/d(.)
            big += j.T @ f @ j
        cov = np.linalg.inv(big)
        x = np.array([0, 0, 1.0, u_f])
        shared = math.sqrt(x @ cov @ x) / abs(dzdu)
        print(
            f"T = {t_end:.0f} s ({label}): floor of std(U_f): chain of {len(u_pts)} windows "
            f"{chain:.2f} m/s ({100 * chain / u_f:.1f} %), all periods {allp:.2f} m/s, "
            f"shared w_n and c {shared:.2f} m/s"
        )
        if label == "90 %":
            need = chain / (0.1 * u_f / 2.0)
            print(
                f"  a prediction within 10 % at 2 std needs std(U_f) <= {0.05 * u_f:.2f} m/s: "
                f"the torsion dither x{need:.1f} (resonance band {6 * need:.0f} mm, gain band "
                f"{4 * need:.0f} mm RMS) on the chain, x{allp / (0.05 * u_f):.1f} on all periods"
            )
        if label == "U_f":
            for kk in (1.0, 2.0):
                lag_c, lag_a = kk * chain / RAMP_MPS_PER_S, kk * allp / RAMP_MPS_PER_S
                print(
                    f"  a {kk:g}-sigma ERROR on the trend lags the crossing by about "
                    f"{lag_c:.0f} s (chain), {lag_a:.0f} s (all periods); within 60 s needs "
                    f"std(U_f) <= {60 * RAMP_MPS_PER_S / kk:.2f} m/s"
                )


if __name__ == "__main__":
    main()
