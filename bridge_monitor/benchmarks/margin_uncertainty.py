"""How well the monitor's reported margin stds cover the real errors, under the main job's law.

For each mean wind, independent records (seeds --seed0 ..) of Bridge 2 at 100 Hz under
acceleration feedback eps 0.1, tau 10 with the default dither, identified over the last
--window seconds as the monitor does (`closed_loop_id`, then `control_margins.control_view`).
The control-lost and control-on ZW and normalized Hurwitz margins, with their propagated stds,
are compared with the exact ones: the analysis's open loop (`sim_experiment.exact_open_loop`)
and the same closed with the law. Prints per wind, side and margin the exact value, the mean
estimate, the RMS error, the RMS reported std, their ratio, and the fraction of records whose
error is within 1 and 2 reported stds (0.68 and 0.95 for a Gaussian with an honest std). A
measurement, not a test. Run:

    source ros_ws/activate
    python bridge_monitor/benchmarks/margin_uncertainty.py [--winds 30,38,43] [--records 10]

About 10 s per 650 s record on one core.
"""

from __future__ import annotations

import argparse
import math
import sys

import blas_threads  # noqa: F401  (pins BLAS threads before numpy is imported)
import numpy as np
from ensemble_args import add_ensemble_args, parse_ensemble

from bridge_graph.contract import CABLES
from bridge_monitor.closed_loop_id import TendonLaw, closed_loop_poles, margins_of_poles
from bridge_monitor.control_margins import (
    closed_loop_identified,
    control_view,
    open_loop_margins,
)
from bridge_monitor.prediction import FlutterPredictor
from bridge_monitor.sim_experiment import (
    controlled_record,
    exact_open_loop,
    identify_record,
    theory_laws,
)
from bridge_plant.bridge import load_bridge

SENSOR, EPS, TAU = "acceleration", 0.1, 10.0


def exact_margins(br, u: float, laws: dict[str, TendonLaw]) -> dict[str, float]:
    """The exact control-lost and control-on margins at u (m/s)."""
    modes = exact_open_loop(br, u)
    lost = open_loop_margins(
        np.array([modes[k][0] for k in ("bending", "torsion")]) / (2 * math.pi),
        np.array([modes[k][1] for k in ("bending", "torsion")]),
    )
    on = margins_of_poles(closed_loop_poles(modes, laws, CABLES))
    return {
        "lost_zw": lost.zw_margin,
        "lost_hurwitz": lost.hurwitz_margin,
        "on_zw": on.zw_margin,
        "on_hurwitz": on.hurwitz_margin,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_ensemble_args(p, "30,38,43", 10, 100)
    p.add_argument("--window", type=float, default=600.0, help="identification window, s")
    args = p.parse_args()
    winds = parse_ensemble(p, args)
    br = load_bridge("flexible")
    laws = theory_laws(br, SENSOR, EPS, TAU)
    keys = ("lost_hurwitz", "lost_zw", "on_hurwitz", "on_zw")
    print(
        f"{'U m/s':>5} {'margin':13} {'exact':>10} {'mean est':>10} {'rms err':>10} "
        f"{'rms std':>10} {'err/std':>7} {'<1 std':>6} {'<2 std':>6} {'n':>3}"
    )
    for u in winds:
        ref = exact_margins(br, u, laws)
        est: dict[str, list[tuple[float, float]]] = {k: [] for k in keys}
        for r in range(args.records):
            rec = controlled_record(br, u, args.window + 50.0, SENSOR, EPS, TAU, args.seed0 + r)
            res = identify_record(rec, br, args.window)
            pred = FlutterPredictor(min_spacing_s=args.window)
            view, gains = closed_loop_identified(res, pred, rec.t_s[-1], u)
            v = control_view(view, gains, rec.laws, CABLES, pred.predict(), u, 1.5, True)
            for k in keys:
                val, std = getattr(v, k), getattr(v, f"{k}_std")
                if math.isfinite(val) and math.isfinite(std):
                    est[k].append((val, std))
            print(".", end="", file=sys.stderr, flush=True)
        print(file=sys.stderr)
        for k in keys:
            if not est[k]:
                print(f"{u:5.1f} {k:13} {ref[k]:10.4g} none")
                continue
            a = np.array(est[k])
            err = a[:, 0] - ref[k]
            rms_e, rms_s = math.sqrt(np.mean(err**2)), math.sqrt(np.mean(a[:, 1] ** 2))
            print(
                f"{u:5.1f} {k:13} {ref[k]:10.4g} {np.mean(a[:, 0]):10.4g} {rms_e:10.3g} "
                f"{rms_s:10.3g} {rms_e / rms_s:7.2f} {np.mean(np.abs(err) <= a[:, 1]):6.2f} "
                f"{np.mean(np.abs(err) <= 2 * a[:, 1]):6.2f} {len(a):3d}"
            )
        sys.stdout.flush()


if __name__ == "__main__":
    main()
