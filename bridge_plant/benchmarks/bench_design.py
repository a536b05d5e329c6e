"""Benchmark of `bridge-analyze design` (not a test): prints speeds, times and an ensemble.

    source ros_ws/activate
    python bridge_plant/benchmarks/bench_design.py [--seeds N] [--record-s S] [--skip-robust]

Figures (results: BENCHMARKS.md): laws per second of the batched evaluation (flutter_batch +
response_batch) per sensor type on the default 40 x 50 grid, against the scalar `flutter` +
`response` loop on a subsample measured in the same run (the ratio); the time of the default
design (Bridge 2, 45 m/s, all three sensors, including the chosen law's worst case over the
box) and of the robust search. Goal: a front of >= 2000 laws per sensor type in < 10 s.

Ensemble: the default design's chosen law in the in-process simulator (the
bridge_controller tendons at 200 Hz) over N seeds of a record of S s: sigma_Z and mean power
against the prediction, with the statistical sd of one record (response.estimator_spreads).
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from bridge_controller.params import simulator_tendons
from bridge_plant import design as dz
from bridge_plant.bridge import load_bridge
from bridge_plant.flutter import flutter, flutter_batch
from bridge_plant.response import estimator_spreads, power_sd_w, response, response_batch
from bridge_plant.simulator import run_simulation


def _speeds(bridge, c: dz.Constraints, n_sub: int) -> None:
    grid = dz.DesignGrid()
    print(
        f"grid {grid.n_eps} x {grid.n_tau} = {grid.n_eps * grid.n_tau} laws per sensor, "
        f"Bridge 2, {c.wind_mps:g} m/s"
    )
    print(
        f"{'sensor':>13} {'flutter s':>9} {'response s':>10} {'laws/s':>7} "
        f"{'scalar laws/s':>13} {'x scalar':>8}"
    )
    for sensor in dz.DESIGN_SENSORS:
        eps, tau = grid.gains(sensor)
        t0 = time.perf_counter()
        flutter_batch(bridge, sensor, eps, tau, u_max_mps=c.u_max_mps)
        t1 = time.perf_counter()
        response_batch(bridge, c.wind_mps, sensor, eps, tau)
        t2 = time.perf_counter()
        pick = np.random.default_rng(0).choice(eps.size, n_sub, replace=False)
        t3 = time.perf_counter()
        for i in pick:
            flutter(bridge, sensor, float(eps[i]), float(tau[i]), u_max_mps=c.u_max_mps)
            response(bridge, c.wind_mps, sensor, float(eps[i]), float(tau[i]))
        t4 = time.perf_counter()
        batch_rate = eps.size / (t2 - t0)
        scalar_rate = n_sub / (t4 - t3)
        print(
            f"{sensor:>13} {t1 - t0:9.2f} {t2 - t1:10.2f} {batch_rate:7.0f} "
            f"{scalar_rate:13.0f} {batch_rate / scalar_rate:8.1f}"
        )


def _ensemble(bridge, d: dz.Design, c: dz.Constraints, seeds: int, record_s: float) -> None:
    st = estimator_spreads(bridge, c.wind_mps, d.sensor, d.eps, d.tau)
    sd_sig = st["rel_sd_sigma_1s"] / math.sqrt(record_s)
    sd_p = power_sd_w(st, bridge.dead_load_tension_n, record_s)
    warm = min(200.0, 10.0 / st["slowest_decay"])
    params = dz.tendon_parameters(bridge, d, c)
    print(
        f"ensemble: {d.sensor} eps = {d.eps:.4g}, tau = {d.tau:.4g}, {seeds} seeds x "
        f"{record_s:g} s (+{warm:.0f} s warm-up), 200 Hz, bridge_controller tendons"
    )
    print(
        f"  prediction: sigma_Z1 {st['sigma_z_m']:.5g} m (sd of one record "
        f"{100 * sd_sig:.1f} %), mean power {st['mean_power_w']:.1f} W (sd {sd_p:.1f} W)"
    )
    sig, pw = [], []
    for seed in range(seeds):
        t0 = time.perf_counter()
        res, _ = run_simulation(
            bridge,
            c.wind_mps,
            warm + record_s,
            d.sensor,
            d.eps,
            d.tau,
            seed=100 + seed,
            rate_hz=200.0,
            warmup_s=warm,
            tendons=simulator_tendons(params),
        )
        sig.append(res.sigma_z_left_m / st["sigma_z_m"] - 1.0)
        pw.append(res.mean_power_w)
        print(
            f"  seed {100 + seed}: sigma_Z {res.sigma_z_left_m:.5g} m ({100 * sig[-1]:+.1f} %), "
            f"power {res.mean_power_w:.1f} W ({(res.mean_power_w - st['mean_power_w']) / sd_p:+.2f}"
            f" sd), diverged {res.diverged}, {time.perf_counter() - t0:.1f} s wall"
        )
    n = len(sig)
    print(
        f"  mean over seeds: sigma_Z {100 * np.mean(sig):+.2f} % (sd of the mean "
        f"{100 * sd_sig / math.sqrt(n):.2f} %), power {np.mean(pw):.1f} W "
        f"(prediction {st['mean_power_w']:.1f} W, sd of the mean {sd_p / math.sqrt(n):.1f} W)"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=4, help="ensemble seeds (0 skips it)")
    ap.add_argument("--record-s", type=float, default=1800.0, help="record per seed, s")
    ap.add_argument("--scalar-sample", type=int, default=60, help="laws timed by the scalar loop")
    ap.add_argument("--skip-robust", action="store_true")
    args = ap.parse_args(argv)
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    b2 = load_bridge("flexible")
    c = dz.Constraints()
    _speeds(b2, c.resolved(), args.scalar_sample)
    t0 = time.perf_counter()
    res = dz.search(b2, c)
    t_default = time.perf_counter() - t0
    print(
        f"default design (Bridge 2, 45 m/s, 3 x 2000 laws, + box worst case): "
        f"{t_default:.1f} s wall; evaluation {res.report['timing']['evaluate_s']:.1f} s, "
        f"{res.report['timing']['laws_per_s']:.0f} laws/s"
    )
    print(f"  answer: {res.report['message']}")
    if not args.skip_robust:
        t0 = time.perf_counter()
        rob = dz.search(b2, c, robust=True)
        rs = rob.report["uncertainty"]["robust_search"]
        print(
            f"robust search: {time.perf_counter() - t0:.1f} s wall ({rs['candidates']} "
            f"candidates x {rob.report['uncertainty']['points']} box points)"
        )
        print(f"  {rs['message']}")
    if args.seeds > 0 and res.chosen is not None:
        _ensemble(b2, res.chosen, c.resolved(), args.seeds, args.record_s)
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
