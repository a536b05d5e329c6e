"""Does a rising wind bias the open-loop torsional damping of one window? Paired records.

For each seed, two records of Bridge 2 under the main job's law (acceleration, eps 0.1,
tau 10) with the default dither at 100 Hz, --window + 50 s long, identified over the last
--window s (`sim_experiment.identify_record`): one at a constant mean wind U, one whose mean
wind rises at the hour-long storm's rate (30 m/s per hour, storm_watch_wind.csv) through the
same window-mean wind U. Each estimate is compared with the theory's open-loop damping at
the record's window-mean wind (`theory_modes`, linear in U here, so the window mean is the
right comparison for a linear ramp); prints per record the error and its z = error / reported
std, and the means with their standard errors, constant against ramp and paired. A
measurement, not a test. Run (about 20 s per record on one core):

    source ros_ws/activate && cd bridge_monitor/benchmarks
    python ramp_bias.py [--wind 38] [--seeds 8]
"""

from __future__ import annotations

import argparse
import math

import blas_threads  # noqa: F401  (pins BLAS threads before numpy is imported)
import numpy as np

from bridge_monitor.sim_experiment import controlled_record, identify_record, theory_modes
from bridge_plant.bridge import load_bridge
from bridge_plant.wind import WindSchedule

RAMP_MPS_PER_S = 30.0 / 3600.0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--wind", type=float, default=38.0, help="window-mean wind, m/s")
    p.add_argument("--seeds", type=int, default=8, help="paired records")
    p.add_argument("--seed0", type=int, default=200)
    p.add_argument("--window", type=float, default=600.0, help="s")
    p.add_argument("--blas-threads", type=int, default=1, help="BLAS threads (0: keep)")
    args = p.parse_args()
    b = load_bridge("flexible")
    dur = args.window + 50.0
    t_mid = dur - args.window / 2
    ramp = WindSchedule(
        (0.0, dur), (args.wind - RAMP_MPS_PER_S * t_mid, args.wind + RAMP_MPS_PER_S * (dur - t_mid))
    )
    out: dict[str, list[tuple[float, float]]] = {"constant": [], "ramp": []}
    for s in range(args.seed0, args.seed0 + args.seeds):
        line = [f"seed {s}:"]
        for label, wind in (("constant", args.wind), ("ramp", ramp)):
            rec = controlled_record(b, wind, dur, "acceleration", 0.1, 10.0, s)
            res = identify_record(rec, b, args.window)
            m = res.modes.get("torsion")
            if m is None:
                line.append(f"{label} missed")
                continue
            u = float(np.mean(rec.wind_mps[rec.t_s > dur - args.window]))
            err = m.damping_ratio - theory_modes(b, u)[1][1]
            out[label].append((err, err / m.damping_ratio_std))
            line.append(
                f"{label} U {u:.2f} zeta {m.damping_ratio:+.4f} +- {m.damping_ratio_std:.4f} "
                f"err {err:+.4f} z {err / m.damping_ratio_std:+.2f}"
            )
        print("  ".join(line), flush=True)
    for label, v in out.items():
        a = np.array(v).reshape(-1, 2)
        n = a.shape[0]
        if n:
            se = a.std(axis=0, ddof=1) / math.sqrt(n) if n > 1 else np.zeros(2)
            print(
                f"{label}: n {n}, mean error {a[:, 0].mean():+.4f} +- {se[0]:.4f}, "
                f"RMS {np.sqrt(np.mean(a[:, 0] ** 2)):.4f}, "
                f"mean z {a[:, 1].mean():+.2f} +- {se[1]:.2f}"
            )
    if len(out["constant"]) == len(out["ramp"]) and out["ramp"]:
        d = np.array(out["ramp"])[:, 0] - np.array(out["constant"])[:, 0]
        print(
            f"ramp - constant, paired: {d.mean():+.4f} +- {d.std(ddof=1) / math.sqrt(d.size):.4f}"
        )


if __name__ == "__main__":
    main()
