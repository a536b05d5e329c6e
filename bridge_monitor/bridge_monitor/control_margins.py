"""Flutter margins with control lost and with control on, from identified modes (plain).

`control_view` turns what was identified in one window into the control_lost_* and
control_on_* fields of bridge_msgs/MonitorStatus (`ControlView.fields`):

- control lost: the open-loop modes (from the closed-loop identification through the dither,
  or output-only while no tendon is active) give the Zimmerman-Weissenburger margin and the
  normalized Hurwitz margin of their quartic (bridge_monitor.margins); the predicted flutter
  speed is the trend of the open-loop torsional decay rate against mean wind
  (bridge_monitor.prediction), fed by the caller;
- control on: the identified open loop closed with each tendon's law
  (closed_loop_id.closed_loop_poles) gives the closed-loop margins, and the wind at which the
  closed loop would lose stability if the open-loop trend went on
  (closed_loop_id.closed_loop_flutter_speed), with its std over draws of the trend line.

Each margin comes with a standard uncertainty. From the closed-loop identification it is the
first-order (delta-method) propagation of the fitted modes' covariances of frequency, damping
ratio and gain (`propagated_std`; the two modes are fitted apart, so their covariance is block
diagonal); from output-only identification it is the SSI's own jackknife std of the margin,
which the caller puts in the view.

The monitor node (through MonitorCore) and `bridge-identify` both use it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bridge_monitor import margins
from bridge_monitor.closed_loop_id import (
    Margins,
    OpenLoopResult,
    TendonLaw,
    closed_loop_flutter_speed,
    closed_loop_poles,
    margins_of_poles,
)
from bridge_monitor.prediction import FlutterPrediction, FlutterPredictor


def closed_loop_identified(
    res: OpenLoopResult, predictor: FlutterPredictor, t_s: float, u_mps: float
) -> tuple[ControlView, dict[str, tuple[float, float, float]]]:
    """The control-lost view of a closed-loop identification, and the identified open loop
    {mode: (wn rad/s, zeta, gain)}; the torsional decay rate (1/s) goes to the predictor as a
    point at (t_s, mean wind u_mps) when both are known."""
    view = ControlView(source="closed-loop identification (tendon dither)", lost_reason=res.reason)
    view.modes = {
        k: (f.frequency_hz, f.damping_ratio, f.frequency_std_hz, f.damping_ratio_std)
        for k, f in res.modes.items()
    }
    view.mode_covariance = {k: f.covariance for k, f in res.modes.items()}
    t = res.modes.get("torsion")
    if t is not None and math.isfinite(u_mps):
        wn = 2.0 * math.pi * t.frequency_hz
        predictor.add(t_s, u_mps, t.damping_ratio * wn, t.damping_ratio_std * wn)
    gains = {
        k: (2.0 * math.pi * f.frequency_hz, f.damping_ratio, f.gain) for k, f in res.modes.items()
    }
    return view, gains


def control_view(
    view: ControlView,
    gains: Mapping[str, tuple[float, float, float]],
    laws: Mapping[str, TendonLaw],
    cables: Sequence[str],
    prediction: FlutterPrediction,
    u_now_mps: float,
    max_extrapolation: float,
    any_active: bool,
) -> ControlView:
    """Complete `view` (source, open-loop modes and reasons filled in by the caller) with the
    margins of both sides. gains: the identified open loop {mode: (wn rad/s, zeta, gain)} (empty
    when it was not identified through the rams); prediction: the control-lost trend."""
    if len(view.modes) == 2:
        m = open_loop_margins(
            np.array([view.modes[k][0] for k in ("bending", "torsion")]),
            np.array([view.modes[k][1] for k in ("bending", "torsion")]),
        )
        view.lost_zw, view.lost_hurwitz = m.zw_margin, m.hurwitz_margin
        if len(view.mode_covariance) == 2:
            view.lost_zw_std, view.lost_hurwitz_std = _open_loop_margin_stds(view)
    p = prediction
    view.lost_prediction = p
    if any_active and len(gains) == 2:
        poles_cl = closed_loop_poles(gains, laws, cables)
        m = margins_of_poles(poles_cl)
        view.on_zw, view.on_hurwitz = m.zw_margin, m.hurwitz_margin
        if len(view.mode_covariance) == 2:
            view.on_zw_std, view.on_hurwitz_std = _closed_loop_margin_stds(
                view, gains, laws, cables
            )
        upper = poles_cl[poles_cl.imag > 1e-9]
        view.closed_modes = sorted(margins.modal_from_pole(complex(q)) for q in upper)
        view.on_reason = "ok"
        if p.slope is not None and p.intercept is not None and p.max_wind_mps is not None:
            hi = max_extrapolation * p.max_wind_mps
            lo = u_now_mps if math.isfinite(u_now_mps) else 0.0
            uf = closed_loop_flutter_speed(gains, (p.intercept, p.slope), laws, cables, lo, hi)
            if uf is None:
                view.on_reason = f"closed loop stable to {hi:.0f} m/s"
            else:
                view.on_speed = uf
                view.on_speed_std = _speed_std(gains, p, laws, cables, lo, hi, uf)
        else:
            view.on_reason = f"no open-loop trend yet ({p.reason})"
    elif any_active and view.on_reason == "":
        view.on_reason = view.lost_reason
    return view


def open_loop_margins(frequency_hz: np.ndarray, damping_ratio: np.ndarray) -> Margins:
    """The control-lost margins of two modes, bending then torsion (frequency Hz, damping
    ratio -): those of the quartic of their poles."""
    poles = margins.poles_from_modes(frequency_hz, damping_ratio)
    return margins_of_poles(np.concatenate([poles, poles.conj()]))


def propagated_std(
    fun: Callable[[np.ndarray], np.ndarray], x: np.ndarray, cov: np.ndarray
) -> np.ndarray:
    """First-order std of each output of fun at x, given the covariance cov of x.

    sqrt(diag(J cov J^T)) with the Jacobian J by central differences, each parameter's step
    1e-4 of its std (of |x_i| where the std is 0). NaN where an evaluation is not finite or
    cov is not.
    """
    x = np.asarray(x, dtype=float)
    cov = np.asarray(cov, dtype=float)
    if not np.all(np.isfinite(cov)):
        return np.full(np.asarray(fun(x)).shape, math.nan)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    cols = []
    for i in range(x.size):
        h = 1e-4 * (sd[i] if sd[i] > 0.0 else max(abs(x[i]), 1e-12))
        e = np.zeros_like(x)
        e[i] = h
        cols.append((np.asarray(fun(x + e)) - np.asarray(fun(x - e))) / (2.0 * h))
    jac = np.column_stack(cols)
    var = np.einsum("ij,jk,ik->i", jac, cov, jac)
    out: np.ndarray = np.where(np.isfinite(var), np.sqrt(np.maximum(var, 0.0)), math.nan)
    return out


def _block_covariance(view: ControlView, n: int) -> np.ndarray:
    """Block-diagonal covariance of the first n of (frequency Hz, damping ratio, gain) of
    bending then torsion (the modes are fitted apart)."""
    cov = np.zeros((2 * n, 2 * n))
    for j, k in enumerate(("bending", "torsion")):
        cov[j * n : (j + 1) * n, j * n : (j + 1) * n] = np.asarray(view.mode_covariance[k])[:n, :n]
    return cov


def _open_loop_margin_stds(view: ControlView) -> tuple[float, float]:
    """Stds of the control-lost ZW and Hurwitz margins (delta method over f and zeta)."""

    def fun(x: np.ndarray) -> np.ndarray:
        m = open_loop_margins(x[[0, 2]], x[[1, 3]])
        return np.array([m.zw_margin, m.hurwitz_margin])

    x = np.array([view.modes[k][i] for k in ("bending", "torsion") for i in (0, 1)])
    zw, hur = propagated_std(fun, x, _block_covariance(view, 2))
    return float(zw), float(hur)


def _closed_loop_margin_stds(
    view: ControlView,
    gains: Mapping[str, tuple[float, float, float]],
    laws: Mapping[str, TendonLaw],
    cables: Sequence[str],
) -> tuple[float, float]:
    """Stds of the control-on ZW and Hurwitz margins (delta method over f, zeta and gain)."""

    def fun(x: np.ndarray) -> np.ndarray:
        g = {
            k: (2.0 * math.pi * x[3 * j], x[3 * j + 1], x[3 * j + 2])
            for j, k in enumerate(("bending", "torsion"))
        }
        m = margins_of_poles(closed_loop_poles(g, laws, cables))
        return np.array([m.zw_margin, m.hurwitz_margin])

    x = np.array(
        [
            v
            for k in ("bending", "torsion")
            for v in (gains[k][0] / (2.0 * math.pi), gains[k][1], gains[k][2])
        ]
    )
    zw, hur = propagated_std(fun, x, _block_covariance(view, 3))
    return float(zw), float(hur)


def _speed_std(
    gains: Mapping[str, tuple[float, float, float]],
    p: FlutterPrediction,
    laws: Mapping[str, TendonLaw],
    cables: Sequence[str],
    lo: float,
    hi: float,
    uf: float,
    n: int = 24,
) -> float:
    """Std (m/s) of the control-on flutter speed over draws of the open-loop trend line."""
    if p.cov is None or p.intercept is None or p.slope is None:
        return math.nan
    va, cab, vb = p.cov
    cov = np.array([[va, cab], [cab, vb]])
    rng = np.random.default_rng(12345)  # fixed: the status depends only on the data
    draws = rng.multivariate_normal([p.intercept, p.slope], cov, size=n, check_valid="ignore")
    speeds = []
    for a, b in draws:
        s = closed_loop_flutter_speed(
            gains, (float(a), float(b)), laws, cables, lo, max(hi, 2.0 * uf), n_grid=60
        )
        if s is not None:
            speeds.append(s)
    return float(np.std(speeds)) if len(speeds) >= 3 else math.nan


@dataclass
class ControlView:
    """The control-lost and control-on results of the latest update (MonitorStatus fields)."""

    source: str = "none"
    modes: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)
    #: per mode the covariance of (frequency Hz, damping ratio, gain), from the fit
    mode_covariance: dict[str, np.ndarray] = field(default_factory=dict)
    lost_zw: float = math.nan
    lost_hurwitz: float = math.nan
    lost_zw_std: float = math.nan
    lost_hurwitz_std: float = math.nan
    lost_prediction: FlutterPrediction | None = None
    lost_reason: str = "no identification yet"
    closed_modes: list[tuple[float, float]] = field(default_factory=list)
    on_zw: float = math.nan
    on_hurwitz: float = math.nan
    on_zw_std: float = math.nan
    on_hurwitz_std: float = math.nan
    on_speed: float = math.nan
    on_speed_std: float = math.nan
    on_reason: str = ""

    def fields(self) -> dict[str, Any]:
        """The control_lost_* / control_on_* fields of MonitorStatus."""
        names = [k for k in ("bending", "torsion") if k in self.modes]
        p = self.lost_prediction
        lost_ok = p is not None and p.available
        lost_reason = self.lost_reason
        if lost_reason == "ok" and not lost_ok and p is not None:
            lost_reason = f"no prediction: {p.reason}"
        return {
            "control_lost_source": self.source,
            "open_loop_mode_names": names,
            "open_loop_mode_frequency_hz": [self.modes[k][0] for k in names],
            "open_loop_mode_damping_ratio": [self.modes[k][1] for k in names],
            "open_loop_mode_frequency_std_hz": [self.modes[k][2] for k in names],
            "open_loop_mode_damping_ratio_std": [self.modes[k][3] for k in names],
            "control_lost_zw_margin": self.lost_zw,
            "control_lost_zw_margin_std": self.lost_zw_std,
            "control_lost_hurwitz_margin": self.lost_hurwitz,
            "control_lost_hurwitz_margin_std": self.lost_hurwitz_std,
            "control_lost_prediction_valid": lost_ok,
            "control_lost_flutter_speed_mps": (
                p.speed_mps if p is not None and lost_ok else math.nan
            ),
            "control_lost_flutter_speed_std_mps": (
                p.speed_std_mps if p is not None and lost_ok else math.nan
            ),
            "control_lost_reason": lost_reason,
            "closed_loop_mode_frequency_hz": [m[0] for m in self.closed_modes],
            "closed_loop_mode_damping_ratio": [m[1] for m in self.closed_modes],
            "control_on_zw_margin": self.on_zw,
            "control_on_zw_margin_std": self.on_zw_std,
            "control_on_hurwitz_margin": self.on_hurwitz,
            "control_on_hurwitz_margin_std": self.on_hurwitz_std,
            "control_on_prediction_valid": math.isfinite(self.on_speed),
            "control_on_flutter_speed_mps": self.on_speed,
            "control_on_flutter_speed_std_mps": self.on_speed_std,
            "control_on_reason": self.on_reason or "no identification yet",
        }
