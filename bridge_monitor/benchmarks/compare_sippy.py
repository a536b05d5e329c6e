"""Benchmark: the project's closed-loop identification against SIPPY's subspace methods.

The monitor identifies the open-loop deck (ram inputs -> anchorage motion) while the tendons
control it, from the tendons' periodic dither, with a frequency-domain errors-in-variables
maximum-likelihood fit (`bridge_monitor.closed_loop_id`). This script measures SIPPY
(PyPI sippy_unipi, a maintained system-identification library) on the same records: its
state-space subspace methods N4SID, MOESP and CVA (open-loop consistent) and PARSIM-K,
PARSIM-S and PARSIM-P (parsimonious subspace; PARSIM-K is the one designed for closed-loop
data, Pannocchia & Calosi 2010). It is a measurement, not a test: it asserts nothing.

Data. Bridge 2 ("flexible") at 100 Hz under the acceleration law (eps 0.1, tau 10 s) with the
default dither and the typical sensor noise, --records independent records per mean wind
(`sim_experiment.controlled_record`, seeds --seed0 ..), --duration s each, simulated once and
used by every method. Truth: `sim_experiment.theory_modes` (open loop, the analysis's exact
roots at the mean wind).

Methods, both over the record's last --window s:

- project: `sim_experiment.identify_record` (the dither periods' DFTs, then one ML fit per
  mode). Cost is timed twice: "fit" is `ClosedLoopIdentifier.update()` alone (what the monitor
  pays per update; the per-period DFTs are accumulated as samples arrive), "whole" is
  identify_record, which also feeds the window's 100 Hz samples through the DFTs.
- SIPPY: inputs the modal ram combinations and outputs the modal anchorage combinations
  (`closed_loop_id.modal_weights(CABLES)`, u = rams W^T, y = anchorage W^T, 2 x 2), both
  through the same `identification.Decimator` (100 Hz -> --fs, 8th-order Butterworth at
  0.4 fs) over the whole record, then the last window, mean removed, into
  `sippy_unipi.system_identification(y, u, method, SS_fixed_order=n, SS_f=--f, SS_p=--p)`
  for each model order n in --orders. The discrete poles are mapped to continuous ones,
  s = ln(z) fs; the oscillatory pole nearest each mode's still-air frequency (0.536 Hz
  bending, 0.905 Hz torsion), within +-20 %, is the mode; none there: "missed". Cost is the
  system_identification call alone (the decimation is not timed; it streams in the monitor).

Printed per mean wind and method: RMS relative frequency error (%) of each mode, RMS
damping-ratio error (absolute) of torsion and bending, the mean damping-ratio estimates (a bias
shows as a mean that does not follow the theory's from wind to wind), records where a mode was
missed, records where the library raised (counted as missed too), and the median cost per
estimate in ms and as a ratio to the project's "fit" median in the same run. The project's
reported damping std (RMS over the records) is printed for reference.

Measured here (BENCHMARKS.md, "Closed-loop identification against SIPPY"; 5 records at each of
30, 38, 43 m/s, n = 8): every SIPPY method, PARSIM-K included, finds poles near 0.539 and
0.898 Hz whose damping does not follow the wind (torsion 0.0003-0.0017 against the theory's
0.0079 / 0.0040 / 0.0015, bending under 0.005 against 0.024-0.030): biased by the feedback.
The project's fit tracks the theory within its scatter (mean torsion damping 0.0083 / 0.0047 /
0.0025). Cost: project fit 17.7 ms (median), N4SID/MOESP/CVA about 100-110 ms (6x), PARSIM-K
1.2 s (67x), PARSIM-S 0.8 s, PARSIM-P 2.0 s; PARSIM-S/P raise at n = 6.

SIPPY is not a project dependency. Install it into a separate folder, never into the
workspace venv, and keep the venv's numpy/scipy (pip --target installs second copies):

    ros_ws/.venv/bin/pip install --target /tmp/sippy_lib sippy_unipi==1.0.1
    rm -rf /tmp/sippy_lib/numpy* /tmp/sippy_lib/scipy*      # use the venv's numpy / scipy

sippy_unipi 1.0.1 pulls control, tf2ss, sympy, casadi (its non-linear ARMAX/OE fits only) and,
through control, matplotlib: 15 distributions and about 500 MiB without numpy/scipy (casadi
277 MiB). Run (about 15 s per record to simulate on a loaded core, plus the fits):

    source ros_ws/activate
    cd bridge_monitor/benchmarks
    python compare_sippy.py --lib-path /tmp/sippy_lib [--winds 30,38,43] [--records 5] \\
        [--orders 6,8,10] [--fs 10] [--seed0 100]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import statistics
import sys
import time
from dataclasses import dataclass, field

import blas_threads  # noqa: F401  (pins BLAS threads before numpy is imported)
import numpy as np

from bridge_graph.contract import CABLES
from bridge_monitor.closed_loop_id import ClosedLoopIdentifier, modal_weights
from bridge_monitor.identification import Decimator
from bridge_monitor.sim_experiment import (
    ControlledRecord,
    controlled_record,
    identify_record,
    theory_modes,
)
from bridge_plant.bridge import Bridge, load_bridge
from bridge_plant.derived import mode_frequencies_hz

FS_IN = 100.0
LAW = ("acceleration", 0.1, 10.0)
SIPPY_METHODS = ("N4SID", "MOESP", "CVA", "PARSIM-K", "PARSIM-S", "PARSIM-P")
PICK_REL_TOL = 0.2
MODES = ("bending", "torsion")


@dataclass
class Tally:
    """One method's estimates over the records of one wind."""

    f_err_pct: dict[str, list[float]] = field(default_factory=lambda: {m: [] for m in MODES})
    z_err: dict[str, list[float]] = field(default_factory=lambda: {m: [] for m in MODES})
    z_est: dict[str, list[float]] = field(default_factory=lambda: {m: [] for m in MODES})
    missed: dict[str, int] = field(default_factory=lambda: dict.fromkeys(MODES, 0))
    cost_s: list[float] = field(default_factory=list)
    failed: int = 0  # the library raised (counted as missed too)

    def add(
        self,
        est: dict[str, tuple[float, float]] | None,
        truth: dict[str, tuple[float, float]],
        cost_s: float,
    ) -> None:
        self.cost_s.append(cost_s)
        if est is None:
            self.failed += 1
            est = {}
        for m in MODES:
            if m not in est:
                self.missed[m] += 1
                continue
            f, z = est[m]
            self.f_err_pct[m].append(100.0 * (f - truth[m][0]) / truth[m][0])
            self.z_err[m].append(z - truth[m][1])
            self.z_est[m].append(z)


def _rms(v: list[float]) -> float:
    return math.sqrt(sum(x * x for x in v) / len(v)) if v else math.nan


def _mean(v: list[float]) -> float:
    return sum(v) / len(v) if v else math.nan


def _import_sippy(lib_path: str | None):
    if lib_path:
        sys.path.append(lib_path)  # the venv's packages keep precedence
    try:
        import sippy_unipi
    except ImportError as e:
        print(
            f"sippy_unipi is not importable ({e}); install it into a separate folder and pass "
            "--lib-path (see this script's docstring)",
            file=sys.stderr,
        )
        sys.exit(2)
    from importlib.metadata import version

    try:
        ver = version("sippy_unipi")
    except Exception:  # noqa: BLE001 (metadata missing is not fatal)
        ver = "?"
    return sippy_unipi, ver


def modal_io(rec: ControlledRecord, fs: float, window_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Decimated modal (u, y), each (n, 2) [bending, torsion], last window_s, mean removed."""
    w = modal_weights(CABLES)
    x = np.hstack([rec.rams_m @ w.T, rec.anchorage_m @ w.T])
    xd = Decimator(FS_IN, int(round(FS_IN / fs)), 4).process(x)
    xd = xd[-int(round(window_s * fs)) :]
    xd = xd - xd.mean(axis=0)
    return xd[:, :2], xd[:, 2:]


def pick_modes(a: np.ndarray, fs: float, exp: dict[str, float]) -> dict[str, tuple[float, float]]:
    """Continuous poles of the discrete A; per mode the oscillatory one nearest exp (+-20 %)."""
    z = np.linalg.eigvals(a)
    z = z[(np.abs(z) > 1e-12) & (z.imag > 1e-9)]
    s = np.log(z) * fs
    f = np.abs(s) / (2 * math.pi)
    out: dict[str, tuple[float, float]] = {}
    for m in MODES:
        if not f.size:
            break
        i = int(np.argmin(np.abs(f - exp[m])))
        if abs(f[i] - exp[m]) <= PICK_REL_TOL * exp[m]:
            out[m] = (float(f[i]), float(-s[i].real / abs(s[i])))
    return out


def project_estimate(
    rec: ControlledRecord, b: Bridge, window_s: float
) -> tuple[dict[str, tuple[float, float]], dict[str, float], float, float]:
    """(modes, reported damping std per mode, fit-only cost s, whole identify_record cost s)."""
    t0 = time.perf_counter()
    r = identify_record(rec, b, window_s)
    whole = time.perf_counter() - t0
    ident = ClosedLoopIdentifier(CABLES, FS_IN, window_s, mode_frequencies_hz(b))
    ident.set_dither(rec.dither)
    ident.add_many(rec.t_s, rec.rams_m, rec.anchorage_m)
    t0 = time.perf_counter()
    ident.update()
    fit = time.perf_counter() - t0
    return (
        {m: (f.frequency_hz, f.damping_ratio) for m, f in r.modes.items()},
        {m: f.damping_ratio_std for m, f in r.modes.items()},
        fit,
        whole,
    )


def sippy_estimate(
    sippy,
    method: str,
    order: int,
    u: np.ndarray,
    y: np.ndarray,
    fs: float,
    f: int,
    p: int,
    exp: dict[str, float],
) -> tuple[dict[str, tuple[float, float]] | None, float]:
    """(modes, cost s); modes None when the library raised (e.g. an SVD that did not converge)."""
    sink = io.StringIO()
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stdout(sink):
            model = sippy.system_identification(
                y, u, method, SS_fixed_order=order, SS_f=f, SS_p=p, tsample=1.0 / fs
            )
    except (np.linalg.LinAlgError, ValueError):
        return None, time.perf_counter() - t0
    cost = time.perf_counter() - t0
    return pick_modes(np.asarray(model.A), fs, exp), cost


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--lib-path", default=None, help="folder sippy_unipi was installed into")
    ap.add_argument("--winds", default="30,38,43", help="mean winds, m/s (comma separated)")
    ap.add_argument("--records", type=int, default=5, help="records per wind")
    ap.add_argument("--seed0", type=int, default=100, help="seed of the first record")
    ap.add_argument("--duration", type=float, default=650.0, help="record length, s")
    ap.add_argument("--window", type=float, default=600.0, help="identification window, s")
    ap.add_argument("--fs", type=float, default=10.0, help="SIPPY's decimated rate, Hz")
    ap.add_argument("--orders", default="6,8,10", help="SIPPY model orders (comma separated)")
    ap.add_argument("--methods", default=",".join(SIPPY_METHODS), help="SIPPY methods")
    ap.add_argument("--f", type=int, default=20, help="SIPPY future horizon, samples")
    ap.add_argument("--p", type=int, default=20, help="SIPPY past horizon (PARSIM), samples")
    ap.add_argument("--blas-threads", type=int, default=1, help="BLAS threads (0: keep)")
    args = ap.parse_args()
    sippy, ver = _import_sippy(args.lib_path)
    winds = [float(w) for w in args.winds.split(",")]
    orders = [int(n) for n in args.orders.split(",")]
    methods = args.methods.split(",")
    b = load_bridge("flexible")
    exp = mode_frequencies_hz(b)
    print(f"sippy_unipi {ver} from {sippy.__file__}")
    print(f"load average at start {os.getloadavg()[0]:.1f}")
    print(
        f"{args.records} records per wind, {args.duration:.0f} s, window {args.window:.0f} s; "
        f"SIPPY at {args.fs:g} Hz, f = {args.f}, p = {args.p}"
    )

    results: dict[float, dict[str, Tally]] = {}
    whole_s: list[float] = []
    z_std: dict[str, list[float]] = {m: [] for m in MODES}
    warmed: set[str] = set()
    for wind in winds:
        th = theory_modes(b, wind)
        truth = {"bending": th[0], "torsion": th[1]}
        tallies: dict[str, Tally] = {"project": Tally()}
        for seed in range(args.seed0, args.seed0 + args.records):
            t0 = time.perf_counter()
            rec = controlled_record(b, wind, args.duration, *LAW, seed)
            sim_s = time.perf_counter() - t0
            est, std, fit, whole = project_estimate(rec, b, args.window)
            for m, v in std.items():
                z_std[m].append(v)
            tallies["project"].add(est, truth, fit)
            whole_s.append(whole)
            u, y = modal_io(rec, args.fs, args.window)
            for method in methods:
                if method not in warmed:  # first call: lazy imports and caches, not timed
                    sippy_estimate(sippy, method, orders[0], u, y, args.fs, args.f, args.p, exp)
                    warmed.add(method)
                for n in orders:
                    name = f"{method} n={n}"
                    e, c = sippy_estimate(sippy, method, n, u, y, args.fs, args.f, args.p, exp)
                    tallies.setdefault(name, Tally()).add(e, truth, c)
            print(f"  U {wind:g} m/s seed {seed}: simulated in {sim_s:.1f} s", flush=True)
        results[wind] = tallies

    print(f"load average at end {os.getloadavg()[0]:.1f}")
    fit_ms = 1e3 * statistics.median(c for t in results.values() for c in t["project"].cost_s)
    print(
        f"\nproject cost: fit (update) {fit_ms:.1f} ms, whole identify_record "
        f"{1e3 * statistics.median(whole_s):.1f} ms (medians over all records); its reported "
        f"damping std, RMS over all records: torsion {_rms(z_std['torsion']):.4f}, "
        f"bending {_rms(z_std['bending']):.4f}"
    )
    print(
        f"{'U':>4} {'method':14} {'f err % b':>9} {'f err % t':>9} {'dz tors':>8} "
        f"{'dz bend':>8} {'mean zt':>8} {'mean zb':>8} {'miss b/t':>8} {'fail':>4} {'ms':>8} "
        f"{'x fit':>6}"
    )
    for wind, tallies in results.items():
        th = theory_modes(b, wind)
        print(
            f"{wind:4.0f} theory: bending {th[0][0]:.4f} Hz zeta {th[0][1]:.4f}, "
            f"torsion {th[1][0]:.4f} Hz zeta {th[1][1]:.4f}"
        )
        for name, t in tallies.items():
            ms = 1e3 * statistics.median(t.cost_s)
            print(
                f"{wind:4.0f} {name:14} {_rms(t.f_err_pct['bending']):9.2f} "
                f"{_rms(t.f_err_pct['torsion']):9.2f} {_rms(t.z_err['torsion']):8.4f} "
                f"{_rms(t.z_err['bending']):8.4f} {_mean(t.z_est['torsion']):8.4f} "
                f"{_mean(t.z_est['bending']):8.4f} "
                f"{t.missed['bending']:>4}/{t.missed['torsion']:<3} {t.failed:4} {ms:8.1f} "
                f"{ms / fit_ms:6.1f}"
            )


if __name__ == "__main__":
    main()
