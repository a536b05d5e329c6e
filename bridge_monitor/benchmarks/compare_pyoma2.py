"""Benchmark: would pyoma-2's SSI-cov serve the monitor better than bridge_monitor.identification?

The monitor was to use a well-kept OMA library if one fitted the rolling-window need and the
cost, else a compact, tested implementation. This script measures pyoma-2 (import name pyoma2)
against the project's own covariance-driven SSI on the same data. It is a measurement, not a
test: it asserts nothing about timing or accuracy.

Data. Bridge 2 ("flexible") simulated with the project's plant at 200 Hz for 20 minutes, midspan
channels [W, B theta] (`identification.deck_channels`), decimated to 10 Hz with
`identification.Decimator(200, 20, 2)`. Truth: `flutter.modal_frequency_damping` of the
uncontrolled aeroelastic poles at the record's mean wind (bending, torsion). Both methods see
the mean-removed decimated samples.

Printed:

1. Dependency footprint of the installed pyoma2 (distributions and size on disk of the directory
   it was imported from) and its import time.
2. Cost of one update on a 600 s window (6000 samples x 2 channels at 10 Hz), median wall time
   over --repeat runs after a warm-up, in ms and in % of one core at a 1 Hz update rate, and as
   a ratio to the project's `identify` (with its 10-block jackknife) timed in the same run:
   - project: `identify(window, 10, SSIConfig(expected_hz=...))` (block rows 30, orders 12..32
     step 4, delete-one-block jackknife over 10 blocks = 11 SSI runs), and without the
     jackknife (n_blocks=1) for a like-for-like comparison with pyoma2 without uncertainty;
   - pyoma2 `SingleSetup` + `SSI(method="cov", br=30, ordmax=32)` (the SSIcov of older
     releases) + `mpe(sel_freq=expected, order_in="find_min")`, with step 2 and step 1, without
     uncertainty, and with `calc_unc=True, nb=10` (first-order perturbation propagation of the
     Hankel-matrix covariance from 10 blocks, Dohler & Mevel 2013); and pyoma2's automatic
     extraction, `run_clustering` with the `Clustering(quick="hier_avg")` recipe.
3. Accuracy over an ensemble of independent records (--seeds per mean wind in --speeds, default
   12 at 43 m/s and 12 at 35 m/s), identified over the whole 20 minutes (as the tests do):
   RMS error of each damping ratio (absolute), RMS relative frequency error, the number of
   records where the mode was not found, and where a method reports a std of the damping
   ratio, RMS error / RMS reported std (near 1 when the reported uncertainty is honest; the
   records are independent, so the ensemble spread is the true error). The Cramer-Rao floor
   `damping_ratio_crb_std(f, zeta, 1200)` is printed for reference.

pyoma2 settings and why (a fair chance, read from its source, version 1.4.3):

- br=30, ordmax=32: the project's block rows (lags 1..59 at 10 Hz, about 30 bending periods) and
  highest order. Hard criteria and soft (stabilization) criteria are pyoma2's defaults
  (xi_max 0.2, MPC/MPD 0.5, CoV_max 0.2; err_fn 5 %, err_xi 10 %, err_phi 5 %).
- Pole pick, three documented ways:
  "find_min": `mpe(sel_freq=[f_bending, f_torsion], order_in="find_min", rtol=0.05)`, the
  frequency-guided extraction: the lowest model order at which both modes have a stable pole
  within the band. Note that `SSI_mpe` uses rtol as an absolute band in Hz for find_min
  ([f - rtol, f + rtol]) although it is documented as relative; 0.05 Hz is 9 % / 5.5 % of
  the bending / torsion frequency. It returns the pole of one order, no averaging.
  "cluster": `Clustering(name=..., quick="hier_avg", freqlim=(0.3, 1.5))` + `run_clustering`,
  the automatic (no expected frequencies) extraction averaging a cluster of stable poles over
  the orders, closest to the project's median over orders; the cluster nearest each expected
  frequency (within 30 %) is taken. It relies on a randomly initialized GMM pre-clustering, so
  its results vary slightly from run to run.
  The Magalhaes and Reynders recipes were tried too: Magalhaes splits the torsion and bending
  poles into many clusters, Reynders found one mode in a 600 s window and costs about 1-2 s.
- Uncertainty needs step=1: with calc_unc=True and step > 1, pyoma2 1.4.3 fills the
  observability-matrix sensitivities only for every step-th singular vector, so the same pole
  gets a std that shrinks with the step (measured on one window, bending at order 12: 0.0080
  with step 1, 0.0016 with step 2, 0.0004 with step 4). The uncertainty runs therefore use
  step=1 (orders 0..32), which is also what makes them slow; nb=10 blocks of 60 s, like the
  project's jackknife (the default nb=50 gives 12 s blocks, about one bending decay time).
- pyoma2 keeps only poles with 0 < xi < xi_max: a damping estimate at or below zero (torsion
  near and above the flutter speed) is dropped, not reported. The project keeps (-0.3, 0.5).
- Cost only: a "lean" variant with the MPC, MPD and CoV hard criteria off (hc xi_max 0.2 only),
  the cheapest pyoma2 configuration; without uncertainty most of pyoma2's time is these per-pole
  checks (one np.cov and one SVD per pole for MPC/MPD), with it the Kronecker products of the
  sensitivity propagation in `SSI_poles`.
- tqdm progress bars are disabled (TQDM_DISABLE=1) so that their terminal output is not timed.

Measured here (2 shared cores, BLAS 1 thread, one run of the defaults): the project's update
with its jackknife 94 ms (9.4 % of a core at 1 Hz), without it 13 ms; pyoma2 115 ms without
uncertainty (52 ms with the MPC/MPD/CoV checks off, i.e. 4x the project's single SSI run) and
724 ms with calc_unc (7.7x the project, 72 % of a core), 594 ms with the automatic clustering.
Accuracy over 2 x 12 records is the same within the ensemble's resolution for all methods
(damping RMS error 0.004-0.005 bending, 0.0007 / 0.0011 torsion at 43 / 35 m/s); find_min's
single-order bending frequency is worse (0.77 % vs 0.30 % RMS at 43 m/s); RMS error / RMS std
is 0.95-1.17 for the project's jackknife, 0.95-1.44 for pyoma2's propagated std (the ratio
itself is uncertain by about 20 % with 12 records). Footprint: 24 distributions, 382 MB with
pip's default resolution (a second numpy and scipy); 19 distributions, 163 MB without them.

BLAS threads are pinned to --blas-threads (default 1) before numpy is imported, as in
bench_identification.py (the matrices are small; threads only add synchronization).

pyoma2 is not a project dependency. Install it into a separate location, never into the
workspace venv, and keep the venv's numpy/scipy (pip --target would install a second copy):

    ros_ws/.venv/bin/pip install --target /tmp/pyoma_site pyoma-2==1.4.3
    rm -rf /tmp/pyoma_site/numpy* /tmp/pyoma_site/scipy*     # use the venv's numpy / scipy

Run (about 2-3 minutes with the defaults on one core):

    source ros_ws/activate
    PYTHONPATH=/tmp/pyoma_site:$PYTHONPATH python bridge_monitor/benchmarks/compare_pyoma2.py \\
        [--seeds 12] [--speeds 43,35] [--repeat 5]
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import sys
import time
import timeit
import warnings

import blas_threads  # noqa: F401  (pins BLAS threads before numpy is imported)

os.environ.setdefault("TQDM_DISABLE", "1")  # pyoma2's progress bars: not timed, not printed

import numpy as np  # noqa: E402

from bridge_monitor import identification as idf  # noqa: E402

FS_IN = 200.0
FS = 10.0
DURATION_S = 1200.0
WINDOW_S = 600.0
BR = 30
ORDMAX = 32
NB_UNC = 10
FIND_MIN_RTOL_HZ = 0.05
CLUSTER_FREQLIM = (0.3, 1.5)
PICK_REL_TOL = 0.3
HC_LEAN = {"xi_max": 0.2, "mpc_lim": None, "mpd_lim": None, "CoV_max": None}
INSTALL_HINT = (
    "pyoma2 is not importable: install it into a separate location, e.g. "
    "`ros_ws/.venv/bin/pip install --target /tmp/pyoma_site pyoma-2==1.4.3`, "
    "then run with PYTHONPATH=/tmp/pyoma_site:$PYTHONPATH (see this script's docstring)"
)


def _import_pyoma2():
    """(SingleSetup, SSI, Clustering, import time s, module); exit 2 if pyoma2 is missing."""
    t0 = time.perf_counter()
    try:
        import pyoma2
        from pyoma2.algorithms import SSI
        from pyoma2.algorithms.data.run_params import Clustering
        from pyoma2.setup import SingleSetup
    except ImportError as e:
        print(f"{INSTALL_HINT} ({type(e).__name__}: {e})", file=sys.stderr)
        sys.exit(2)
    t_imp = time.perf_counter() - t0
    logging.getLogger("pyoma2").setLevel(logging.ERROR)  # "Could not find any values" etc.
    warnings.filterwarnings("ignore", category=FutureWarning)  # sklearn's, from clustering
    return SingleSetup, SSI, Clustering, t_imp, pyoma2


def _footprint(mod) -> str:
    """Distributions and size on disk of the directory pyoma2 was imported from."""
    site = os.path.dirname(os.path.dirname(os.path.abspath(mod.__file__)))
    dists = sorted(d[: -len(".dist-info")] for d in os.listdir(site) if d.endswith(".dist-info"))
    size = 0
    for root, _, files in os.walk(site):
        for f in files:
            p = os.path.join(root, f)
            if not os.path.islink(p):
                size += os.path.getsize(p)
    try:
        from importlib.metadata import version

        ver = version("pyoma-2")
    except Exception:  # noqa: BLE001 (metadata missing is not fatal)
        ver = getattr(mod, "__version__", "?")
    np_here = any(d.startswith("numpy-") for d in dists)
    return (
        f"pyoma-2 {ver} from {site}: {len(dists)} distributions, {size / 2**20:.0f} MiB on disk"
        f"{' (includes its own numpy)' if np_here else ''}\n  " + ", ".join(dists)
    )


def _simulate(u_mps: float, seed: int):
    """Decimated [W, B theta] at 10 Hz, truth {kind: (f Hz, zeta)}, expected {kind: f Hz}."""
    from bridge_plant import flutter, simulator
    from bridge_plant.bridge import load_bridge
    from bridge_plant.derived import mode_frequencies_hz
    from bridge_plant.modal import ROW_Z

    b = load_bridge("flexible")
    _, rec = simulator.run_simulation(b, u_mps, DURATION_S, seed=seed, rate_hz=FS_IN, record=True)
    y = idf.deck_channels(*rec["y"][:, ROW_Z].T)
    yd = idf.Decimator(FS_IN, int(round(FS_IN / FS)), 2).process(y)
    md = flutter.modal_frequency_damping(flutter.poles(b, u_mps, "none", 0.0, 0.0))
    truth = {k: (wn / (2 * np.pi), z) for k, (wn, z) in zip(idf.KINDS, md, strict=True)}
    exp = mode_frequencies_hz(b)
    return yd, truth, exp


# ----------------------------------------------------------------------------------------------
# the two methods, each returning {kind: (f Hz, zeta, zeta std or nan)}
# ----------------------------------------------------------------------------------------------
def project_identify(y: np.ndarray, exp: dict[str, float], n_blocks: int = 10) -> dict:
    r = idf.identify(y, FS, idf.SSIConfig(expected_hz=exp, n_blocks=n_blocks))
    return {k: (m.frequency_hz, m.damping_ratio, m.damping_ratio_std) for k, m in r.modes.items()}


class Pyoma:
    """pyoma2 SSI-cov runs with the settings of the module docstring."""

    def __init__(self, single_setup, ssi, clustering) -> None:
        self.SingleSetup, self.SSI, self.Clustering = single_setup, ssi, clustering

    def run(self, y: np.ndarray, step: int, calc_unc: bool, lean: bool = False):
        """SSI-cov poles at orders 0..ORDMAX; lean: MPC, MPD and CoV hard criteria off."""
        ss = self.SingleSetup(y - y.mean(axis=0), fs=FS)
        kw = {"hc": HC_LEAN} if lean else {}
        alg = self.SSI(
            name="ssicov",
            method="cov",
            br=BR,
            ordmax=ORDMAX,
            step=step,
            calc_unc=calc_unc,
            nb=NB_UNC,
            **kw,
        )
        ss.add_algorithms(alg)
        ss.run_by_name("ssicov")
        return ss, alg

    @staticmethod
    def _nearest(fn, xi, xstd, exp: dict[str, float]) -> dict:
        out = {}
        fn = np.atleast_1d(np.asarray(fn, dtype=float))
        xi = np.atleast_1d(np.asarray(xi, dtype=float))
        xs = np.full(fn.shape, np.nan) if xstd is None else np.atleast_1d(np.asarray(xstd))
        for kind, fe in exp.items():
            if fn.size == 0:
                continue
            d = np.abs(np.log(fn / fe))
            j = int(np.nanargmin(d))
            if d[j] < np.log1p(PICK_REL_TOL):
                out[kind] = (float(fn[j]), float(xi[j]), float(xs[j]))
        return out

    def find_min(self, ss, alg, exp: dict[str, float]) -> dict:
        ss.mpe(
            "ssicov",
            sel_freq=[exp["bending"], exp["torsion"]],
            order_in="find_min",
            rtol=FIND_MIN_RTOL_HZ,
        )
        r = alg.result
        return self._nearest(r.Fn, r.Xi, r.Xi_std, exp)

    def cluster(self, alg, exp: dict[str, float]) -> dict:
        alg.clusterings = {}
        alg.add_clustering(self.Clustering(name="auto", quick="hier_avg", freqlim=CLUSTER_FREQLIM))
        alg.run_clustering("auto")
        cr = alg.result.clustering_results["auto"]
        return self._nearest(cr.Fn, cr.Xi, cr.Xi_std, exp)


def _median_time(fn, repeat: int) -> float:
    """Median wall time of fn() over `repeat` runs after one warm-up (s)."""
    fn()
    return statistics.median(timeit.repeat(fn, number=1, repeat=repeat))


def _rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=12, help="records per mean wind")
    ap.add_argument("--speeds", default="43,35", help="mean winds (m/s), comma separated")
    ap.add_argument("--repeat", type=int, default=5, help="timed repetitions (median)")
    ap.add_argument(
        "--blas-threads", type=int, default=1, help="BLAS threads (0: keep the environment's)"
    )
    args = ap.parse_args()
    speeds = [float(s) for s in args.speeds.split(",") if s.strip()]

    single_setup, ssi, clustering, t_imp, mod = _import_pyoma2()
    np.random.seed(0)  # hier_avg's GMM pre-clustering draws from numpy's global generator
    po = Pyoma(single_setup, ssi, clustering)
    print(
        f"BLAS threads: {os.environ.get('OPENBLAS_NUM_THREADS', 'default')}; numpy "
        f"{np.__version__} from {os.path.dirname(np.__file__)}"
    )
    print(_footprint(mod))
    print(
        f"pyoma2 import time (pyoma2.setup, pyoma2.algorithms, first import): {1e3 * t_imp:.0f} ms"
    )

    # ------------------------------------------------------------------ cost on a 600 s window
    y0, truth0, exp = _simulate(speeds[0], 100)  # also the first ensemble record
    win = y0[-int(WINDOW_S * FS) :]
    print(
        f"\n== cost of one update: {win.shape[0]} samples x {win.shape[1]} channels at "
        f"{FS:.0f} Hz ({WINDOW_S:.0f} s, Bridge 2 at {speeds[0]:g} m/s), median of "
        f"{args.repeat} =="
    )

    def p_fmin(step: int, unc: bool, lean: bool = False):
        def f() -> None:
            ss, alg = po.run(win, step, unc, lean)
            po.find_min(ss, alg, exp)

        return f

    def p_clus() -> None:
        _, alg = po.run(win, 2, False)
        po.cluster(alg, exp)

    cases = [
        ("project identify, jackknife 10 blocks (11 SSI runs)", lambda: project_identify(win, exp)),
        ("project identify, no uncertainty (1 SSI run)", lambda: project_identify(win, exp, 1)),
        ("pyoma2 SSIcov step 2 + find_min, no uncertainty", p_fmin(2, False)),
        ("pyoma2 SSIcov step 1 + find_min, no uncertainty", p_fmin(1, False)),
        (f"pyoma2 SSIcov step 1 + find_min, calc_unc nb={NB_UNC}", p_fmin(1, True)),
        ("pyoma2 lean (no MPC/MPD/CoV) step 2 + find_min, no unc.", p_fmin(2, False, True)),
        (f"pyoma2 lean (no MPC/MPD/CoV) step 1, calc_unc nb={NB_UNC}", p_fmin(1, True, True)),
        ("pyoma2 SSIcov step 2 + hier_avg clustering, no unc.", p_clus),
    ]
    times = [(name, _median_time(fn, args.repeat)) for name, fn in cases]
    t_ref = times[0][1]
    for name, t in times:
        print(
            f"  {name:56s} {1e3 * t:8.1f} ms = {100 * t:6.1f} % of a core at 1 Hz  "
            f"({t / t_ref:5.2f}x project)"
        )

    # ------------------------------------------------------------------ accuracy ensemble
    methods = ["project", "pyoma2 find_min", "pyoma2 cluster"]
    print(
        f"\n== accuracy: {args.seeds} independent {DURATION_S / 60:.0f}-minute records per "
        f"mean wind, identified over the whole record ({int(DURATION_S * FS)} samples) =="
    )
    print(
        f"   project: SSIConfig defaults + jackknife std; pyoma2: br {BR}, ordmax {ORDMAX}, "
        f"step 1, calc_unc nb {NB_UNC};"
    )
    print(
        f"   find_min rtol {FIND_MIN_RTOL_HZ} Hz; cluster: hier_avg, freqlim {CLUSTER_FREQLIM} "
        "Hz, nearest cluster"
    )
    t_acc = time.perf_counter()
    for iu, u in enumerate(speeds):
        res = {m: {k: [] for k in idf.KINDS} for m in methods}
        miss = {m: {k: 0 for k in idf.KINDS} for m in methods}
        truth = None
        for s in range(args.seeds):
            seed = 100 * (iu + 1) + s
            if iu == 0 and s == 0:
                y, truth, exp = y0, truth0, exp
            else:
                y, truth, exp = _simulate(u, seed)
            got = {"project": project_identify(y, exp)}
            ss, alg = po.run(y, 1, True)
            got["pyoma2 find_min"] = po.find_min(ss, alg, exp)
            try:
                got["pyoma2 cluster"] = po.cluster(alg, exp)
            except Exception as e:  # noqa: BLE001 (a failed automatic pick counts as missing)
                print(f"   (u {u:g} seed {seed}: clustering failed: {type(e).__name__}: {e})")
                got["pyoma2 cluster"] = {}
            for m in methods:
                for k in idf.KINDS:
                    if k in got[m] and np.isfinite(got[m][k][1]):
                        res[m][k].append(got[m][k])
                    else:
                        miss[m][k] += 1
        print(
            f"\n-- U = {u:g} m/s: truth bending {truth['bending'][0]:.4f} Hz zeta "
            f"{truth['bending'][1]:.4f}, torsion {truth['torsion'][0]:.4f} Hz zeta "
            f"{truth['torsion'][1]:.4f}; Cramer-Rao std of zeta over {DURATION_S:.0f} s: "
            f"bending {idf.damping_ratio_crb_std(*truth['bending'], DURATION_S):.4f}, "
            f"torsion {idf.damping_ratio_crb_std(*truth['torsion'], DURATION_S):.4f}"
        )
        print(
            f"   {'method':17s} {'mode':8s} {'found':>5s} {'RMS dzeta':>10s} {'bias':>8s} "
            f"{'RMS df/f':>9s} {'RMS std':>8s} {'err/std':>8s}"
        )
        for m in methods:
            for k in idf.KINDS:
                arr = np.array(res[m][k]).reshape(-1, 3)
                f_t, z_t = truth[k]
                dz = arr[:, 1] - z_t
                df = arr[:, 0] / f_t - 1.0
                sd = arr[:, 2]
                rs = _rms(sd[np.isfinite(sd)]) if np.isfinite(sd).any() else float("nan")
                ratio = _rms(dz) / rs if np.isfinite(rs) and rs > 0 else float("nan")
                bias = float(np.mean(dz)) if dz.size else float("nan")
                print(
                    f"   {m:17s} {k:8s} {arr.shape[0]:3d}/{arr.shape[0] + miss[m][k]:<2d}"
                    f"{_rms(dz):10.4f} {bias:8.4f} {_rms(df):9.4f} {rs:8.4f} {ratio:8.2f}"
                )
    print(
        f"\n(accuracy loop: {time.perf_counter() - t_acc:.0f} s for "
        f"{len(speeds) * args.seeds} records)"
    )


if __name__ == "__main__":
    main()
