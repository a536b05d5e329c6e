"""Ensemble accuracy of the monitor's identification on simulated Bridge 2 (20-minute records).

For each mean wind, independent 20-minute records (seeds --seed0 .. --seed0 + --records - 1)
of the time-domain plant at 200 Hz, midspan [W, B theta] decimated to 10 Hz, identified over the
whole record with the monitor's SSI settings, against the exact roots of the analysis
(`bridge_plant.flutter.poles`). Prints per mode: the theory's damping ratio, the RMS and mean
error of the identified damping ratio, the Cramer-Rao std (`damping_ratio_crb_std`, the floor
of any unbiased estimator), the RMS jackknife std (the reported error bar), the RMS relative
frequency error, the records whose damping error exceeds --tolerance (the goal: 0.005) and the
records where the mode was not found. A measurement, not a test (the slow ensemble test in
bridge_monitor/test/test_monitor_bridge_sim.py asserts the bounds). Run:

    source ros_ws/activate
    python bridge_monitor/benchmarks/identification_accuracy.py [--winds 20,35,43]
        [--records 30] [--seed0 1000]

About 0.6 s per record on one core (90 records: 50 s).
"""

from __future__ import annotations

import argparse

import blas_threads  # noqa: F401  (pins BLAS threads before numpy is imported)
import numpy as np
from ensemble_args import add_ensemble_args, parse_ensemble

from bridge_monitor import identification as idf
from bridge_plant import flutter, simulator
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import mode_frequencies_hz
from bridge_plant.modal import ROW_Z

DURATION_S = 1200.0
RATE_HZ = 200.0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_ensemble_args(p, "20,35,43", 30, 1000)
    p.add_argument("--tolerance", type=float, default=0.005, help="damping-ratio tolerance")
    args = p.parse_args()
    winds = parse_ensemble(p, args, min_records=2)
    b = load_bridge("flexible")
    expected = mode_frequencies_hz(b)
    cfg = idf.SSIConfig(expected_hz=expected)
    q = idf.decimation_factor(RATE_HZ, 10.0)
    print(
        f"Bridge 2, {args.records} records of {DURATION_S:.0f} s per wind, seeds from "
        f"{args.seed0}; tolerance {args.tolerance}"
    )
    print(
        f"{'U m/s':>6} {'mode':8} {'zeta':>7} {'RMS dz':>7} {'mean dz':>8} {'CRB':>7} "
        f"{'RMS/CRB':>7} {'jk std':>7} {'RMS df/f':>8} {'>tol':>6} {'missed':>6}"
    )
    for u in winds:
        theory = [
            (w / (2 * np.pi), z)
            for w, z in flutter.modal_frequency_damping(flutter.poles(b, u, "none", 0.0, 0.0))
        ]
        err = {k: [] for k in ("bending", "torsion")}
        ferr = {k: [] for k in err}
        std = {k: [] for k in err}
        missed = dict.fromkeys(err, 0)
        for s in range(args.records):
            _, rec = simulator.run_simulation(
                b, u, DURATION_S, seed=args.seed0 + s, rate_hz=RATE_HZ, record=True
            )
            y = idf.deck_channels(*rec["y"][:, ROW_Z].T)
            res = idf.identify(idf.Decimator(RATE_HZ, q, 2).process(y), RATE_HZ / q, cfg)
            for i, kind in enumerate(err):
                m = res.modes.get(kind)
                if m is None:
                    missed[kind] += 1
                    continue
                err[kind].append(m.damping_ratio - theory[i][1])
                ferr[kind].append(m.frequency_hz / theory[i][0] - 1)
                std[kind].append(m.damping_ratio_std)
        for i, kind in enumerate(err):
            e = np.asarray(err[kind])
            f_hz, z = theory[i]
            crb = idf.damping_ratio_crb_std(f_hz, z, DURATION_S)
            rms = float(np.sqrt(np.mean(e**2))) if e.size else float("nan")
            print(
                f"{u:6.1f} {kind:8} {z:7.4f} {rms:7.4f} {np.mean(e):+8.4f} {crb:7.4f} "
                f"{rms / crb:7.2f} {np.sqrt(np.mean(np.square(std[kind]))):7.4f} "
                f"{np.sqrt(np.mean(np.square(ferr[kind]))):8.4f} "
                f"{int(np.sum(np.abs(e) > args.tolerance)):>3}/{e.size:<2} "
                f"{missed[kind]:>6}",
                flush=True,
            )


if __name__ == "__main__":
    main()
