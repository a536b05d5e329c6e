"""Benchmark: simulated seconds per wall second of the in-process plant vs scipy.signal.dlsim.

Run:  source ros_ws/activate
      python bridge_plant/benchmarks/bench_sim.py
      [--bridge sitka] [--wind 45] [--rate 200] [--duration 600] [--repeat 3]

(outside the venv: PYTHONPATH=bridge_plant:bridge_controller:ros_ws/src/bridge_graph).

The baseline is scipy.signal.dlsim on the SAME discrete linear system (the plant's exact
ZOH matrices Ad, Bd and its 20-row output matrices C, D at the run's wind) driven by the SAME
pre-generated buffeting loads, measured in the same run. Rows:

- plant.step loop (pre-generated loads, passive rams): the per-sample API a ROS node uses;
- plant.run_passive (pre-generated loads): the block engine;
- bridge-sim passive, block / step engine: the whole simulator incl. buffeting synthesis;
- bridge-sim acceleration control (eps 0.1, tau 10), ideal / controller tendons, step engine
  (per-sample feedback through the TendonModel protocol);
- bridge-sim acceleration control, controller tendons, block engine (the plant and the four
  tendon laws as one LTI system while no limit acts, bridge_plant.controlled_block): the
  whole simulator, its buffeting synthesis included, against dlsim on the passive plant
  (the closed loop has 12 states and 10 inputs, the passive plant 4 and 6); also with the
  default probe dither (its multisines are evaluated per sample, the dominant cost).

Each figure is the best of --repeat runs. The max relative output difference to dlsim is
printed for the rows that compute the same outputs. OPENBLAS_NUM_THREADS defaults to 1 here
(set before numpy is imported) so that BLAS thread wake-ups on a shared machine do not
dominate the small matrix products of either side.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy.signal  # noqa: E402

from bridge_plant.bridge import load_bridge  # noqa: E402
from bridge_plant.buffeting import BuffetingSynthesizer  # noqa: E402
from bridge_plant.modal import N_OUTPUTS  # noqa: E402
from bridge_plant.simulator import run_simulation  # noqa: E402
from bridge_plant.timedomain import Plant  # noqa: E402


class _Replay:
    """A load source replaying pre-generated rows (so every engine sees the same loads)."""

    def __init__(self, rows: np.ndarray) -> None:
        self.rows = rows
        self.i = 0

    def take(self) -> np.ndarray:
        r = self.rows[self.i]
        self.i += 1
        return r

    def take_many(self, n: int) -> np.ndarray:
        r = self.rows[self.i : self.i + n]
        self.i += n
        return r


def _best(fn, repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bridge", default="sitka")
    ap.add_argument("--wind", type=float, default=45.0)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--duration", type=float, default=600.0, help="simulated seconds")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    b = load_bridge(a.bridge)
    n = int(round(a.duration * a.rate))
    rows = BuffetingSynthesizer(b, a.rate, 1, a.wind).take_many(n + 1)
    ref = Plant(b, rate_hz=a.rate, wind=a.wind, buffeting=_Replay(rows))
    d = ref._discrete_for(a.wind)
    nq = ref.model.n_q
    U = np.zeros((n + 1, ref.model.n_in))
    U[:, 4:] = rows[:, :nq]
    sysd = (d.Ad, d.Bd, d.C, d.D, 1.0 / a.rate)

    def run_dlsim():
        return scipy.signal.dlsim(sysd, U)[1]

    def run_step():
        p = Plant(b, rate_hz=a.rate, wind=a.wind, buffeting=_Replay(rows))
        out = np.empty((n, N_OUTPUTS))
        for k in range(n):
            p.step()
            out[k] = p.y
        return out

    def run_block():
        p = Plant(b, rate_hz=a.rate, wind=a.wind, buffeting=_Replay(rows))
        return p.run_passive(n)

    t_dl, y_dl = _best(run_dlsim, a.repeat)
    results = [("scipy.signal.dlsim (baseline)", t_dl, None)]
    t, y = _best(run_step, a.repeat)
    results.append(("plant.step loop, passive", t, y))
    t, y = _best(run_block, a.repeat)
    results.append(("plant.run_passive (block)", t, y))
    for label, kw in (
        ("bridge-sim passive, block engine", {"engine": "block"}),
        ("bridge-sim passive, step engine", {"engine": "step"}),
        (
            "bridge-sim accel. ctrl, ideal tendons, step",
            {"sensor": "acceleration", "eps": 0.1, "tau": 10.0, "tendon_kind": "ideal"},
        ),
        (
            "bridge-sim accel. ctrl, controller, step",
            {"sensor": "acceleration", "eps": 0.1, "tau": 10.0, "engine": "step"},
        ),
        (
            "bridge-sim accel. ctrl, controller, block",
            {"sensor": "acceleration", "eps": 0.1, "tau": 10.0, "engine": "block"},
        ),
        (
            "bridge-sim accel. ctrl, controller, block, dither",
            {"sensor": "acceleration", "eps": 0.1, "tau": 10.0, "engine": "block", "dither": True},
        ),
    ):
        per_step = "sensor" in kw and kw.get("engine") != "block"
        dur = a.duration if not per_step else min(a.duration, 120.0)
        rep = a.repeat if not per_step else 1
        t, res = _best(
            lambda kw=kw, dur=dur: run_simulation(b, a.wind, dur, seed=1, rate_hz=a.rate, **kw), rep
        )
        results.append((label, t * a.duration / dur, None))
    y_ref = y_dl[1 : n + 1]
    scale = np.max(np.abs(y_ref), axis=0)
    print(
        f"# {a.bridge}, wind {a.wind:g} m/s, {a.rate:g} Hz, {a.duration:g} simulated s "
        f"({n} steps), best of {a.repeat}"
    )
    print(f"{'engine':50s} {'sim-s/wall-s':>13s} {'ratio to dlsim':>15s} {'max rel diff':>13s}")
    for label, t, y in results:
        rate = a.duration / t
        diff = "" if y is None else f"{np.max(np.abs(y - y_ref) / scale):.1e}"
        print(f"{label:50s} {rate:13.0f} {t_dl / t:15.2f} {diff:>13s}")
    ctrl = {"sensor": "acceleration", "eps": 0.1, "tau": 10.0, "record": True}
    dur = min(a.duration, 60.0)
    r_step, y_step = run_simulation(b, a.wind, dur, seed=1, rate_hz=a.rate, engine="step", **ctrl)
    r_blk, y_blk = run_simulation(b, a.wind, dur, seed=1, rate_hz=a.rate, engine="block", **ctrl)
    assert y_step is not None and y_blk is not None
    rel = np.max(np.abs(y_blk["y"] - y_step["y"]) / np.max(np.abs(y_step["y"]), axis=0))
    print(
        f"# controller tendons, block vs step over {dur:g} s: max rel output diff {rel:.1e}, "
        f"sigma_Z {abs(r_blk.sigma_z_m / r_step.sigma_z_m - 1):.1e}, "
        f"mean power {abs(r_blk.mean_power_w / r_step.mean_power_w - 1):.1e}; "
        f"{r_blk.block_samples} of {r_blk.steps} samples in blocks"
    )


if __name__ == "__main__":
    main()
