"""Identification of the open-loop deck under the tendons' feedback, from a known dither.

Method: frequency-domain errors-in-variables maximum likelihood with a periodic excitation
(Pintelon & Schoukens, System Identification: A Frequency Domain Approach, 2nd ed. 2012,
ch. 7-10). The tendons add a known periodic multisine to their ram commands
(bridge_controller.dither); the buffeting is unmeasured and the loop is closed. At a dither
line w_k the DFT of every period p of the window gives the ram input U_p(k) and the
anchorage output Y_p(k) of each deck mode; their means over the M periods carry the
response to the dither, and their sample (co)variances over the periods estimate the noise
on both, *including* the part the feedback puts on the input. The estimator minimizes

    V(theta) = sum_k |Ybar_k - G_k(theta) Ubar_k|^2 / var_k(theta),
    var_k = (s2_Y - 2 Re(s_YU conj(G_k)) + |G_k|^2 s2_U) / M,

which is consistent in closed loop because the reference (the dither) is uncorrelated with
the buffeting, and the noise model is non-parametric (no noise model to get wrong, which is
what makes the direct prediction-error method fragile under feedback; Forssell & Ljung,
Automatica 35, 1999). Variances are pooled over neighbouring lines (the closed loop's noise
spectra are smooth), so that a window of only a few periods still gives them.

Model: per deck mode (bending and torsion of the first sine mode, the shape the dither
excites), the ram-to-anchorage path is one degree of freedom,
G(s) = c / (s^2 + 2 zeta w_n s + w_n^2), with the ram a zero-order hold at the sample
rate (the plant holds each command over its interval), so G_k is evaluated exactly as the
ZOH discretization at z = exp(j w_k dt). Modal signals: u_b = mean of the four rams,
u_t = mean of side_sign x ram; y_b, y_t the same combinations of the anchorage displacements
(m, REP-103 up). Both stations get the same weight: mode 1 has the same shape at l/3 and
2l/3 (and mode 2, opposite there, cancels out).

Uncertainty: the Gauss-Newton covariance of theta at the minimum (the residuals are
normalized by their standard deviations, so (J^T J)^-1, scaled up by the reduced chi-square
when the fit is worse than the noise says), mapped to frequency and damping ratio.

The identified open loop is then closed with each tendon's actual law
(`closed_loop_poles`): the "control on" poles. Plain numpy/scipy: no ROS.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import linalg, optimize

from bridge_controller.dither import PATTERNS, band_lines
from bridge_controller.params import tendon_law_fields
from bridge_controller.servo import sensor_order
from bridge_controller.tendon import TendonConfig
from bridge_graph.contract import side_sign
from bridge_monitor import margins

#: The deck modes identified, in the dither's pattern order.
MODES = PATTERNS

#: Whole dither periods a fit needs (the noise variances come from their spread).
MIN_PERIODS = 3


# ----------------------------------------------------------------------------------------------
# modal combinations of the four cables
# ----------------------------------------------------------------------------------------------
def modal_weights(cables: Sequence[str]) -> np.ndarray:
    """(2, n_cables) weights: row 0 the bending mean, row 1 the torsion (side-signed) mean."""
    signs = np.array([side_sign(c) for c in cables])
    n = len(cables)
    return np.vstack([np.full(n, 1.0 / n), signs / n])


# ----------------------------------------------------------------------------------------------
# the tendons' control law, as the monitor learns it
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TendonLaw:
    """One tendon's law: S' = -R1 S + R1 R0 L[nu], L = d^k/dt^k, nu = -z_up (thesis eqs 12-15).

    active: the tendon is in closed-loop control (mode ACTIVE or HOLD); an inactive or faulted
    tendon holds its ram at neutral and contributes no feedback.
    """

    sensor: str
    r1_per_s: float
    r0: float
    active: bool = True

    @property
    def order(self) -> int:
        """k of L = s^k."""
        return sensor_order(self.sensor)


# ----------------------------------------------------------------------------------------------
# the one-degree-of-freedom model and its ZOH frequency response
# ----------------------------------------------------------------------------------------------
def sdof_zoh_response(
    wn_radps: float, zeta: float, gain: float, omega_radps: np.ndarray, dt_s: float
) -> np.ndarray:
    """G(e^{j w dt}) of c/(s^2 + 2 zeta wn s + wn^2) behind a zero-order hold of period dt_s."""
    a = np.array([[0.0, 1.0], [-wn_radps * wn_radps, -2.0 * zeta * wn_radps]])
    m = np.zeros((3, 3))
    m[:2, :2] = a
    m[1, 2] = gain
    e = linalg.expm(m * dt_s)
    ad, bd = e[:2, :2], e[:2, 2]
    z = np.exp(1j * np.asarray(omega_radps, dtype=float) * dt_s)
    # C (zI - Ad)^-1 Bd with C = [1, 0], closed form for 2x2
    det = (z - ad[0, 0]) * (z - ad[1, 1]) - ad[0, 1] * ad[1, 0]
    result: np.ndarray = ((z - ad[1, 1]) * bd[0] + ad[0, 1] * bd[1]) / det
    return result


# ----------------------------------------------------------------------------------------------
# per-period DFTs at the dither lines, streaming
# ----------------------------------------------------------------------------------------------
class PeriodDFT:
    """DFT at fixed lines over consecutive periods [p P, (p+1) P) of the sample clock.

    add(t_s, x) takes samples (n,) times and (n, n_channels) values in time order; a
    period whose sample count is complete (round(P fs)) is kept, one with a gap is dropped
    (counted in `dropped`). `periods` holds the newest `max_periods` complete ones as
    (period index, (n_channels, n_lines) complex). The DFT uses the absolute time
    exp(-j w t), so a line's phase is comparable across periods and channels.
    """

    def __init__(
        self, freqs_hz: np.ndarray, period_s: float, fs_hz: float, n_channels: int, max_periods: int
    ) -> None:
        self.w = 2.0 * math.pi * np.asarray(freqs_hz, dtype=float)
        self.period_s = float(period_s)
        self.fs_hz = float(fs_hz)
        self.n_expected = int(round(period_s * fs_hz))
        self.n_channels = int(n_channels)
        self.periods: deque[tuple[int, np.ndarray]] = deque(maxlen=max(1, int(max_periods)))
        self.dropped = 0
        self._index: int | None = None
        self._acc = np.zeros((self.n_channels, self.w.size), dtype=complex)
        self._count = 0

    def add(self, t_s: np.ndarray, x: np.ndarray) -> None:
        """Accumulate samples (times in s, values (n, n_channels))."""
        t = np.asarray(t_s, dtype=float).ravel()
        x = np.asarray(x, dtype=float).reshape(t.size, self.n_channels)
        if t.size == 0:
            return
        idx = np.floor(t / self.period_s + 1e-9).astype(np.int64)
        start = 0
        while start < t.size:
            p = int(idx[start])
            stop = start + int(np.searchsorted(idx[start:], p, side="right"))
            if self._index != p:
                self._close()
                self._index = p
            e = np.exp(-1j * np.outer(t[start:stop], self.w))  # (n, lines)
            self._acc += x[start:stop].T @ e
            self._count += stop - start
            start = stop

    def _close(self) -> None:
        if self._index is not None:
            if self._count == self.n_expected:
                self.periods.append((self._index, self._acc.copy()))
            elif self._count:
                self.dropped += 1
        self._acc[:] = 0.0
        self._count = 0


# ----------------------------------------------------------------------------------------------
# the estimator
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ModeFit:
    """An identified open-loop mode: natural frequency (Hz), damping ratio (-), modal gain c
    ((m/s^2) per m of ram), their standard deviations, the fit's reduced chi-square, and the
    covariance of (frequency Hz, damping ratio, gain) (3 x 3; its diagonal gives the stds)."""

    frequency_hz: float
    damping_ratio: float
    gain: float
    frequency_std_hz: float
    damping_ratio_std: float
    gain_std: float
    chi2: float
    n_lines: int
    n_periods: int
    covariance: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan), compare=False)


def _pooled(v: np.ndarray, half: int) -> np.ndarray:
    """Moving average over +-half neighbouring lines (edges use the lines available)."""
    if half <= 0 or v.size <= 1:
        return v
    c = np.concatenate([[0.0], np.cumsum(v)])
    i = np.arange(v.size)
    lo = np.clip(i - half, 0, v.size)
    hi = np.clip(i + half + 1, 0, v.size)
    result: np.ndarray = (c[hi] - c[lo]) / (hi - lo)
    return result


def fit_mode(
    u: np.ndarray,
    y: np.ndarray,
    omega_radps: np.ndarray,
    dt_s: float,
    wn_guess_radps: float,
    pool_half_width: int = 2,
) -> ModeFit | None:
    """Fit one mode's G from per-period DFTs u, y (M periods, n lines) at lines omega (rad/s).

    Returns None when there are fewer than 2 periods or 3 lines, or the fit fails.
    """
    u = np.asarray(u, dtype=complex)
    y = np.asarray(y, dtype=complex)
    m, n = u.shape
    if m < 2 or n < 3:
        return None
    ub, yb = u.mean(axis=0), y.mean(axis=0)
    du, dy = u - ub, y - yb
    s2u = _pooled(np.sum(np.abs(du) ** 2, axis=0) / (m - 1), pool_half_width)
    s2y = _pooled(np.sum(np.abs(dy) ** 2, axis=0) / (m - 1), pool_half_width)
    syu_re = _pooled(np.sum(dy * du.conj(), axis=0).real / (m - 1), pool_half_width)
    syu_im = _pooled(np.sum(dy * du.conj(), axis=0).imag / (m - 1), pool_half_width)
    syu = syu_re + 1j * syu_im
    w = np.asarray(omega_radps, dtype=float)

    def model(theta: np.ndarray) -> np.ndarray:
        wn = math.exp(theta[0])
        return sdof_zoh_response(wn, theta[1], theta[2], w, dt_s)

    def residuals(theta: np.ndarray) -> np.ndarray:
        g = model(theta)
        var = (s2y - 2.0 * (syu * g.conj()).real + np.abs(g) ** 2 * s2u) / m
        r = (yb - g * ub) / np.sqrt(np.maximum(var, 1e-300))
        return np.concatenate([r.real, r.imag])

    # start: the gain by linear least squares for each of a few (wn, zeta) guesses
    best = None
    for wn0 in wn_guess_radps * np.array([0.97, 1.0, 1.03]):
        for z0 in (0.005, 0.03):
            g1 = sdof_zoh_response(wn0, z0, 1.0, w, dt_s) * ub
            c0 = float(np.real(np.vdot(g1, yb)) / max(np.vdot(g1, g1).real, 1e-300))
            th0 = np.array([math.log(wn0), z0, c0])
            cost = float(np.sum(residuals(th0) ** 2))
            if best is None or cost < best[0]:
                best = (cost, th0)
    assert best is not None
    lo = np.array([math.log(wn_guess_radps / 1.3), -0.2, -np.inf])
    hi = np.array([math.log(wn_guess_radps * 1.3), 0.6, np.inf])
    try:
        sol = optimize.least_squares(
            residuals,
            np.clip(best[1], lo + 1e-9, hi - 1e-9),
            bounds=(lo, hi),
            method="trf",
            x_scale=np.array([0.01, 0.01, abs(best[1][2]) + 1e-12]),
        )
    except (ValueError, np.linalg.LinAlgError):
        return None
    if not sol.success or not np.all(np.isfinite(sol.x)):
        return None
    theta = sol.x
    dof = max(1, 2 * n - 3)
    chi2 = float(np.sum(sol.fun**2)) / dof
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * max(1.0, chi2)
    except np.linalg.LinAlgError:
        return None
    wn = math.exp(theta[0])
    f_hz = wn / (2.0 * math.pi)
    # (ln wn, zeta, c) -> (f, zeta, c): df = f d(ln wn)
    jac = np.diag([f_hz, 1.0, 1.0])
    cov_f = jac @ cov @ jac
    f_std = wn * math.sqrt(max(cov[0, 0], 0.0)) / (2.0 * math.pi)
    return ModeFit(
        frequency_hz=f_hz,
        damping_ratio=float(theta[1]),
        gain=float(theta[2]),
        frequency_std_hz=f_std,
        damping_ratio_std=math.sqrt(max(cov[1, 1], 0.0)),
        gain_std=math.sqrt(max(cov[2, 2], 0.0)),
        chi2=chi2,
        n_lines=n,
        n_periods=m,
        covariance=cov_f,
    )


# ----------------------------------------------------------------------------------------------
# closing the identified open loop with the tendons' laws
# ----------------------------------------------------------------------------------------------
def closed_loop_matrix(
    modes: Mapping[str, tuple[float, float, float]],
    laws: Mapping[str, TendonLaw],
    cables: Sequence[str],
) -> np.ndarray:
    """State matrix of the identified deck closed with each cable's law (continuous time).

    modes: {"bending"|"torsion": (wn rad/s, zeta, gain c)} with y_m'' + 2 zeta wn y_m' +
    wn^2 y_m = c u_m for the modal output y_m and input u_m (modal_weights). The anchorage
    output of cable i is y_b + sign_i y_t (the inverse of the modal means); the rams' inputs
    are u = W S. States: [y_m, y_m'] per mode, then one ram state S_i per active tendon:
    S_i' = -R1 S_i + R1 R0 L[nu_i], nu_i = -(anchorage output i), L = d^k/dt^k from the
    modal equations (the ram enters the acceleration, so an acceleration law is a state
    equation in S, not an algebraic loop).
    """
    wts = modal_weights(cables)  # (2, n)
    kinds = [k for k in MODES if k in modes]
    nm = len(kinds)
    n_c = len(cables)
    # anchorage outputs from modal outputs: y_i = sum_m out[i, m] y_m
    out = np.zeros((n_c, nm))
    for j, kind in enumerate(kinds):
        row = MODES.index(kind)
        out[:, j] = wts[row] * n_c  # 1 for bending, +-1 for torsion
    active = [i for i, c in enumerate(cables) if laws.get(c) is not None and laws[c].active]
    na = len(active)
    nx = 2 * nm + na
    a = np.zeros((nx, nx))
    # modal equations: rows of displacement / velocity / acceleration of y_m in terms of x
    disp = np.zeros((nm, nx))
    vel = np.zeros((nm, nx))
    acc = np.zeros((nm, nx))
    for j, kind in enumerate(kinds):
        wn, zeta, c = modes[kind]
        disp[j, 2 * j] = 1.0
        vel[j, 2 * j + 1] = 1.0
        acc[j, 2 * j] = -wn * wn
        acc[j, 2 * j + 1] = -2.0 * zeta * wn
        row = MODES.index(kind)
        for q, i in enumerate(active):
            acc[j, 2 * nm + q] += c * wts[row, i]
        a[2 * j, 2 * j + 1] = 1.0
        a[2 * j + 1] = acc[j]
    deriv = (disp, vel, acc)
    for q, i in enumerate(active):
        law = laws[cables[i]]
        l_nu = -(out[i] @ deriv[law.order])  # L[nu_i] as a row over x
        a[2 * nm + q] = law.r1_per_s * law.r0 * l_nu
        a[2 * nm + q, 2 * nm + q] -= law.r1_per_s
    return a


def closed_loop_poles(
    modes: Mapping[str, tuple[float, float, float]],
    laws: Mapping[str, TendonLaw],
    cables: Sequence[str],
) -> np.ndarray:
    """Eigenvalues (rad/s) of `closed_loop_matrix`, sorted by decreasing real part."""
    ev = np.linalg.eigvals(closed_loop_matrix(modes, laws, cables))
    return ev[np.argsort(-ev.real)]


@dataclass(frozen=True)
class Margins:
    """Flutter margins of a set of poles (see bridge_monitor.margins)."""

    zw_margin: float
    hurwitz_margin: float
    polynomial: np.ndarray


def margins_of_poles(poles: np.ndarray) -> Margins:
    """ZW margin of the two least-damped complex pairs (their pair for ZW) and the normalized
    last Hurwitz determinant of the polynomial of all the poles."""
    p = np.asarray(poles, dtype=complex)
    coeffs = np.real(np.poly(p))
    hur = margins.normalized_last_hurwitz(coeffs)
    upper = p[p.imag > 1e-9]
    if upper.size >= 2:
        pair = upper[np.argsort(-upper.real)][:2]
        pair = pair[np.argsort(np.abs(pair))]
        zw = margins.zw_margin_from_poles(pair[0], pair[1])
    elif upper.size == 1:
        zw = float(-upper[0].real)  # one oscillatory mode: its decay rate (1/s) stands in
    else:
        zw = float(-np.max(p.real))
    return Margins(float(zw), float(hur), coeffs)


# ----------------------------------------------------------------------------------------------
# streaming identifier over the monitor's window
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DitherSpec:
    """The tendons' dither as the monitor learns it (bridge_msgs/TendonLaw; SI units): per
    pattern a resonance band and a gain band, each with its RMS (0 = off)."""

    period_s: float
    bending_rms_m: float
    torsion_rms_m: float
    bending_band_hz: tuple[float, float]
    torsion_band_hz: tuple[float, float]
    bending_gain_rms_m: float = 0.0
    torsion_gain_rms_m: float = 0.0
    bending_gain_band_hz: tuple[float, float] = (0.0, 0.0)
    torsion_gain_band_hz: tuple[float, float] = (0.0, 0.0)

    def lines_hz(self, mode: str) -> np.ndarray:
        """Frequencies (Hz) of the lines of one mode's multisine, both bands, ascending (empty
        when it is off)."""
        if self.period_s <= 0.0:
            return np.zeros(0)
        k: list[np.ndarray] = []
        for suffix in ("", "_gain"):
            if getattr(self, f"{mode}{suffix}_rms_m") > 0.0:
                k.append(band_lines(self.period_s, getattr(self, f"{mode}{suffix}_band_hz")))
        if not k:
            return np.zeros(0)
        result: np.ndarray = np.unique(np.concatenate(k)) / self.period_s
        return result


@dataclass(frozen=True)
class OpenLoopResult:
    """What one update found: the open-loop modes and why a mode is missing."""

    modes: dict[str, ModeFit]
    reason: str  # "ok" or why a mode is missing
    n_periods: int


class ClosedLoopIdentifier:
    """Open-loop modes from the rams (inputs) and the anchorage displacements (outputs).

    add(t_s, rams_m, anchorage_m) takes the four rams' commanded displacements (m, the value
    held from t_s on) and the four anchorage displacements (m, up) of one sample stamp, in
    CABLES order; update() fits each dithered mode over the newest whole periods of the
    window (see the module docstring).
    """

    def __init__(
        self,
        cables: Sequence[str],
        fs_hz: float,
        window_s: float,
        expected_hz: Mapping[str, float],
        batch: int = 200,
    ) -> None:
        self.cables = tuple(cables)
        self.weights = modal_weights(self.cables)
        self.fs_hz = float(fs_hz)
        self.window_s = float(window_s)
        self.expected_hz = dict(expected_hz)
        self.batch = int(batch)
        self.spec: DitherSpec | None = None
        self._dft: dict[str, PeriodDFT] = {}
        self._t: list[float] = []
        self._x: list[np.ndarray] = []
        self._cached: tuple[tuple[Any, ...], OpenLoopResult] | None = None

    def set_dither(self, spec: DitherSpec | None) -> None:
        """Use this dither's lines from now on (a change restarts the periods)."""
        if spec == self.spec:
            return
        self.spec = spec
        self._cached = None
        self._dft = {}
        self._t, self._x = [], []
        if spec is None:
            return
        n_periods = int(math.floor(self.window_s / spec.period_s + 1e-9))
        for mode in MODES:
            f = spec.lines_hz(mode)
            if f.size:
                self._dft[mode] = PeriodDFT(f, spec.period_s, self.fs_hz, 2, n_periods)

    def add(self, t_s: float, rams_m: Sequence[float], anchorage_m: Sequence[float]) -> None:
        """One sample stamp's rams and anchorage displacements (m), CABLES order."""
        if not self._dft:
            return
        u = self.weights @ np.asarray(rams_m, dtype=float)
        y = self.weights @ np.asarray(anchorage_m, dtype=float)
        self._t.append(t_s)
        self._x.append(np.concatenate([u, y]))
        if len(self._t) >= self.batch:
            self._flush()

    def add_many(self, t_s: np.ndarray, rams_m: np.ndarray, anchorage_m: np.ndarray) -> None:
        """Many sample stamps at once: times (n,), rams and anchorages (n, 4), CABLES order."""
        if not self._dft:
            return
        self._flush()
        u = np.asarray(rams_m, dtype=float) @ self.weights.T
        y = np.asarray(anchorage_m, dtype=float) @ self.weights.T
        for j, mode in enumerate(MODES):
            if mode in self._dft:
                self._dft[mode].add(
                    np.asarray(t_s, dtype=float), np.column_stack([u[:, j], y[:, j]])
                )

    def _flush(self) -> None:
        if not self._t:
            return
        t = np.array(self._t)
        x = np.array(self._x)
        for j, mode in enumerate(MODES):
            if mode in self._dft:
                self._dft[mode].add(t, x[:, [j, 2 + j]])
        self._t, self._x = [], []

    @property
    def n_periods(self) -> int:
        """Complete periods held (the fewest over the dithered modes)."""
        return min((len(d.periods) for d in self._dft.values()), default=0)

    def fit_request(self) -> tuple[tuple[Any, ...], PeriodFitInputs | OpenLoopResult]:
        """The key of the whole periods held and what fitting them takes (fit_periods), or the
        result itself where it is known (no dither; the periods' fit is cached)."""
        if self.spec is None or not self._dft:
            return ("no dither",), OpenLoopResult({}, "no dither on the tendons' commands", 0)
        self._flush()
        # the fit depends only on the whole periods held: refit when a new one is complete
        key = tuple(
            (m, d.periods[-1][0] if d.periods else None, len(d.periods))
            for m, d in self._dft.items()
        )
        if self._cached is not None and self._cached[0] == key:
            return key, self._cached[1]
        modes = tuple(
            (
                mode,
                np.array([p[1] for p in dft.periods]) if len(dft.periods) >= MIN_PERIODS else None,
                len(dft.periods),
                dft.w,
                self.expected_hz[mode],
            )
            for mode, dft in self._dft.items()
        )
        return key, PeriodFitInputs(modes, 1.0 / self.fs_hz, self.n_periods)

    def remember(self, key: tuple[Any, ...], result: OpenLoopResult) -> None:
        """Cache the fit of the periods that `key` (fit_request's) names."""
        self._cached = (key, result)

    def update(self) -> OpenLoopResult:
        """Fit every dithered mode over the periods held."""
        key, req = self.fit_request()
        if isinstance(req, OpenLoopResult):
            return req
        result = fit_periods(req)
        self.remember(key, result)
        return result


@dataclass(frozen=True)
class PeriodFitInputs:
    """What fitting the periods held takes, as plain values (a worker process can take it):
    per dithered mode (name, per-period DFT blocks (M, 2, lines) or None, M, line angular
    frequencies rad/s, expected frequency Hz), the sample interval (s), the periods held."""

    modes: tuple[tuple[str, np.ndarray | None, int, np.ndarray, float], ...]
    dt_s: float
    n_periods: int


def fit_periods(inputs: PeriodFitInputs) -> OpenLoopResult:
    """Fit every dithered mode of `inputs` (ClosedLoopIdentifier.fit_request): a pure function
    of its argument, so that it gives the same result wherever it runs."""
    fits: dict[str, ModeFit] = {}
    missing: list[str] = []
    for mode, blocks, n, w, expected_hz in inputs.modes:
        if blocks is None or n < MIN_PERIODS:
            missing.append(f"{mode}: {n} of {MIN_PERIODS} dither periods")
            continue
        fit = fit_mode(blocks[:, 0], blocks[:, 1], w, inputs.dt_s, 2.0 * math.pi * expected_hz)
        if fit is None or not _inside(fit, expected_hz):
            missing.append(f"{mode}: no fit")
            continue
        fits[mode] = fit
    reason = "ok" if not missing else "; ".join(missing)
    return OpenLoopResult(fits, reason, inputs.n_periods)


def _inside(fit: ModeFit, expected_hz: float) -> bool:
    """The fit did not stop on a bound of fit_mode's search box (a failed fit)."""
    r = fit.frequency_hz / expected_hz
    return 1 / 1.3 + 1e-6 < r < 1.3 - 1e-6 and -0.2 + 1e-6 < fit.damping_ratio < 0.6 - 1e-6


# ----------------------------------------------------------------------------------------------
# the flutter speed with control on, from the open-loop trend
# ----------------------------------------------------------------------------------------------
def closed_loop_flutter_speed(
    modes_at: Mapping[str, tuple[float, float, float]],
    torsion_line: tuple[float, float],
    laws: Mapping[str, TendonLaw],
    cables: Sequence[str],
    u_from_mps: float,
    u_to_mps: float,
    n_grid: int = 200,
) -> float | None:
    """Lowest wind in [u_from, u_to] (m/s) at which the closed loop is unstable, or None.

    modes_at: the identified open-loop modes {mode: (wn rad/s, zeta, gain)}; torsion_line:
    (a 1/s, b 1/m) of the open-loop torsional decay rate beta(U) = a + b U (the prediction's
    trend). The torsion mode's damping follows the trend (zeta = beta / wn); the bending mode
    and the gains stay as identified. Bisection refines the first unstable grid point.
    """
    a, b = torsion_line
    wn_t = modes_at["torsion"][0]

    def unstable(u: float) -> bool:
        m = dict(modes_at)
        m["torsion"] = (wn_t, (a + b * u) / wn_t, modes_at["torsion"][2])
        return bool(np.max(closed_loop_poles(m, laws, cables).real) > 0.0)

    grid = np.linspace(u_from_mps, u_to_mps, n_grid)
    prev = None
    for u in grid:
        if unstable(float(u)):
            if prev is None:
                return float(u)
            lo, hi = prev, float(u)
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
            return hi
        prev = float(u)
    return None


def law_from_fields(f: Mapping[str, Any]) -> tuple[TendonLaw, DitherSpec | None]:
    """(TendonLaw, DitherSpec or None) from the fields of a bridge_msgs/TendonLaw (a mapping
    or a message read with getattr; see `law_fields`)."""
    law = TendonLaw(str(f["sensor"]), float(f["r1_per_s"]), float(f["r0"]))
    rms = {k: float(f[f"dither_{k}_rms_m"]) for k in DITHER_BANDS}
    if all(v <= 0.0 for v in rms.values()):
        return law, None

    def band(k: str) -> tuple[float, float]:
        lo, hi = (float(x) for x in f[f"dither_{k}_band_hz"])
        return (lo, hi)

    spec = DitherSpec(
        float(f["dither_period_s"]),
        rms["bending"],
        rms["torsion"],
        band("bending"),
        band("torsion"),
        rms["bending_gain"],
        rms["torsion_gain"],
        band("bending_gain"),
        band("torsion_gain"),
    )
    return law, spec


#: The dither's bands as named in bridge_msgs/TendonLaw (dither_<band>_rms_m, _band_hz).
DITHER_BANDS = ("bending", "torsion", "bending_gain", "torsion_gain")

#: The fields of bridge_msgs/TendonLaw that `law_from_fields` reads.
LAW_FIELDS = (
    "sensor",
    "r1_per_s",
    "r0",
    "dither_period_s",
    *(f"dither_{k}_rms_m" for k in DITHER_BANDS),
    *(f"dither_{k}_band_hz" for k in DITHER_BANDS),
)


def law_fields(msg: object) -> dict[str, Any]:
    """The LAW_FIELDS of a TendonLaw message as a dict."""
    return {k: getattr(msg, k) for k in LAW_FIELDS}


def law_from_tendon_config(cfg: TendonConfig) -> tuple[TendonLaw, DitherSpec | None]:
    """The law and dither of a tendon's configuration (in-process runs)."""
    return law_from_fields(tendon_law_fields(cfg, *cfg.gains()))
