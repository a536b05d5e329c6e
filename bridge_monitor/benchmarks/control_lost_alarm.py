"""The control-lost ERROR rule's false alarms and delays, in the hour-long controlled storm.

The monitor raises "the deck would flutter if control were lost" when the open-loop torsional
damping is `control_lost_error_sigmas` (k) std below zero, in the newest window's fit (with a
margin <= 0) or on the trend line of the decay rate against mean wind at the window's mean
wind (`FlutterPrediction.decay_rate_at`). Two ways to see what that gives:

- ``--replay FILE.npz ...``: the histories that ``storm_watch_controlled.py --save`` writes
  (every window fit offered to the trend, and the statuses): the trend rule re-evaluated at
  each status with the monitor's own `FlutterPredictor`, for several k; prints the first
  ERROR against the time the window-mean wind passes U_f.
- Monte Carlo (default): synthetic storms whose window fits have the statistics the linear
  theory gives (`storm_trend_floor.period_fisher`: per 50 s period an independent estimate of
  zeta with the Cramer-Rao variance at that period's mean wind, times --efficiency^2, the
  measured ratio of the identifier's error to the bound; a window's fit is the
  inverse-variance mean of its periods, with its std, so overlapping windows are correlated as
  the real ones are), fed to `FlutterPredictor` every 10 s as the monitor feeds it. Storms:
  storm_watch_wind.csv (20 to 50 m/s over 3600 s, window-mean wind passing U_f at 3423 s), and
  the same ramp held at 90 % and 95 % of U_f (no flutter: any ERROR is false). Prints per k
  the fraction of storms with an ERROR, within 60 s of the crossing, or before it, and, when
  the window-mean wind reaches 90 % of U_f, how often a prediction is shown (the predictor's
  gates: slope 2 std below zero, relative std at most 0.2, ...), its median and how often it
  is within 10 %, against the line's root -a/b whether shown or not.

Run (about 1-2 minutes):

    source ros_ws/activate && cd bridge_monitor/benchmarks
    python control_lost_alarm.py [--storms 400] [--replay /tmp/s1.npz ...]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import blas_threads  # noqa: F401  (pins BLAS threads before numpy is imported)
import numpy as np
from storm_trend_floor import PERIOD_S, RAMP_MPS_PER_S, period_fisher

from bridge_monitor.prediction import FlutterPredictor
from bridge_monitor.sim_experiment import theory_modes
from bridge_plant import flutter
from bridge_plant.bridge import load_bridge

SIGMAS = (0.0, 1.0, 2.0, 3.0)
WINDOW_S = 600.0
STATUS_S = 10.0


def trend_errors(
    t_end: np.ndarray,
    u_win: np.ndarray,
    beta: np.ndarray,
    sig: np.ndarray,
    status_t: np.ndarray,
    status_u: np.ndarray,
) -> np.ndarray:
    """(n_status, 4): the trend's decay rate at each status's mean wind and its std (nan when
    there is no line), the predicted flutter speed shown (nan when none) and the line's root
    -a/b whether shown or not, the fits with t_end <= the status time offered to a fresh
    predictor as the monitor offers them."""
    pr = FlutterPredictor(min_spacing_s=WINDOW_S)
    out = np.full((status_t.size, 4), np.nan)
    j = 0
    for i, (t, u) in enumerate(zip(status_t, status_u, strict=True)):
        while j < t_end.size and t_end[j] <= t + 1e-9:
            pr.add(float(t_end[j]), float(u_win[j]), float(beta[j]), float(sig[j]))
            j += 1
        p = pr.predict()
        r = p.decay_rate_at(float(u))
        if r is not None and p.slope is not None and p.intercept is not None:
            out[i, :2] = r
            out[i, 3] = -p.intercept / p.slope if p.slope != 0.0 else math.nan
        if p.speed_mps is not None:
            out[i, 2] = p.speed_mps
    return out


def first_time(t: np.ndarray, mask: np.ndarray) -> float:
    """First t where mask holds, or nan."""
    return float(t[np.argmax(mask)]) if mask.any() else math.nan


def replay(files: list[Path], u_f: float) -> None:
    """The trend rule on saved runs of storm_watch_controlled.py."""
    for f in files:
        d = np.load(f)
        rows, h = d["rows"], d["history"]
        ok = np.isfinite(rows[:, 1])
        t, u = rows[ok, 0], rows[ok, 1]
        tr = trend_errors(h[:, 0], h[:, 1], h[:, 2], h[:, 3], t, u)
        cross = first_time(t, u >= u_f)
        old = first_time(t, rows[ok, 4] == 2)
        parts = []
        for k in SIGMAS[1:]:
            te = first_time(t, tr[:, 0] + k * tr[:, 1] < 0.0)
            parts.append(f"k={k:g}: {te - cross:+.0f} s" if math.isfinite(te) else f"k={k:g}: none")
        print(
            f"{f.name}: window-mean wind passes {u_f:.2f} m/s at t = {cross:.0f} s; window rule "
            f"ERROR {'none' if math.isnan(old) else f'{old - cross:+.0f} s'}; trend rule "
            + ", ".join(parts)
            + f" (by t = {t[-1]:.0f} s)"
        )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--storms", type=int, default=400, help="synthetic storms per case")
    p.add_argument(
        "--efficiency",
        type=float,
        default=1.12,
        help="identifier's error / Cramer-Rao bound (measured 1.10-1.13 at 30-43 m/s)",
    )
    p.add_argument("--duration", type=float, default=3700.0, help="s")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--replay", type=Path, nargs="*", default=[], help="saved runs (.npz)")
    p.add_argument("--blas-threads", type=int, default=1, help="BLAS threads (0: keep)")
    args = p.parse_args()
    b = load_bridge("flexible")
    u_f = flutter.flutter(b).flutter_speed_mps
    if args.replay:
        replay(args.replay, u_f)
        return
    wn = 2 * math.pi * theory_modes(b, 30.0)[1][0]
    z30, z44 = theory_modes(b, 30.0)[1][1], theory_modes(b, 44.0)[1][1]
    dz = (z44 - z30) / 14.0

    def zeta_true(u: np.ndarray) -> np.ndarray:
        return z30 + dz * (u - 30.0)

    grid = np.arange(18.0, 52.1, 2.0)
    v_grid = np.array([np.linalg.inv(f)[1, 1] for f in period_fisher(grid)])
    n_per = int(args.duration // PERIOD_S)
    t_status = np.arange(STATUS_S, args.duration + 1e-9, STATUS_S)
    rng = np.random.default_rng(args.seed)
    cases = {"storm to 50 m/s": 50.0, "held at 95 % U_f": 0.95 * u_f, "held at 90 % U_f": 0.9 * u_f}
    print(
        f"U_f {u_f:.2f} m/s; {args.storms} synthetic storms per case; window {WINDOW_S:.0f} s, "
        f"periods {PERIOD_S:.0f} s, fits and statuses every {STATUS_S:.0f} s, efficiency "
        f"{args.efficiency:g} x Cramer-Rao"
    )
    for label, u_top in cases.items():

        def wind(t: np.ndarray, u_top: float = u_top) -> np.ndarray:
            return np.minimum(u_top, 20.0 + RAMP_MPS_PER_S * t)

        u_per = np.array([wind(np.linspace(k, k + 1, 51) * PERIOD_S).mean() for k in range(n_per)])
        v_per = np.interp(u_per, grid, v_grid) * args.efficiency**2
        u_stat = np.array(
            [wind(np.linspace(t - WINDOW_S, t, 121).clip(0.0)).mean() for t in t_status]
        )
        cross = first_time(t_status, u_stat >= u_f)
        # the monitor's fits: from t = 300 s, periods 1 .. (whole periods inside the window)
        fit_t = t_status[t_status >= 0.5 * WINDOW_S]
        k_hi = np.floor(fit_t / PERIOD_S + 1e-9).astype(int)
        k_lo = np.maximum(1, k_hi - int(WINDOW_S / PERIOD_S))
        counts = {k: np.zeros(3) for k in SIGMAS}  # any ERROR, within 60 s, before crossing - 60
        win_counts = {k: 0 for k in SIGMAS}
        delays: dict[float, list[float]] = {k: [] for k in SIGMAS}
        i90 = int(np.argmax(u_stat >= 0.9 * u_f))
        at90 = []  # (shown U_f or nan, root of the line or nan) when the wind reaches 90 %
        for _ in range(args.storms):
            z_per = zeta_true(u_per) + np.sqrt(v_per) * rng.standard_normal(n_per)
            w = 1.0 / v_per
            cw = np.concatenate([[0.0], np.cumsum(w)])
            cz = np.concatenate([[0.0], np.cumsum(w * z_per)])
            sw = cw[k_hi] - cw[k_lo]
            z_fit = (cz[k_hi] - cz[k_lo]) / sw
            s_fit = 1.0 / np.sqrt(sw)  # reported std: the estimate's own
            u_fit = np.interp(fit_t, t_status, u_stat)
            tr = trend_errors(fit_t, u_fit, z_fit * wn, s_fit * wn, t_status, u_stat)
            at90.append(tr[i90, 2:])
            z_now = np.interp(t_status, fit_t, z_fit, left=np.nan)
            s_now = np.interp(t_status, fit_t, s_fit, left=np.nan)
            for k in SIGMAS:
                te = first_time(t_status, tr[:, 0] + k * tr[:, 1] < 0.0)
                tw = first_time(t_status, z_now + k * s_now < 0.0)
                win_counts[k] += int(math.isfinite(tw))
                if math.isfinite(te):
                    counts[k][0] += 1
                    if math.isfinite(cross):
                        counts[k][1] += abs(te - cross) <= 60.0
                        counts[k][2] += te < cross - 60.0
                        delays[k].append(te - cross)
                    else:
                        counts[k][2] += 1
        n = args.storms
        print(
            f"{label}: window-mean wind passes U_f at "
            + (f"t = {cross:.0f} s" if math.isfinite(cross) else "never")
        )
        a90 = np.array(at90)
        shown, root = a90[np.isfinite(a90[:, 0]), 0], a90[np.isfinite(a90[:, 1]), 1]
        if shown.size and root.size:
            print(
                f"  at 90 % of U_f (t = {t_status[i90]:.0f} s): a prediction shown in "
                f"{100 * shown.size / n:.1f} % of storms, median {np.median(shown):.2f} m/s, "
                f"within 10 % in {100 * np.mean(np.abs(shown / u_f - 1) <= 0.1):.1f} % of "
                f"those ({100 * np.sum(np.abs(shown / u_f - 1) <= 0.1) / n:.1f} % of storms); the "
                f"line's root -a/b, shown or not: median {np.median(root):.2f} m/s, within 10 % in "
                f"{100 * np.sum(np.abs(root / u_f - 1) <= 0.1) / n:.1f} % of storms"
            )
        for k in SIGMAS:
            c = counts[k] / n
            dl = np.array(delays[k])
            med = f", median delay {np.median(dl):+.0f} s" if dl.size else ""
            print(
                f"  k = {k:g}: trend rule ERROR in {100 * c[0]:.1f} % of storms, within 60 s of "
                f"the crossing {100 * c[1]:.1f} %, earlier (false: the deck would not flutter "
                f"yet) {100 * c[2]:.1f} %{med}; window rule alone {100 * win_counts[k] / n:.1f} %"
            )


if __name__ == "__main__":
    main()
