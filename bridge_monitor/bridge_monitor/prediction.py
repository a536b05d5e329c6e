"""Flutter-speed prediction from identified damping against mean wind (bridge_monitor/README.md,
"Flutter-speed prediction").

With only H1* and A2* the aerodynamic damping is about linear in wind speed, so the torsional
decay rate beta_f = zeta_f w_f (1/s) falls about linearly with the window's mean wind U and
vanishes at the flutter speed. As the storm builds, `FlutterPredictor` keeps every window's
result (U_k, beta_k, sigma_k) and fits the points of windows that do not overlap, anchored at
the newest: the newest window, then the newest one ending at least `min_spacing_s` before it,
and so on back (the default spacing, the window length, keeps the points statistically
independent; anchoring at the newest window lets each update use the latest data instead of
waiting a whole window for the next independent point). It fits beta = a + b U by weighted least
squares (weights 1/sigma_k^2 with sigma_k the jackknife std, floored; the parameter covariance
is scaled up by the reduced chi-square when the scatter exceeds the stated errors) and reports
U_f = -a/b with its delta-method standard deviation

    var(U_f) = [var(a) + U_f^2 var(b) + 2 U_f cov(a, b)] / b^2.

No prediction (speed None, with the reason) while: fewer than `min_points` points; the wind
range spanned is under `min_span_fraction` of the largest mean wind; the slope is not
negative at `min_slope_sigmas` standard deviations (the damping is not falling with the wind);
the predicted speed lies beyond `max_extrapolation` times the largest observed wind; or its
relative standard deviation exceeds `max_relative_std`.

The class fits whatever quantity it is given: fed with the Zimmerman-Weissenburger margin F it
gives a cross-check (near flutter F is proportional to the torsional decay rate, but far from
it F is not linear in U, so the decay-rate fit is the primary prediction; sigma_floor is in
the quantity's unit).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FlutterPrediction:
    """Predicted flutter speed (m/s) and its standard deviation, or None with the reason."""

    speed_mps: float | None
    speed_std_mps: float | None
    n_points: int
    reason: str  # "ok" or why there is no prediction
    slope: float | None = None  # d beta / d U (1/m)
    intercept: float | None = None  # beta at U = 0 (1/s)
    cov: tuple[float, float, float] | None = None  # var(a), cov(a, b), var(b) of the line
    max_wind_mps: float | None = None  # largest mean wind among the fitted points (m/s)

    @property
    def available(self) -> bool:
        """True when a predicted speed is reported."""
        return self.speed_mps is not None

    def decay_rate_at(self, wind_mps: float) -> tuple[float, float] | None:
        """The trend line's decay rate a + b U (1/s) at wind U (m/s) and its std (1/s), or None
        without a fitted line. The std, [var(a) + U^2 var(b) + 2 U cov(a, b)]^(1/2), is that of
        the line through all the fitted windows, smaller near the data than one window's."""
        if self.slope is None or self.intercept is None or self.cov is None:
            return None
        va, cab, vb = self.cov
        var = va + wind_mps * wind_mps * vb + 2.0 * wind_mps * cab
        return self.intercept + self.slope * wind_mps, float(np.sqrt(max(var, 0.0)))


@dataclass(frozen=True)
class LinearZero:
    """Weighted straight-line fit y = a + b x and its zero crossing."""

    a: float
    b: float
    cov: np.ndarray  # 2x2 covariance of (a, b)
    x0: float
    x0_std: float


def fit_zero_crossing(x: np.ndarray, y: np.ndarray, sigma: np.ndarray) -> LinearZero:
    """Weighted least-squares line through (x, y +- sigma) and its root x0 = -a/b (delta method)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    w = 1.0 / np.asarray(sigma, dtype=float) ** 2
    g = np.column_stack([np.ones_like(x), x])
    gw = g * w[:, None]
    cov = np.linalg.inv(g.T @ gw)
    a, b = cov @ (gw.T @ y)
    dof = x.size - 2
    if dof > 0:
        chi2 = float(np.sum(w * (y - a - b * x) ** 2)) / dof
        cov = cov * max(1.0, chi2)
    x0 = -a / b if b != 0.0 else float("inf")
    var = (cov[0, 0] + x0 * x0 * cov[1, 1] + 2.0 * x0 * cov[0, 1]) / (b * b) if b else np.inf
    return LinearZero(float(a), float(b), cov, float(x0), float(np.sqrt(max(var, 0.0))))


class FlutterPredictor:
    """Collects (mean wind, torsional decay rate) points and extrapolates to zero decay rate.

    Args:
        min_spacing_s: minimum time between the ends of the fitted windows (s); use the window
            length.
        min_points: points needed for a prediction.
        min_span_fraction: required (U_max - U_min) / U_max.
        min_slope_sigmas: the slope must be below -min_slope_sigmas * its std.
        max_extrapolation: the prediction must be <= this times the largest observed wind.
        max_relative_std: the prediction's std must be <= this times the prediction.
        sigma_floor: lower bound on a point's std (1/s) so one lucky window cannot dominate.
        max_history: window results kept (the oldest are dropped beyond it).
    """

    def __init__(
        self,
        min_spacing_s: float = 600.0,
        min_points: int = 4,
        min_span_fraction: float = 0.15,
        min_slope_sigmas: float = 2.0,
        max_extrapolation: float = 1.5,
        max_relative_std: float = 0.2,
        sigma_floor: float = 1e-4,
        max_history: int = 100_000,
    ) -> None:
        self.min_spacing_s = float(min_spacing_s)
        self.min_points = int(min_points)
        self.min_span_fraction = float(min_span_fraction)
        self.min_slope_sigmas = float(min_slope_sigmas)
        self.max_extrapolation = float(max_extrapolation)
        self.max_relative_std = float(max_relative_std)
        self.sigma_floor = float(sigma_floor)
        self.max_history = int(max_history)
        self._t: list[float] = []
        self._u: list[float] = []
        self._beta: list[float] = []
        self._sig: list[float] = []

    def _chain(self) -> list[int]:
        """Indices (oldest first) of the non-overlapping windows anchored at the newest one."""
        idx: list[int] = []
        j = len(self._t) - 1
        while j >= 0:
            idx.append(j)
            j = bisect.bisect_right(self._t, self._t[j] - self.min_spacing_s, 0, j) - 1
        return idx[::-1]

    @property
    def n_points(self) -> int:
        """Points the fit uses (non-overlapping windows back from the newest)."""
        return len(self._chain())

    def history(self) -> np.ndarray:
        """Every kept window result as rows (t_end_s, mean_wind_mps, decay_rate, std), oldest
        first (std floored as fitted)."""
        return np.array([self._t, self._u, self._beta, self._sig]).T.reshape(-1, 4)

    def points(self) -> np.ndarray:
        """The fit's points as rows (t_end_s, mean_wind_mps, decay_rate, decay_rate_std)."""
        c = self._chain()
        cols = [self._t, self._u, self._beta, self._sig]
        return np.array([[col[i] for i in c] for col in cols]).T.reshape(-1, 4)

    def add(self, t_end_s: float, mean_wind_mps: float, decay_rate: float, std: float) -> bool:
        """Offer a window's result; return True if it was kept (finite, newer than the last)."""
        vals = (t_end_s, mean_wind_mps, decay_rate, std)
        if not all(np.isfinite(v) for v in vals):
            return False
        if self._t and t_end_s <= self._t[-1]:
            return False
        self._t.append(float(t_end_s))
        self._u.append(float(mean_wind_mps))
        self._beta.append(float(decay_rate))
        self._sig.append(max(float(std), self.sigma_floor))
        if len(self._t) > self.max_history:
            for col in (self._t, self._u, self._beta, self._sig):
                del col[: len(col) - self.max_history]
        return True

    def predict(self) -> FlutterPrediction:
        """Predicted flutter speed from the accepted points (see the module docstring)."""
        pts = self.points()
        n = pts.shape[0]
        if n < self.min_points:
            return FlutterPrediction(None, None, n, f"need {self.min_points} windows, have {n}")
        u = pts[:, 1]
        umax = float(u.max())
        if umax <= 0.0 or (umax - u.min()) < self.min_span_fraction * umax:
            return FlutterPrediction(None, None, n, "wind range too narrow")
        fit = fit_zero_crossing(u, pts[:, 2], pts[:, 3])
        sb = float(np.sqrt(fit.cov[1, 1]))
        base = {
            "n_points": n,
            "slope": fit.b,
            "intercept": fit.a,
            "max_wind_mps": umax,
            "cov": (float(fit.cov[0, 0]), float(fit.cov[0, 1]), float(fit.cov[1, 1])),
        }
        if not fit.b < -self.min_slope_sigmas * sb:
            return FlutterPrediction(None, None, reason="damping not falling with wind", **base)
        if fit.x0 > self.max_extrapolation * umax:
            return FlutterPrediction(None, None, reason="extrapolation too far", **base)
        if fit.x0_std > self.max_relative_std * abs(fit.x0):
            return FlutterPrediction(None, None, reason="prediction too uncertain", **base)
        return FlutterPrediction(fit.x0, fit.x0_std, reason="ok", **base)
