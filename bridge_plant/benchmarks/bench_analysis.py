"""Benchmark of the frequency-domain analysis (not a test): prints times and ratios.

    PYTHONPATH=bridge_plant:bridge_controller python bridge_plant/benchmarks/bench_analysis.py
        [--repeat N] [--skip-figures]

Figures: one flutter solve (chapter-IV iteration), one response evaluation (sigma_Z + powers)
and the whole `bridge-analyze figures` run. Goals: flutter < 50 ms, response
< 100 ms. Baselines measured in the same run: one numpy.roots call of a degree-6 polynomial
(the unit of a naive root-scan), and the same sigma_theta integral by scipy's adaptive
quad (what the pole-refined grid replaces).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy import integrate

from bridge_plant.bridge import load_bridge
from bridge_plant.figures import make_figures
from bridge_plant.flutter import characteristic_polynomial, flutter
from bridge_plant.response import response, transfer_matrix
from bridge_plant.wind import buffeting_psd


def _time(fn, repeat: int) -> float:
    """Median wall time of fn() over `repeat` runs, seconds (after one warm-up)."""
    fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--skip-figures", action="store_true")
    args = ap.parse_args(argv)
    b1, b2 = load_bridge("sitka"), load_bridge("flexible")
    c6 = characteristic_polynomial(b1, 40.0, "velocity", 0.5, 0.3)
    t_roots = _time(lambda: np.roots(c6), args.repeat * 50)
    rows = []
    for label, fn in (
        ("flutter, Bridge 1, no control", lambda: flutter(b1)),
        ("flutter, Bridge 1, velocity eps=0.5 tau=0.3", lambda: flutter(b1, "velocity", 0.5, 0.3)),
        (
            "flutter, Bridge 2, acceleration eps=0.5 tau=0.05",
            lambda: flutter(b2, "acceleration", 0.5, 0.05),
        ),
    ):
        rows.append((label, _time(fn, args.repeat), 0.050))
    for label, fn in (
        ("response, Bridge 1, 45 m/s, no control", lambda: response(b1, 45.0)),
        (
            "response, Bridge 2, 45 m/s, acceleration eps=0.1 tau=10",
            lambda: response(b2, 45.0, "acceleration", 0.1, 10.0),
        ),
        ("response, Bridge 2, 99.9 % of flutter speed", lambda: response(b2, 0.999 * 46.0211)),
    ):
        rows.append((label, _time(fn, args.repeat), 0.100))

    def adaptive() -> float:
        u = 45.0

        def s_ff(w: float) -> float:
            H = transfer_matrix(b2, u, np.array([w]))
            sff, smm = buffeting_psd(b2, u, np.array([w]))
            return float((np.abs(H[:, 1, 0]) ** 2 * sff + np.abs(H[:, 1, 1]) ** 2 * smm)[0])

        return integrate.quad(s_ff, 0, 200, points=[b2.omega_f_radps], limit=500, epsrel=1e-8)[0]

    t_quad = _time(adaptive, max(3, args.repeat // 4))
    print(f"baseline: numpy.roots (degree 6)           {t_roots * 1e6:9.1f} us")
    print(f"baseline: scipy quad of one PSD (Bridge 2) {t_quad * 1e3:9.2f} ms")
    print()
    print(f"{'case':58s} {'median':>10s} {'goal':>8s} {'x roots':>9s} {'x quad':>8s}")
    for label, t, goal in rows:
        flag = "ok" if t < goal else "SLOW"
        print(
            f"{label:58s} {t * 1e3:8.2f} ms {goal * 1e3:5.0f} ms {t / t_roots:9.0f} "
            f"{t / t_quad:8.2f}  {flag}"
        )
    if not args.skip_figures:
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            make_figures(Path(d))
            tf = time.perf_counter() - t0
        print(f"{'figures 7-26 + comparison table (full grids)':58s} {tf:8.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
