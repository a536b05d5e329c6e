"""Closed loop, in process: this package's TendonController against the analysis (not a test).

    source ros_ws/activate && python bridge_controller/benchmarks/closed_loop_compare.py \
        [--bridge sitka] [--wind 45] [--sensor acceleration] [--eps 0.1] [--tau 10] \
        [--duration 600] [--seeds 1 2]

Prints sigma_Z(l/2) and mean control power of (a) the frequency-domain analysis
(bridge_plant.response), (b) the simulator's stand-in servo (IdealServoTendon) and (c) four
TendonControllers from bridge_controller.params.tendon_configs (limits wide open, so the loop is
linear), each over the same seeds, with the spread between seeds as a rough statistical error.
Also the wall time per simulated second of (b) and (c), measured in this run.
"""

from __future__ import annotations

import argparse
import statistics
import time

from bridge_controller.params import simulator_tendons
from bridge_plant.bridge import load_bridge
from bridge_plant.response import response
from bridge_plant.simulator import make_tendons, run_simulation


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bridge", default="sitka")
    ap.add_argument("--wind", type=float, default=45.0)
    ap.add_argument("--sensor", default="acceleration")
    ap.add_argument("--eps", type=float, default=0.1)
    ap.add_argument("--tau", type=float, default=10.0)
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--warmup", type=float, default=30.0)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    bridge = load_bridge(args.bridge)
    th = response(bridge, args.wind, args.sensor, args.eps, args.tau)
    print(f"analysis: sigma_Z = {th.sigma_z_m:.5f} m, mean power = {th.mean_power_w:.1f} W")
    over = {
        "sensor": args.sensor,
        "eps": args.eps,
        "tau": args.tau,
        "omega_f_radps": bridge.omega_f_radps,
        "stroke_m": 10.0,
        "velocity_mps": 100.0,
        "t0_n": bridge.dead_load_tension_n,
        "stay_stiffness_npm": bridge.stay_stiffness_npm,
        "slack_fraction": 1.0,
        "watchdog_timeout_s": 10.0,
    }
    walls = {}
    for label in ("stand-in", "TendonController"):
        sig, pw, wall = [], [], 0.0
        for seed in args.seeds:
            if label == "stand-in":
                tendons = make_tendons(bridge, args.sensor, args.eps, args.tau, args.rate)
            else:
                tendons = simulator_tendons(over)
            t0 = time.perf_counter()
            res, _ = run_simulation(
                bridge,
                args.wind,
                args.duration,
                seed=seed,
                rate_hz=args.rate,
                warmup_s=args.warmup,
                engine="step",
                tendons=tendons,
                sensor=args.sensor,
                eps=args.eps,
                tau=args.tau,
            )
            wall += time.perf_counter() - t0
            sig.append(res.sigma_z_m)
            pw.append(res.mean_power_w)
        walls[label] = wall
        spread = statistics.stdev(sig) if len(sig) > 1 else float("nan")
        print(
            f"{label:17s}: sigma_Z = {statistics.mean(sig):.5f} m (seed spread {spread:.5f}),"
            f" mean power = {statistics.mean(pw):.1f} W "
            f"[{', '.join(f'{p:.1f}' for p in pw)}], "
            f"wall {wall / (len(args.seeds) * args.duration) * 1e3:.1f} ms per simulated s"
        )
    print(
        f"wall-time ratio TendonController / stand-in: "
        f"{walls['TendonController'] / walls['stand-in']:.2f}"
    )


if __name__ == "__main__":
    main()
