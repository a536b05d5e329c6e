"""Ensemble accuracy of the closed-loop identification under the tendons' control.

For each mean wind and control law, independent records (seeds --seed0 ..) of Bridge 2 at
100 Hz with the probe dither of each law (LAWS), identified over the last --window seconds with
`bridge_monitor.closed_loop_id`, against the analysis's exact roots: open loop (sensor none)
and closed loop (the law). Prints per mode the RMS frequency error (%), the RMS damping-ratio
error, the RMS reported std (the Gauss-Newton estimate of the Cramer-Rao bound of the
experiment), records over max(0.005, 2 std), and the closed loop's worst frequency (%) and
damping errors. A measurement, not a test. Run:

    source ros_ws/activate
    python bridge_monitor/benchmarks/closed_loop_accuracy.py [--winds 30,38,43] [--records 8]

About 10 s per 650 s record on one core.
"""

from __future__ import annotations

import argparse
import math
import sys

import blas_threads  # noqa: F401  (pins BLAS threads before numpy is imported)
import numpy as np

from bridge_controller.params import dither_parameters
from bridge_graph.contract import CABLES
from bridge_monitor.closed_loop_id import closed_loop_poles, margins
from bridge_monitor.sim_experiment import (
    controlled_record,
    identify_record,
    theory_modes,
)
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import mode_frequencies_hz

#: law name: (sensor, eps, tau, dither RMS in m of the bending and torsion resonance bands and
#: of the bending and torsion gain bands). The dither is shaped per law: under the velocity
#: law the loop does not cancel it, so some 1/30 of the resonance amplitude costs the same
#: sigma_Z (see dither_cost.py). Its bending resonance band is 0.3 mm: at 0.1 mm the fit's
#: bending frequency came out low in every record (a low signal-to-noise bias, BENCHMARKS.md
#: "The slack protection through neutral"); its gain bands are 0.3 / 0.2 mm.
LAWS = {
    "acceleration": ("acceleration", 0.1, 10.0, 0.003, 0.006, 0.008, 0.004),
    "velocity": ("velocity", 0.05, 3.0, 0.0003, 0.0002, 0.0003, 0.0002),
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--winds", default="30,38,43", help="mean winds, m/s (comma separated)")
    p.add_argument("--laws", default="acceleration,velocity", help="laws: acceleration,velocity")
    p.add_argument("--records", type=int, default=8, help="records per wind and law")
    p.add_argument("--seed0", type=int, default=100, help="seed of the first record")
    p.add_argument("--window", type=float, default=600.0, help="identification window, s")
    p.add_argument(
        "--low-hz",
        type=float,
        default=None,
        help="lower both dither bands' low edges to this (Hz): lines below the "
        "resonances inform the deck's static compliance (closed-loop poles)",
    )
    p.add_argument(
        "--no-gain-band", action="store_true", help="the resonance bands alone (as before)"
    )
    p.add_argument(
        "--gain-rms",
        default=None,
        help="bending,torsion gain-band RMS in m, overriding the law's (e.g. 0.0003,0.0002)",
    )
    p.add_argument("--blas-threads", type=int, default=1, help="BLAS threads (0: keep)")
    args = p.parse_args()
    winds = [float(w) for w in args.winds.split(",")]
    b = load_bridge("flexible")
    print(
        f"{'law':12} {'U m/s':>5} {'mode':8} {'f err %':>8} {'zeta':>7} {'rms err':>8} "
        f"{'rms std':>8} {'> tol':>5} {'miss':>4}   closed loop: {'worst f %':>9} "
        f"{'worst dz':>8}"
    )
    for law_name in args.laws.split(","):
        sensor, eps, tau, rms_b, rms_t, gain_b, gain_t = LAWS[law_name]
        hz = mode_frequencies_hz(b)
        if args.gain_rms is not None:
            gain_b, gain_t = (float(x) for x in args.gain_rms.split(","))
        if args.no_gain_band:
            gain_b = gain_t = 0.0
        dither = dither_parameters(
            hz["bending"],
            hz["torsion"],
            rms_b,
            rms_t,
            bending_gain_rms_m=gain_b,
            torsion_gain_rms_m=gain_t,
        )
        if args.low_hz is not None:
            dither.update(dither_bending_lo_hz=args.low_hz, dither_torsion_lo_hz=args.low_hz)
        for u in winds:
            th = dict(zip(("bending", "torsion"), theory_modes(b, u), strict=True))
            th_cl = theory_modes(b, u, sensor, eps, tau)
            errs = {k: ([], [], [], 0) for k in th}
            cl_f, cl_z = [], []
            for r in range(args.records):
                rec = controlled_record(
                    b, u, args.window + 50.0, sensor, eps, tau, args.seed0 + r, dither=dither
                )
                res = identify_record(rec, b, args.window)
                for k in th:
                    fe, ze, zs, miss = errs[k]
                    if k not in res.modes:
                        errs[k] = (fe, ze, zs, miss + 1)
                        continue
                    m = res.modes[k]
                    fe.append(m.frequency_hz / th[k][0] - 1.0)
                    ze.append(m.damping_ratio - th[k][1])
                    zs.append(m.damping_ratio_std)
                if len(res.modes) == 2:
                    g = {
                        k: (2 * math.pi * m.frequency_hz, m.damping_ratio, m.gain)
                        for k, m in res.modes.items()
                    }
                    cl = closed_loop_poles(g, rec.laws, CABLES)
                    got = sorted(margins.modal_from_pole(complex(q)) for q in cl if q.imag > 1e-9)
                    for f0, z0 in th_cl:
                        j = int(np.argmin([abs(f - f0) for f, _ in got]))
                        cl_f.append(got[j][0] / f0 - 1.0)
                        cl_z.append(got[j][1] - z0)
                print(".", end="", file=sys.stderr, flush=True)
            print(file=sys.stderr)
            for k, (fe, ze, zs, miss) in errs.items():
                if not fe:
                    print(f"{law_name:12} {u:5.1f} {k:8} all missed ({miss})")
                    continue
                fe_, ze_, zs_ = np.array(fe), np.array(ze), np.array(zs)
                over = int(np.sum(np.abs(ze_) > np.maximum(0.005, 2 * zs_)))
                worst = (
                    f"{100 * np.max(np.abs(cl_f)):9.1f} {np.max(np.abs(cl_z)):8.3f}"
                    if cl_f
                    else "      n/a      n/a"
                )
                print(
                    f"{law_name:12} {u:5.1f} {k:8} {100 * np.sqrt(np.mean(fe_**2)):8.2f} "
                    f"{th[k][1]:7.4f} {np.sqrt(np.mean(ze_**2)):8.4f} "
                    f"{np.sqrt(np.mean(zs_**2)):8.4f} {over:5d} {miss:4d}   {'':13}{worst}"
                )


if __name__ == "__main__":
    main()
