"""How the control-on cross-check does over an ensemble: agreement, and whether a WARN means
the model is off.

For each mean wind, independent records (seeds --seed0 ..) of Bridge 2 at 100 Hz under velocity
feedback eps 0.05, tau 3 (the law whose closed loop keeps its resonances) with its dither
(closed_loop_accuracy.LAWS: 0.3 / 0.2 mm resonance bands, 0.3 / 0.2 mm gain bands), fed to a
MonitorCore as the node feeds it (600 s window, an update every 10 s). At the record's end:
the cross-check's verdict (agrees, differs, nothing to compare, n/a) and the control-on
model's worst closed-loop error against the theory's roots (frequency %, damping ratio), so
that a "differs" can be told right (the model is off by more than 5 % / 0.05) or wrong. A
measurement, not a test. Run:

    source ros_ws/activate
    python bridge_monitor/benchmarks/closed_loop_check_rate.py [--winds 30,38,43] [--records 10]

About 20 s per 650 s record on one core.
"""

from __future__ import annotations

import argparse
import sys

import blas_threads  # noqa: F401  (pins BLAS threads before numpy is imported)
from closed_loop_accuracy import LAWS
from ensemble_args import add_ensemble_args, parse_ensemble

from bridge_controller.params import dither_parameters
from bridge_monitor.monitor_core import MonitorConfig, MonitorCore
from bridge_monitor.sim_experiment import controlled_record, feed_monitor, theory_modes
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import mode_frequencies_hz

SENSOR, EPS, TAU, RMS_B, RMS_T, GAIN_B, GAIN_T = LAWS["velocity"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_ensemble_args(p, "30,38,43", 10, 100)
    args = p.parse_args()
    winds = parse_ensemble(p, args)
    br = load_bridge("flexible")
    hz = mode_frequencies_hz(br)
    dither = dither_parameters(
        hz["bending"],
        hz["torsion"],
        RMS_B,
        RMS_T,
        bending_gain_rms_m=GAIN_B,
        torsion_gain_rms_m=GAIN_T,
    )
    print(f"{'U m/s':>5} {'seed':>4} {'verdict':10} {'model worst f %':>15} {'dz':>6}  message")
    for u in winds:
        theory = theory_modes(br, u, SENSOR, EPS, TAU)
        for r in range(args.records):
            seed = args.seed0 + r
            rec = controlled_record(br, u, 650.0, SENSOR, EPS, TAU, seed=seed, dither=dither)
            core = MonitorCore(
                MonitorConfig(
                    expected_hz=hz, deck_rate_hz=100.0, window_s=600.0, identify_period_s=10.0
                )
            )
            feed_monitor(core, rec)
            chk = core.closed_check
            verdict = {True: "agrees", False: "differs", None: "none"}[chk.agree]
            model = core.control.closed_modes
            if model:
                errs = [
                    min(((abs(f / f0 - 1.0), abs(z - z0)) for f, z in model), key=lambda e: e[0])
                    for f0, z0 in theory
                ]
                worst_f = 100 * max(e[0] for e in errs)
                worst_z = max(e[1] for e in errs)
                model_text = f"{worst_f:15.1f} {worst_z:6.3f}"
            else:
                model_text = f"{'n/a':>15} {'n/a':>6}"
            print(f"{u:5.1f} {seed:4d} {verdict:10} {model_text}  {chk.message}", flush=True)
            print(".", end="", file=sys.stderr, flush=True)
        print(file=sys.stderr)


if __name__ == "__main__":
    main()
