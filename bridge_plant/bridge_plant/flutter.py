"""Stability of the mode-1 deck with and without active tendons (thesis chapter IV, eqs 36-60).

The characteristic polynomial is BUILT BY POLYNOMIAL MULTIPLICATION from eqs 40-44:

    Q11 (R1+s) = (s^2 + (2Jg wg - H1) s + wg^2)(s + R1) + Gamma_g R1 R0i L_i(s)
    Q22 (R1+s) = (s^2 + (2Jf wf - A2) s + wf^2 - A3)(s + R1) + Gamma_f R1 R0i L_i(s)
    Q12 = -(H2 s + H3),  Q21 = -A1 s
    D(s) (R1+s)^2 = [Q11 (R1+s)] [Q22 (R1+s)] - Q12 Q21 (R1+s)^2        (degree 6)

with the servo R1 R0i L_i(s)/(R1+s) taken from bridge_controller.servo.servo_polynomials;
without control D(s) = Q11 Q22 - Q12 Q21 has degree 4 (eq 57). `printed_coefficients` gives
eqs 47-51 as printed, for the test that compares them with the product.

Gains: eq 134 as printed, eps = R1/w_f and tau = R0i w_f^2 for every sensor
(bridge_controller.servo.gains_from_nondimensional).

Flutter (chapter IV steps i-iv): start from a flutter frequency w* between w_g and w_f; at that
w*, find the lowest wind at which a pair of roots crosses the imaginary axis (the last Hurwitz
determinant T_{n-1} vanishes, eq 55); take the crossing root's imaginary part as the new w*;
repeat until both converge. The reduced velocity of the result tells whether it lies within
the flutter-derivative data (Ur <= 10 for the thesis); beyond that it is flagged.

Plain module: no ROS import.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, overload

import numpy as np
from scipy import optimize

from bridge_controller.servo import Gain, gains_from_nondimensional, servo_polynomials
from bridge_plant.aero import aero_coefficient_arrays
from bridge_plant.bridge import Bridge

SENSORS: tuple[str, ...] = ("none", "displacement", "velocity", "acceleration")


def check_sensor(sensor: str) -> str:
    """Return sensor if valid, else raise ValueError naming the valid choices."""
    if sensor not in SENSORS:
        raise ValueError(f"unknown sensor {sensor!r}: expected one of {', '.join(SENSORS)}")
    return sensor


@overload
def servo_gains(bridge: Bridge, sensor: str, eps: float, tau: float) -> tuple[float, float]: ...
@overload
def servo_gains(
    bridge: Bridge, sensor: str, eps: np.ndarray, tau: np.ndarray
) -> tuple[np.ndarray, np.ndarray]: ...
def servo_gains(
    bridge: Bridge, sensor: str, eps: Gain, tau: Gain
) -> tuple[Gain, Gain] | tuple[float, float]:
    """(R1 in 1/s, R0i) from (eps, tau) by eq 134, elementwise for arrays; (0.0, 0.0) for
    sensor 'none' (floats: the array callers all have a sensor)."""
    if check_sensor(sensor) == "none":
        return 0.0, 0.0
    return gains_from_nondimensional(eps, tau, bridge.omega_f_radps)


# ---- batched polynomial algebra (rows = cases, columns = coefficients, highest power first) --
def _pmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    n, p = a.shape
    q = b.shape[1]
    out = np.zeros((n, p + q - 1), dtype=np.result_type(a, b))
    for j in range(q):
        out[:, j : j + p] += a * b[:, j : j + 1]
    return out


def _padd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    n = max(a.shape[1], b.shape[1])
    out = np.zeros((a.shape[0], n), dtype=np.result_type(a, b))
    out[:, n - a.shape[1] :] += a
    out[:, n - b.shape[1] :] += b
    return out


def _const(c: float | np.ndarray, rows: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(c, dtype=float), (rows,)).reshape(rows, 1)


def _char_poly_batch(
    bridge: Bridge,
    u: float | np.ndarray,
    omega_star: float | np.ndarray,
    sensor: str,
    eps: float | np.ndarray,
    tau: float | np.ndarray,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Coefficient rows (N, 5 or 7), monic, for winds u; and the aero arrays used.

    u (m/s), omega_star (rad/s), eps and tau broadcast together to N rows (one gain pair and
    one w* per row, as the batched design search needs; scalars for one law over many winds).
    """
    u_b, w_b, e_b, t_b = np.broadcast_arrays(
        np.atleast_1d(np.asarray(u, dtype=float)),
        np.asarray(omega_star, dtype=float),
        np.asarray(eps, dtype=float),
        np.asarray(tau, dtype=float),
    )
    ae = aero_coefficient_arrays(bridge, u_b.ravel(), w_b.ravel())
    n = ae["H1"].size
    one = np.ones((n, 1))
    cg = 2.0 * bridge.zeta_g * bridge.omega_g_radps - ae["H1"]
    cf = 2.0 * bridge.zeta_f * bridge.omega_f_radps - ae["A2"]
    kg = np.full(n, bridge.omega_g_radps**2)
    kf = bridge.omega_f_radps**2 - ae["A3"]
    pg = np.column_stack([one[:, 0], cg, kg])
    pf = np.column_stack([one[:, 0], cf, kf])
    q12 = np.column_stack([-ae["H2"], -ae["H3"]])
    q21 = np.column_stack([-ae["A1"], np.zeros(n)])
    if sensor == "none":
        return _padd(_pmul(pg, pf), -_pmul(q12, q21)), ae
    r1, r0 = servo_gains(bridge, sensor, e_b.ravel(), t_b.ravel())
    num_b, den_b = servo_polynomials(r1, r0, sensor)
    q11d = _padd(_pmul(pg, den_b), bridge.gamma_g * num_b)
    q22d = _padd(_pmul(pf, den_b), bridge.gamma_f * num_b)
    coupling = _pmul(_pmul(q12, q21), _pmul(den_b, den_b))
    return _padd(_pmul(q11d, q22d), -coupling), ae


def characteristic_polynomial(
    bridge: Bridge,
    u_mps: float,
    sensor: str = "none",
    eps: float = 0.0,
    tau: float = 0.0,
    omega_star_radps: float | None = None,
) -> np.ndarray:
    """Monic coefficients [1, a1, ..., an] (highest first) of D(s) (R1+s)^2 (n = 6) or D(s).

    u_mps: mean deck-height wind; omega_star_radps: w* of eq 35 (default w_f). Units of a_k:
    (rad/s)^k.
    """
    check_sensor(sensor)
    w = bridge.omega_f_radps if omega_star_radps is None else omega_star_radps
    coeffs, _ = _char_poly_batch(bridge, np.array([u_mps], float), w, sensor, eps, tau)
    result: np.ndarray = coeffs[0]
    return result


def poles(
    bridge: Bridge,
    u_mps: float,
    sensor: str = "none",
    eps: float = 0.0,
    tau: float = 0.0,
    omega_star_radps: float | None = None,
) -> np.ndarray:
    """Roots (rad/s, complex) of the characteristic polynomial, w* = w_f by default.

    Sorted by decreasing imaginary part then real part. For the response and the
    simulation w* = w_f (thesis eqs 5, 35, 56); pass omega_star_radps for a flutter state.
    """
    r = np.roots(characteristic_polynomial(bridge, u_mps, sensor, eps, tau, omega_star_radps))
    return r[np.lexsort((r.real, -r.imag))]


def modal_frequency_damping(roots: np.ndarray) -> list[tuple[float, float]]:
    """(natural frequency |s| in rad/s, damping ratio -Re s/|s|) of roots with Im s > 0."""
    out = []
    for s in roots:
        if s.imag > 0:
            wn = abs(s)
            out.append((float(wn), float(-s.real / wn)))
    return sorted(out)


def hurwitz_determinants(coeffs: np.ndarray) -> np.ndarray:
    """Hurwitz test functions T_1..T_{n-1} (eqs 53-54, 59-60) of a monic degree-n polynomial.

    coeffs = [1, a1, ..., an]. The Hurwitz matrix has H[i, j] = a_{2(j+1)-(i+1)} (a0 = 1,
    a_k = 0 outside 0..n); T_k is its k-th leading principal minor.
    """
    c = np.asarray(coeffs, dtype=float)
    c = c / c[0]
    n = c.size - 1

    def a(k: int) -> float:
        return float(c[k]) if 0 <= k <= n else 0.0

    h = np.array([[a(2 * (j + 1) - (i + 1)) for j in range(n)] for i in range(n)])
    return np.array([np.linalg.det(h[:k, :k]) for k in range(1, n)])


def routh_hurwitz_stable(coeffs: np.ndarray) -> bool:
    """True when all a_k > 0 (eqs 52, 58) and all T_k > 0 (eqs 53, 59)."""
    c = np.asarray(coeffs, dtype=float)
    c = c / c[0]
    return bool(np.all(c[1:] > 0) and np.all(hurwitz_determinants(c) > 0))


def rho_coefficients(
    bridge: Bridge, H1: float, H2: float, H3: float, A1: float, A2: float, A3: float
) -> tuple[float, float, float, float]:
    """rho_1..rho_4 of eq 50 (as printed; the uncontrolled polynomial of eq 57)."""
    cg = 2 * bridge.zeta_g * bridge.omega_g_radps - H1
    cf = 2 * bridge.zeta_f * bridge.omega_f_radps - A2
    wg2 = bridge.omega_g_radps**2
    kf = bridge.omega_f_radps**2 - A3
    return (
        cf + cg,
        kf + wg2 + cg * cf - A1 * H2,
        cg * kf + cf * wg2 - A1 * H3,
        wg2 * kf,
    )


def printed_coefficients(
    bridge: Bridge,
    u_mps: float,
    sensor: str,
    eps: float,
    tau: float,
    omega_star_radps: float | None = None,
) -> np.ndarray:
    """[1, a1..a6] from eqs 47-51 AS PRINTED (as the OCR reads), for comparison in tests.

    Acceleration a3 is printed R1(2 rho2 + R1 + D23) (no rho1 after R1, unlike a4's
    R1(2 rho3 + R1 rho2 + D33)); it is kept as printed here.
    """
    w = bridge.omega_f_radps if omega_star_radps is None else omega_star_radps
    ae = aero_coefficient_arrays(bridge, np.array([u_mps]), w)
    H1, H2, H3, A1, A2, A3 = (float(ae[k][0]) for k in ("H1", "H2", "H3", "A1", "A2", "A3"))
    p1, p2, p3, p4 = rho_coefficients(bridge, H1, H2, H3, A1, A2, A3)
    r1, r0 = servo_gains(bridge, sensor, eps, tau)
    gg, gf = bridge.gamma_g, bridge.gamma_f
    cg = 2 * bridge.zeta_g * bridge.omega_g_radps - H1
    cf = 2 * bridge.zeta_f * bridge.omega_f_radps - A2
    d1 = (gg + gf) * r1 * r0
    d2 = (gg * cf + gf * cg) * r1 * r0
    d3 = (gg * (bridge.omega_f_radps**2 - A3) + gf * bridge.omega_g_radps**2) * r1 * r0
    d4 = gg * gf * r1**2 * r0**2
    if sensor == "acceleration":  # eq 47
        a = [
            p1 + 2 * r1 + d1,
            p2 + r1 * (2 * p1 + r1 + d1) + d2 + d4,
            p3 + r1 * (2 * p2 + r1 + d2) + d3,
            p4 + r1 * (2 * p3 + r1 * p2 + d3),
            r1 * (2 * p4 + r1 * p3),
            r1**2 * p4,
        ]
    elif sensor == "velocity":  # eq 48
        a = [
            p1 + 2 * r1,
            p2 + d1 + r1 * (2 * p1 + r1),
            p3 + d2 + r1 * (2 * p2 + r1 * p1 + d1),
            p4 + d3 + d4 + r1 * (2 * p3 + r1 * p2 + d2),
            r1 * (2 * p4 + r1 * p3 + d3),
            r1**2 * p4,
        ]
    elif sensor == "displacement":  # eq 49
        a = [
            p1 + 2 * r1,
            p2 + r1 * (2 * p1 + r1),
            p3 + d1 + r1 * (2 * p2 + r1 * p1),
            p4 + d2 + r1 * (2 * p3 + r1 * p2 + d1),
            d3 + r1 * (2 * p4 + r1 * p3 + d2),
            d4 + r1 * (r1 * p4 + d3),
        ]
    else:  # eq 57
        a = [p1, p2, p3, p4]
    return np.array([1.0, *a])


def companion_roots(coeffs: np.ndarray) -> np.ndarray:
    """Roots (N, n), complex, of each coefficient row (N, n+1): batched companion eigenvalues."""
    c = np.atleast_2d(np.asarray(coeffs, dtype=float))
    c = c / c[:, :1]
    n = c.shape[1] - 1
    comp = np.zeros((c.shape[0], n, n))
    comp[:, 0, :] = -c[:, 1:]
    comp[:, np.arange(1, n), np.arange(0, n - 1)] = 1.0
    return np.linalg.eigvals(comp)


def spectral_abscissa(coeffs: np.ndarray) -> np.ndarray:
    """max Re(root) for each coefficient row (N, n+1): via batched companion eigenvalues."""
    result: np.ndarray = companion_roots(coeffs).real.max(axis=1)
    return result


@dataclass
class FlutterResult:
    """Outcome of the chapter-IV iteration.

    flutter_speed_mps is None when no crossing exists up to u_max_mps (a lower bound then);
    0.0 when the bridge is unstable already without wind (gains outside eq 135).
    """

    sensor: str
    eps: float
    tau: float
    flutter_speed_mps: float | None
    flutter_frequency_radps: float | None
    reduced_velocity: float | None
    within_data: bool
    converged: bool
    iterations: int
    stable_without_wind: bool
    u_max_mps: float
    message: str
    history: list[tuple[float, float]] = field(default_factory=list)  # (w*, u_f) per step

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (keys as in the CLI)."""
        d = asdict(self)
        d["history"] = [list(h) for h in self.history]
        return d


def _first_crossing(
    bridge: Bridge,
    w_star: float,
    sensor: str,
    eps: float,
    tau: float,
    u_max: float,
    n_scan: int,
) -> float | None:
    """Lowest u in (0, u_max] where the spectral abscissa turns positive at fixed w*."""
    us = np.linspace(0.0, u_max, n_scan + 1)
    coeffs, _ = _char_poly_batch(bridge, us, w_star, sensor, eps, tau)
    ab = spectral_abscissa(coeffs)
    if ab[0] >= 0.0:
        return 0.0
    idx = np.nonzero(ab >= 0.0)[0]
    if idx.size == 0:
        return None
    k = int(idx[0])

    def f(u: float) -> float:
        c, _ = _char_poly_batch(bridge, np.array([u]), w_star, sensor, eps, tau)
        return float(spectral_abscissa(c)[0])

    return float(optimize.brentq(f, us[k - 1], us[k], xtol=1e-9, rtol=1e-12))


def _crossing_frequency(
    bridge: Bridge, u: float, w_star: float, sensor: str, eps: float, tau: float
) -> float:
    """|Im| of the root with the largest real part at (u, w*), rad/s."""
    r = np.roots(characteristic_polynomial(bridge, u, sensor, eps, tau, w_star))
    return float(abs(r[np.argmax(r.real)].imag))


def flutter(
    bridge: Bridge,
    sensor: str = "none",
    eps: float = 0.0,
    tau: float = 0.0,
    u_max_mps: float = 300.0,
    omega_start_radps: float | None = None,
    tol: float = 1e-7,
    max_iter: int = 40,
    n_scan: int = 300,
) -> FlutterResult:
    """Flutter speed (m/s) and frequency (rad/s) by the thesis's iteration (chapter IV i-iv).

    Step i: w* starts between w_g and w_f (their mean unless omega_start_radps is given);
    ii: u_f = lowest wind where a root pair crosses the imaginary axis at that w*; iii: w* =
    the crossing root's imaginary part; iv: repeat until |du| and |dw*| relative < tol.
    The scan to bracket the crossing uses n_scan points up to u_max_mps.
    """
    check_sensor(sensor)
    if sensor == "none" or eps == 0.0:  # eps = 0: no servo bandwidth = no control (ch. VII)
        sensor, eps, tau = "none", 0.0, 0.0
    w = (
        0.5 * (bridge.omega_g_radps + bridge.omega_f_radps)
        if omega_start_radps is None
        else float(omega_start_radps)
    )
    ur_max = bridge.flutter_derivatives.ur_max
    zero_wind = (
        spectral_abscissa(_char_poly_batch(bridge, np.array([0.0]), w, sensor, eps, tau)[0])[0]
        < 0.0
    )
    if not zero_wind:
        return FlutterResult(
            sensor,
            eps,
            tau,
            0.0,
            None,
            0.0,
            True,
            True,
            0,
            False,
            u_max_mps,
            "unstable without wind: gains outside the stable region (eq 135)",
        )
    history: list[tuple[float, float]] = []
    u_prev = math.nan
    converged = False
    for _it in range(1, max_iter + 1):
        u_f = _first_crossing(bridge, w, sensor, eps, tau, u_max_mps, n_scan)
        if u_f is None:
            history.append((w, math.nan))
            u_data = ur_max * bridge.width_m * w / (2 * math.pi)
            return FlutterResult(
                sensor,
                eps,
                tau,
                None,
                None,
                None,
                False,
                False,
                _it,
                True,
                u_max_mps,
                f"no flutter up to {u_max_mps:g} m/s at w* = {w:.4f} rad/s (the derivative "
                f"data end at Ur = {ur_max:g}, u = {u_data:.1f} m/s; above that they are "
                "extrapolated)",
                history,
            )
        w_new = _crossing_frequency(bridge, u_f, w, sensor, eps, tau)
        history.append((w, u_f))
        if w_new <= 0.0:
            return FlutterResult(
                sensor,
                eps,
                tau,
                u_f,
                0.0,
                math.inf,
                False,
                False,
                _it,
                True,
                u_max_mps,
                "divergence (real root crossing), not flutter",
                history,
            )
        done = abs(w_new - w) <= tol * w and (
            math.isfinite(u_prev) and abs(u_f - u_prev) <= tol * max(u_f, 1.0)
        )
        u_prev, w = u_f, w_new
        if done:
            converged = True
            break
    ur = 2.0 * math.pi * u_prev / (bridge.width_m * w)
    within = bool(bridge.flutter_derivatives.ur_min <= ur <= ur_max)
    msg = "converged" if converged else f"not converged after {max_iter} iterations"
    if not within:
        msg += f"; beyond the data (Ur = {ur:.3f} > {ur_max:g})"
    return FlutterResult(
        sensor,
        eps,
        tau,
        u_prev,
        w,
        ur,
        within,
        converged,
        len(history),
        True,
        u_max_mps,
        msg,
        history,
    )


def stability_map(
    bridge: Bridge,
    sensor: str,
    eps_values: np.ndarray,
    tau_values: np.ndarray,
    u_mps: float = 0.0,
    omega_star_radps: float | None = None,
) -> np.ndarray:
    """Boolean grid [len(eps), len(tau)]: True where all roots have Re < 0 at wind u (eq 135)."""
    check_sensor(sensor)
    out = np.zeros((len(eps_values), len(tau_values)), dtype=bool)
    w = bridge.omega_f_radps if omega_star_radps is None else omega_star_radps
    for i, e in enumerate(eps_values):
        for j, t in enumerate(tau_values):
            sens = "none" if float(e) == 0.0 else sensor
            c, _ = _char_poly_batch(bridge, np.array([u_mps]), w, sens, float(e), float(t))
            out[i, j] = spectral_abscissa(c)[0] < 0.0
    return out


# ---- batched stability and flutter (the design search) ---------------------------------------
def routh_stable_batch(coeffs: np.ndarray) -> np.ndarray:
    """Strict stability (all roots Re < 0) of each coefficient row (M, n+1), by Routh's array.

    Elementwise over the rows (no eigenvalues): True when every a_k > 0 (eqs 52, 58) and every
    entry of the first column of the Routh array is > 0, i.e. every Hurwitz determinant
    T_k > 0 (eqs 53, 59; the first column is T_k / T_(k-1)). A zero entry (a root on the
    imaginary axis) counts as not stable, as spectral_abscissa >= 0 does in `flutter`.
    """
    c = np.atleast_2d(np.asarray(coeffs, dtype=float))
    c = c / c[:, :1]
    n = c.shape[1] - 1
    width = n // 2 + 1
    prev = np.zeros((c.shape[0], width))
    cur = np.zeros((c.shape[0], width))
    prev[:, : c[:, 0::2].shape[1]] = c[:, 0::2]
    cur[:, : c[:, 1::2].shape[1]] = c[:, 1::2]
    ok = np.all(c[:, 1:] > 0.0, axis=1)
    for _ in range(n - 1):
        first = cur[:, 0]
        ok &= first > 0.0
        safe = np.where(first > 0.0, first, 1.0)[:, None]
        new = np.zeros_like(cur)
        new[:, :-1] = (safe * prev[:, 1:] - prev[:, :1] * cur[:, 1:]) / safe
        prev, cur = cur, new
    result: np.ndarray = ok & (cur[:, 0] > 0.0)
    return result


@dataclass
class FlutterBatch:
    """`flutter` over many gain pairs of one sensor (arrays of one entry per pair).

    flutter_speed_mps: NaN when no crossing exists up to u_max_mps, 0.0 when unstable
    without wind (as FlutterResult's None and 0.0); flutter_frequency_radps NaN then too.
    """

    sensor: str
    eps: np.ndarray
    tau: np.ndarray
    flutter_speed_mps: np.ndarray
    flutter_frequency_radps: np.ndarray
    reduced_velocity: np.ndarray
    within_data: np.ndarray
    converged: np.ndarray
    stable_without_wind: np.ndarray
    u_max_mps: float


def _first_unstable_index(
    bridge: Bridge,
    us: np.ndarray,
    w_star: np.ndarray,
    sensor: str,
    eps: np.ndarray,
    tau: np.ndarray,
    start: np.ndarray,
    stop: np.ndarray,
) -> np.ndarray:
    """Per row, the first scan index in [start, stop) where Routh's test fails; -1 if none."""
    counts = stop - start
    rows = np.nonzero(counts > 0)[0]
    out = np.full(w_star.size, -1)
    if rows.size == 0:
        return out
    cnt = counts[rows]
    offsets = np.concatenate([[0], np.cumsum(cnt)[:-1]])
    r = np.repeat(rows, cnt)
    pt = np.repeat(start[rows], cnt) + np.arange(cnt.sum()) - np.repeat(offsets, cnt)
    coeffs, _ = _char_poly_batch(bridge, us[pt], w_star[r], sensor, eps[r], tau[r])
    big = us.size
    cand = np.where(routh_stable_batch(coeffs), big, pt)
    first = np.minimum.reduceat(cand, offsets)
    out[rows] = np.where(first < big, first, -1)
    return out


def _first_crossing_batch(
    bridge: Bridge,
    w_star: np.ndarray,
    sensor: str,
    eps: np.ndarray,
    tau: np.ndarray,
    u_max: float,
    n_scan: int,
    hint: np.ndarray | None = None,
    bisections: int = 32,
) -> tuple[np.ndarray, np.ndarray]:
    """_first_crossing for many rows: (lowest u where Routh's test fails, NaN if none; its
    scan index, -1 if none).

    The scan is `flutter`'s (n_scan + 1 winds from 0 to u_max). With hint (each row's scan
    index of the previous crossing) it runs in two stages, indices 0..hint+2 and then the
    rest for the rows without a failure there: the same first index, fewer polynomials.
    """
    us = np.linspace(0.0, u_max, n_scan + 1)
    m = w_star.size
    stop1 = np.full(m, us.size) if hint is None else np.minimum(hint + 3, us.size)
    k = _first_unstable_index(bridge, us, w_star, sensor, eps, tau, np.zeros(m, int), stop1)
    rest = np.nonzero(k < 0)[0]
    if rest.size:
        k[rest] = _first_unstable_index(
            bridge,
            us,
            w_star[rest],
            sensor,
            eps[rest],
            tau[rest],
            stop1[rest],
            np.full(rest.size, us.size),
        )
    out = np.full(m, math.nan)
    out[k == 0] = 0.0
    idx = np.nonzero(k > 0)[0]
    lo, hi = us[k[idx] - 1], us[k[idx]]
    for _ in range(bisections):  # (u_max/n_scan) / 2^32 ~ 2e-10 m/s: brentq has xtol 1e-9
        mid = 0.5 * (lo + hi)
        c, _ = _char_poly_batch(bridge, mid, w_star[idx], sensor, eps[idx], tau[idx])
        st = routh_stable_batch(c)
        lo, hi = np.where(st, mid, lo), np.where(st, hi, mid)
    out[idx] = hi
    return out, k


def _crossing_frequency_batch(
    bridge: Bridge,
    u: np.ndarray,
    w_star: np.ndarray,
    sensor: str,
    eps: np.ndarray,
    tau: np.ndarray,
) -> np.ndarray:
    """_crossing_frequency for many rows: |Im| of the root of largest real part (rad/s)."""
    c, _ = _char_poly_batch(bridge, u, w_star, sensor, eps, tau)
    r = companion_roots(c)
    result: np.ndarray = np.abs(r[np.arange(r.shape[0]), np.argmax(r.real, axis=1)].imag)
    return result


def flutter_batch(
    bridge: Bridge,
    sensor: str,
    eps: np.ndarray,
    tau: np.ndarray,
    u_max_mps: float = 300.0,
    tol: float = 1e-7,
    max_iter: int = 40,
    n_scan: int = 300,
    chunk: int = 400,
) -> FlutterBatch:
    """The chapter-IV iteration of `flutter`, run for every (eps, tau) pair at once.

    Same steps, start (w* = (w_g + w_f)/2), scan grid and stopping rule as `flutter`; the
    crossing is bracketed by Routh's test (routh_stable_batch) and bisected instead of
    brentq on the spectral abscissa, so the speeds agree with `flutter` to ~1e-9 m/s (a test
    shows it). Needs a controlled sensor and eps > 0 (eps = 0 is the uncontrolled bridge:
    call `flutter`). chunk: gain pairs per vectorized pass (memory ~ chunk * n_scan rows).
    """
    check_sensor(sensor)
    e_all = np.atleast_1d(np.asarray(eps, dtype=float))
    t_all = np.broadcast_to(np.asarray(tau, dtype=float), e_all.shape).copy()
    if sensor == "none" or np.any(e_all <= 0.0):
        raise ValueError("flutter_batch needs a sensor and eps > 0 (use flutter for eps = 0)")
    n = e_all.size
    speed = np.full(n, math.nan)
    freq = np.full(n, math.nan)
    conv = np.zeros(n, dtype=bool)
    stable0 = np.zeros(n, dtype=bool)
    w0 = 0.5 * (bridge.omega_g_radps + bridge.omega_f_radps)
    for a in range(0, n, chunk):
        sl = slice(a, min(n, a + chunk))
        e, t = e_all[sl], t_all[sl]
        m = e.size
        w = np.full(m, w0)
        c0, _ = _char_poly_batch(bridge, 0.0, w, sensor, e, t)
        st0 = routh_stable_batch(c0)
        sp, fr, cv = np.full(m, math.nan), np.full(m, math.nan), np.zeros(m, dtype=bool)
        sp[~st0], cv[~st0] = 0.0, True  # as `flutter`: unstable without wind, "converged"
        u_prev = np.full(m, math.nan)
        hint = np.full(m, -1)
        active = np.nonzero(st0)[0]
        for _it in range(max_iter):
            if active.size == 0:
                break
            u_f, k_f = _first_crossing_batch(
                bridge,
                w[active],
                sensor,
                e[active],
                t[active],
                u_max_mps,
                n_scan,
                hint[active] if _it else None,
            )
            hint[active] = k_f
            none = np.isnan(u_f)
            # no crossing: FlutterResult(None) - speed stays NaN, not converged
            go = active[~none]
            u_go = u_f[~none]
            w_new = _crossing_frequency_batch(bridge, u_go, w[go], sensor, e[go], t[go])
            div = w_new <= 0.0
            sp[go[div]], fr[go[div]] = u_go[div], 0.0
            keep = ~div
            go, u_go, w_new = go[keep], u_go[keep], w_new[keep]
            done = (
                (np.abs(w_new - w[go]) <= tol * w[go])
                & np.isfinite(u_prev[go])
                & (np.abs(u_go - u_prev[go]) <= tol * np.maximum(u_go, 1.0))
            )
            u_prev[go], w[go] = u_go, w_new
            sp[go], fr[go] = u_go, w_new
            cv[go[done]] = True
            active = go[~done]
        speed[sl], freq[sl], conv[sl], stable0[sl] = sp, fr, cv, st0
    ur = 2.0 * math.pi * speed / (bridge.width_m * freq)
    fd = bridge.flutter_derivatives
    within = np.isfinite(ur) & (ur >= fd.ur_min) & (ur <= fd.ur_max)
    within |= ~stable0  # unstable without wind: FlutterResult says within_data=True
    ur = np.where(stable0, ur, 0.0)
    return FlutterBatch(
        sensor, e_all, t_all, speed, freq, ur, within, conv, stable0, float(u_max_mps)
    )
