"""What the probe dither costs: sigma_Z and mean control power with and without it.

In process (bridge_plant.simulator, the controller package's tendons, typical sensor noise),
Bridge 2 under the main job's law (acceleration feedback, eps 0.1, tau 10) at 100 Hz: the main
job's storm (storm_wind.csv, 300 s, statistics after --warmup s) and constant winds, each seed
with and without the default dither (`bridge-sim --dither`: resonance and gain bands). Prints
sigma_Z (m), the mean power (hp) and the ratios. A measurement, not a test. Run (about 2 minutes):

    source ros_ws/activate
    python bridge_monitor/benchmarks/dither_cost.py [--seeds 1,2,3] [--winds 38,43]
        [--torsion-scale 3]

`--torsion-scale K` multiplies the torsion dither's resonance-band amplitude (6 mm RMS) by K.
`--law velocity` runs closed_loop_accuracy.py's velocity law (eps 0.05, tau 3) with its dither
instead. The last column counts the samples of stay slack (the plant's) with the dither on.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import blas_threads  # noqa: F401  (pins BLAS threads before numpy is imported)
import numpy as np
from closed_loop_accuracy import LAWS

from bridge_controller.params import dither_parameters
from bridge_monitor.sim_experiment import controlled_record
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import mode_frequencies_hz
from bridge_plant.sensors import SensorNoiseConfig
from bridge_plant.simulator import run_simulation
from bridge_plant.wind import WindSchedule

#: The shipped scenarios' wind schedules (bridge_bringup's package data).
SCENARIOS = (
    Path(__file__).resolve().parents[2] / "ros_ws/src/bridge_bringup/bridge_bringup/scenarios"
)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", default="1,2,3", help="seeds (comma separated)")
    p.add_argument("--winds", default="38,43", help="constant winds, m/s (comma separated)")
    p.add_argument("--warmup", type=float, default=60.0, help="statistics after this, s")
    p.add_argument(
        "--low-hz", type=float, default=None, help="lower both dither bands' low edges to this (Hz)"
    )
    p.add_argument(
        "--no-gain-band", action="store_true", help="the resonance bands alone (as before)"
    )
    p.add_argument(
        "--torsion-scale",
        type=float,
        default=1.0,
        help="times the torsion dither's resonance-band amplitude (1)",
    )
    p.add_argument(
        "--law",
        choices=sorted(LAWS),
        default="acceleration",
        help="the tendons' law and its dither (closed_loop_accuracy.LAWS; acceleration: the "
        "main job's)",
    )
    p.add_argument("--blas-threads", type=int, default=1, help="BLAS threads (0: keep)")
    args = p.parse_args()
    sensor, eps, tau, rms_b, rms_t, gain_b, gain_t = LAWS[args.law]
    reshaped = (
        args.low_hz is not None
        or args.no_gain_band
        or args.torsion_scale != 1.0
        or args.law != "acceleration"
    )
    b = load_bridge("flexible")
    hz = mode_frequencies_hz(b)
    storm = WindSchedule.from_file(SCENARIOS / "storm_wind.csv")
    cases = [("main job storm, 300 s", storm, 300.0)]
    cases += [(f"{w} m/s, 600 s", float(w), 600.0) for w in args.winds.split(",")]
    print(
        f"{'case':24} {'seed':>4} {'sigma_Z off':>11} {'on':>8} {'ratio':>6} "
        f"{'P off hp':>8} {'on':>6} {'diff hp':>7} {'slack on':>8}"
    )
    for label, wind, duration in cases:
        ratios, dps = [], []
        for seed in (int(s) for s in args.seeds.split(",")):
            out = []
            for dither in (False, True):
                if not reshaped:
                    res, _ = run_simulation(
                        b,
                        wind,
                        duration,
                        sensor="acceleration",
                        eps=0.1,
                        tau=10.0,
                        seed=seed,
                        rate_hz=100.0,
                        warmup_s=args.warmup,
                        dither=dither,
                        sensor_noise=SensorNoiseConfig.typical(),
                    )
                else:  # the law's dither, reshaped: no gain band, bands down to --low-hz,
                    # or a stronger torsion dither
                    on = 1.0 if dither else 0.0
                    gain = 0.0 if args.no_gain_band else on
                    d = dither_parameters(
                        hz["bending"],
                        hz["torsion"],
                        rms_b * on,
                        rms_t * on * args.torsion_scale,
                        bending_gain_rms_m=gain_b * gain,
                        torsion_gain_rms_m=gain_t * gain,
                    )
                    if args.low_hz is not None:
                        d.update(dither_bending_lo_hz=args.low_hz, dither_torsion_lo_hz=args.low_hz)
                    res = controlled_record(
                        b,
                        wind,
                        duration,
                        sensor,
                        eps,
                        tau,
                        seed,
                        dither=d,
                        warmup_s=args.warmup,
                    ).result
                out.append(res)
            r = out[1].sigma_z_m / out[0].sigma_z_m
            dp = out[1].mean_power_hp - out[0].mean_power_hp
            ratios.append(r)
            dps.append(dp)
            print(
                f"{label:24} {seed:4d} {out[0].sigma_z_m:11.4f} {out[1].sigma_z_m:8.4f} "
                f"{r:6.3f} {out[0].mean_power_hp:8.2f} {out[1].mean_power_hp:6.2f} {dp:+7.2f} "
                f"{sum(out[1].slack_count.values()):8d}"
            )
        print(
            f"{label:24} mean sigma_Z ratio {np.mean(ratios):.3f}, "
            f"mean power change {np.mean(dps):+.2f} hp"
        )


if __name__ == "__main__":
    main()
