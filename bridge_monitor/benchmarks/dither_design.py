"""The dither's information against its cost, from the linear theory (no simulation).

For Bridge 2 under a law, per dither line (pattern, frequency) the closed loop's response gives
(i) the sigma_Z the line adds (the rams' dither through the closed loop to the midspan sides),
against the closed loop's buffeting response, and (ii) its Fisher information on the open-loop
mode's (ln w_n, zeta, c) of `closed_loop_id`: 2 M |U|^2 Re(g g^H) / Phi per line, with U the
per-period DFT of the ram input the dither leaves through the loop, g = dG/dtheta, and Phi the
per-period variance of the residual Y - G U, i.e. the open-loop buffeting response at the
anchorages plus the displacement sensors' noise (the loop's own noise is on U and Y alike and
cancels in the residual). The inverse information, mapped through the closed-loop poles'
sensitivities (`closed_loop_poles`), is the Cramer-Rao std of every reported quantity. Prints,
for a few dither shapes: the predicted sigma_Z ratio in the main job's storm (storm_wind.csv,
statistics after 60 s, the variance averaged over the storm) and at constant winds, and the
stds of the bending frequency, the torsion frequency and damping, and the closed-loop poles.
A prediction to choose a shape with; closed_loop_accuracy.py and dither_cost.py measure it.
Run (about 30 s):

    source ros_ws/activate
    python bridge_monitor/benchmarks/dither_design.py [--law acceleration] [--winds 30,38,43]
"""

from __future__ import annotations

import argparse
import math

import blas_threads  # noqa: F401  (pins BLAS threads before numpy is imported)
import numpy as np
from dither_cost import SCENARIOS

from bridge_controller.dither import band_lines
from bridge_controller.params import dither_parameters
from bridge_controller.servo import gains_from_nondimensional, sensor_order
from bridge_graph.contract import CABLES, side_sign
from bridge_monitor import margins
from bridge_monitor.closed_loop_id import MODES, TendonLaw, closed_loop_poles, modal_weights
from bridge_plant import flutter
from bridge_plant import wind as windmod
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import mode_frequencies_hz
from bridge_plant.modal import ROW_DISP, ROW_Z, ModalModel
from bridge_plant.wind import WindSchedule

#: One-sided density of the typical displacement sensors (bridge_plant.sensors), m/sqrt(Hz).
DISPLACEMENT_DENSITY = 5e-5
#: law: (sensor, eps, tau)
LAWS = {"acceleration": ("acceleration", 0.1, 10.0), "velocity": ("velocity", 0.05, 3.0)}

BRIDGE = load_bridge("flexible")
MODEL = ModalModel(BRIDGE)
WTS = modal_weights(CABLES)
PATTERN = np.vstack([np.ones(4), [side_sign(c) for c in CABLES]]).T  # modal input -> rams


def frf(u: float, w: np.ndarray) -> np.ndarray:
    """(n, 20, 8) responses of the plant's outputs to rams and buffeting loads at w (rad/s)."""
    a, bm = MODEL.continuous(u)
    c, d = MODEL.output_matrices(u)
    eye = np.eye(a.shape[0])
    return np.array([c @ np.linalg.solve(1j * x * eye - a, bm) + d for x in w])


class Case:
    """One mean wind under one law: the buffeting's sigma_Z and each line's cost and information."""

    def __init__(self, u: float, law: str, period_s: float = 50.0, periods: int = 12) -> None:
        sensor, eps, tau = LAWS[law]
        self.u, self.period_s, self.periods = u, period_s, periods
        self.r1, self.r0 = gains_from_nondimensional(eps, tau, BRIDGE.omega_f_radps)
        self.k = sensor_order(sensor)
        self.laws = {c: TendonLaw(sensor, self.r1, self.r0) for c in CABLES}
        w = 2 * math.pi * np.linspace(0.005, 5.0, 5000)
        h = frf(u, w)
        sff, smm = windmod.buffeting_psd(BRIDGE, u, w)
        var = 0.0
        for i, x in enumerate(w):
            g, gv = self._modal(h[i])
            y = np.linalg.solve(np.eye(2) + g * self.K(x), gv)
            z = h[i][ROW_Z, :4] @ PATTERN @ (-self.K(x) * y) + h[i][ROW_Z, 4:6]
            var += float(np.mean(np.abs(z) ** 2 @ np.array([sff[i], smm[i]])))
        self.sigma_z2 = 2.0 * var * (w[1] - w[0])  # two-sided spectra
        th = sorted((q for q in flutter.poles(BRIDGE, u) if q.imag > 0), key=abs)
        gains = (BRIDGE.gamma_g, BRIDGE.gamma_f)
        self.theta = {
            m: (abs(q), -q.real / abs(q), c) for m, q, c in zip(MODES, th, gains, strict=True)
        }
        self.poles0 = self._poles(self.theta)
        self.jac = self._jacobian()

    def K(self, w: float) -> complex:
        s = 1j * w
        return complex(self.r1 * self.r0 * s**self.k / (s + self.r1))

    @staticmethod
    def _modal(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return WTS @ h[ROW_DISP, :4] @ PATTERN, WTS @ h[ROW_DISP, 4:6]

    def _poles(self, theta: dict) -> list[tuple[float, float]]:
        p = closed_loop_poles(theta, self.laws, CABLES)
        return sorted(margins.modal_from_pole(complex(q)) for q in p if q.imag > 1e-9)

    def _jacobian(self) -> np.ndarray:
        """d(closed-loop relative frequency, damping) / d(ln w_n, zeta, c) of both modes."""
        rows = []
        for m in MODES:
            for j in range(3):
                t = {k: list(v) for k, v in self.theta.items()}
                h = 1e-6 * (t[m][2] if j == 2 else 1.0)
                t[m][j] = t[m][0] * math.exp(h) if j == 0 else t[m][j] + h
                p = self._poles({k: tuple(v) for k, v in t.items()})
                rows.append(
                    [(a[0] / b[0] - 1) / h for a, b in zip(p, self.poles0, strict=True)]
                    + [(a[1] - b[1]) / h for a, b in zip(p, self.poles0, strict=True)]
                )
        return np.array(rows)

    def lines(self, p: int, f_hz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per unit squared line amplitude (m^2): added sigma_Z^2 / sigma_Z^2 and Fisher (3x3)."""
        w = 2 * math.pi * np.asarray(f_hz)
        h = frf(self.u, w)
        sff, smm = windmod.buffeting_psd(BRIDGE, self.u, w)
        n = self.period_s * 100.0  # samples per period at 100 Hz (dt cancels below)
        noise = DISPLACEMENT_DENSITY**2 / 2 / (2 * math.pi) / 4  # modal mean of 4, per rad/s
        wn, z, c = self.theta[MODES[p]]
        cost, info = [], []
        for i, x in enumerate(w):
            g, gv = self._modal(h[i])
            ud = np.linalg.inv(np.eye(2) + self.K(x) * g)[:, p]
            cost.append(0.5 * np.mean(np.abs(h[i][ROW_Z, :4] @ PATTERN @ ud) ** 2))
            phi = float(np.abs(gv[p]) ** 2 @ np.array([sff[i], smm[i]])) + noise
            phi_dft = n * phi * 2 * math.pi * 100.0
            s = 1j * x
            den = s * s + 2 * z * wn * s + wn * wn
            g0 = c / den
            dg = np.array(
                [-g0 * (2 * z * wn * s + 2 * wn * wn) / den, -g0 * 2 * wn * s / den, g0 / c]
            )
            u2 = abs(n * ud[p] / 2) ** 2
            info.append(2 * self.periods * u2 / phi_dft * np.real(np.outer(dg.conj(), dg)))
        return np.array(cost) / self.sigma_z2, np.array(info)

    def shape(self, d: dict) -> tuple[float, dict[str, float], list[tuple[float, float, float]]]:
        """(sigma_Z ratio, stds, [(pole Hz, f std %, zeta std)]) of tendon dither parameters d."""
        add, cov = 0.0, np.zeros((6, 6))
        for p, m in enumerate(MODES):
            fisher = np.zeros((3, 3))
            for band in (m, f"{m}_gain"):
                rms = d[f"dither_{band}_rms_m"]
                if rms <= 0.0:
                    continue
                lo, hi = d[f"dither_{band}_lo_hz"], d[f"dither_{band}_hi_hz"]
                f = band_lines(self.period_s, (lo, hi)) / self.period_s
                cost, info = self.lines(p, f)
                a2 = 2 * rms**2 / f.size
                add += a2 * cost.sum()
                fisher += a2 * info.sum(axis=0)
            cov[3 * p : 3 * p + 3, 3 * p : 3 * p + 3] = np.linalg.inv(fisher)
        v = self.jac.T @ cov @ self.jac
        n = len(self.poles0)
        poles = [
            (f, 100 * math.sqrt(v[i, i]), math.sqrt(v[n + i, n + i]))
            for i, (f, _) in enumerate(self.poles0)
        ]
        stds = {
            "f_b %": 100 * math.sqrt(cov[0, 0]),
            "f_t %": 100 * math.sqrt(cov[3, 3]),
            "zeta_t": math.sqrt(cov[4, 4]),
        }
        return math.sqrt(1 + add), stds, poles


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--law", default="acceleration", choices=sorted(LAWS))
    p.add_argument("--winds", default="30,38,43", help="constant winds, m/s (comma separated)")
    p.add_argument("--blas-threads", type=int, default=1, help="BLAS threads (0: keep)")
    args = p.parse_args()
    hz = mode_frequencies_hz(BRIDGE)
    scale = 1.0 if args.law == "acceleration" else 1.0 / 30.0
    shapes = {"resonance bands alone": (0.003, 0.006, 0.0, 0.0)}
    for gb, gt in ((0.002, 0.002), (0.005, 0.005), (0.008, 0.004), (0.010, 0.005), (0.010, 0.010)):
        shapes[f"+ gain bands {gb * 1e3:g} / {gt * 1e3:g} mm"] = (0.003, 0.006, gb, gt)
    storm = WindSchedule.from_file(SCENARIOS / "storm_wind.csv")
    storm_u = [round(float(storm(t)), 1) for t in np.linspace(60.0, 300.0, 25)]
    winds = [float(w) for w in args.winds.split(",")]
    cases = {u: Case(u, args.law) for u in sorted(set(storm_u) | set(winds))}
    print(f"law {args.law}; RMS x{scale:.3g} of the acceleration law's; stds are Cramer-Rao")
    for name, (rb, rt, gb, gt) in shapes.items():
        d = dither_parameters(
            hz["bending"], hz["torsion"], rb * scale, rt * scale, 50.0, gb * scale, gt * scale
        )
        base = sum(cases[u].sigma_z2 for u in storm_u)
        added = sum(cases[u].sigma_z2 * (cases[u].shape(d)[0] ** 2 - 1) for u in storm_u)
        print(f"{name}: main job storm sigma_Z x{math.sqrt(1 + added / base):.3f}")
        for u in winds:
            ratio, stds, poles = cases[u].shape(d)
            cl = " ".join(f"{f:.3f} Hz {fs:.1f} % {zs:.3f}" for f, fs, zs in poles)
            s = " ".join(f"{k} {v:.4g}" for k, v in stds.items())
            print(f"  {u:4.1f} m/s: sigma_Z x{ratio:.3f}  {s}  closed loop: {cl}")


if __name__ == "__main__":
    main()
