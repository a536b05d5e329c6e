"""Frequency-domain buffeting response and control power (thesis chapters V-VI, eqs 61-132).

Mode 1 only. The generalized coordinates x = [g (m), f (rad)] answer the generalized loads
b = [F (N), M (N m)] through H(jw) = [[M Q11, M Q12], [I Q21, I Q22]]^-1 (eq 65), with the
self-excited coefficients at w* = w_f (thesis eqs 5, 35, 56). With the two-sided load spectra of
`bridge_plant.wind.buffeting_psd` (S_FM = 0), S_xx = H S_bb H^* (eq 78) and every variance is
int_-inf^inf S dw = 2 int_0^inf Re S dw.

Per cable c (a_left, a_right, b_left, b_right at x_c = l/3, 2l/3 and side s_c = +1/-1):
anchorage motion nu_c = sin(pi x_c/l) (g + s_c B/2 f) (thesis sign: positive stretches the
stay, i.e. downward), ram S_c = G(jw) nu_c with G = R1 R0i L_i(jw)/(R1 + jw) (eq 38), tension
change dT_c = (E0 A0/l0)(nu_c sin(phi) + S_c) (eq 106), instantaneous power
Phi_c = -(T0 + dT_c) dS_c/dt (eq 107). The mean of sum_c Phi_c is eq 132; its variance
follows exactly from the Gaussian covariance of (nu, S, dS/dt) (Isserlis), and is dominated
by the T0 dS/dt term.

Integration: composite Gauss-Legendre on panels that are geometrically refined around every
pole of the closed loop (scale |Re p| around |Im p|), plus log-spaced panels over the band
and a mapped tail to infinity, so a resonance with damping ratio 1e-5 is resolved without
an adaptive loop (see test_response.py for the convergence and SDOF tests).

Plain module: no ROS import.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from bridge_controller.servo import servo_transfer
from bridge_graph.contract import CABLES, side_sign
from bridge_plant.aero import AeroCoefficients, aero_coefficients
from bridge_plant.bridge import Bridge
from bridge_plant.flutter import (
    _char_poly_batch,
    check_sensor,
    companion_roots,
    poles,
    servo_gains,
)
from bridge_plant.wind import buffeting_psd

#: Station x/l of the anchorages (eq 31: a = l/3); cable ids are <station>_<side>.
_STATION_X_OVER_L: dict[str, float] = {"a": 1.0 / 3.0, "b": 2.0 / 3.0}


def _anchorage_rows(bridge: Bridge) -> np.ndarray:
    """Rows (4, 2) of nu_c = rows @ [g, f], CABLES order: sin(pi x_c/l) [1, s_c B/2] (m/m, m/rad).

    nu_c is the anchorage motion (thesis sign, + stretches the stay) of cable c at x_c with side
    sign s_c (+1 left, -1 right) for mode-1 coordinates g (m) and f (rad) (eq 1-12).
    """
    half_b = bridge.width_m / 2.0
    rows = []
    for c in CABLES:
        shape = math.sin(math.pi * _STATION_X_OVER_L[c.rsplit("_", 1)[0]])
        rows.append([shape, shape * side_sign(c) * half_b])
    return np.array(rows)


def servo_response(
    bridge: Bridge, omega_radps: np.ndarray, sensor: str, eps: float, tau: float
) -> np.ndarray:
    """G(jw) = S/nu = h/g = q/f of the servo (eq 38/128), complex, dimensionless; 0 if none."""
    w = np.asarray(omega_radps, dtype=float)
    if check_sensor(sensor) == "none" or eps == 0.0:
        return np.zeros(w.shape, dtype=complex)
    r1, r0 = servo_gains(bridge, sensor, eps, tau)
    return servo_transfer(1j * w, r1, r0, sensor)


def transfer_matrix(
    bridge: Bridge,
    u_mps: float,
    omega_radps: np.ndarray,
    sensor: str = "none",
    eps: float = 0.0,
    tau: float = 0.0,
    omega_star_radps: float | None = None,
) -> np.ndarray:
    """H(jw), shape (N, 2, 2): [g (m), f (rad)] per [F (N), M (N m)] (eqs 63-66).

    H[:, 0, 0] in m/N, H[:, 0, 1] in m/(N m), H[:, 1, 0] in rad/N, H[:, 1, 1] in rad/(N m).
    """
    w = np.atleast_1d(np.asarray(omega_radps, dtype=float))
    ws = bridge.omega_f_radps if omega_star_radps is None else omega_star_radps
    ae = aero_coefficients(bridge, u_mps, ws)
    return _transfer_with_servo(bridge, ae, w, servo_response(bridge, w, sensor, eps, tau))


def _transfer_with_servo(
    bridge: Bridge, ae: AeroCoefficients, w: np.ndarray, G: np.ndarray
) -> np.ndarray:
    """H(jw) of eqs 63-67 for servo values G (same shape as w, any shape): w.shape + (2, 2)."""
    jw = 1j * w
    q11 = (
        -(w**2)
        + (2 * bridge.zeta_g * bridge.omega_g_radps - ae.H1) * jw
        + bridge.omega_g_radps**2
        + bridge.gamma_g * G
    )
    q12 = -jw * ae.H2 - ae.H3
    q21 = -jw * ae.A1
    q22 = (
        -(w**2)
        + (2 * bridge.zeta_f * bridge.omega_f_radps - ae.A2) * jw
        + bridge.omega_f_radps**2
        - ae.A3
        + bridge.gamma_f * G
    )
    M = bridge.generalized_mass_kg
    I_ = bridge.generalized_inertia_kgm2
    delta = q11 * q22 - q12 * q21  # eq 67
    H = np.empty(w.shape + (2, 2), dtype=complex)
    H[..., 0, 0] = q22 / (M * delta)
    H[..., 0, 1] = -q12 / (I_ * delta)
    H[..., 1, 0] = -q21 / (M * delta)
    H[..., 1, 1] = q11 / (I_ * delta)
    return H


def cable_transfer(
    bridge: Bridge,
    u_mps: float,
    omega_radps: np.ndarray,
    sensor: str = "none",
    eps: float = 0.0,
    tau: float = 0.0,
) -> dict[str, np.ndarray]:
    """Per-cable transfer functions from [F, M] (arrays (N, 4, 2), cables in CABLES order).

    Keys: 'nu' anchorage motion (m per N, m per N m; thesis sign, + stretches the stay),
    'ram' ram displacement S (m per ...), 'ram_rate' dS/dt (m/s per ...), 'tension' dT (N per
    ...). Also 'H' (N, 2, 2) and 'servo' G(jw) (N,).
    """
    w = np.atleast_1d(np.asarray(omega_radps, dtype=float))
    H = transfer_matrix(bridge, u_mps, w, sensor, eps, tau)
    G = servo_response(bridge, w, sensor, eps, tau)
    rows = _anchorage_rows(bridge)  # nu_c = rows @ [g, f]
    nu = np.einsum("cj,njk->nck", rows, H)
    ram = G[:, None, None] * nu
    k = bridge.stay_stiffness_npm
    return {
        "H": H,
        "servo": G,
        "nu": nu,
        "ram": ram,
        "ram_rate": (1j * w)[:, None, None] * ram,
        "tension": k * (math.sin(bridge.stay_angle_rad) * nu + ram),
    }


def output_psd(transfer: np.ndarray, s_ff: np.ndarray, s_mm: np.ndarray) -> np.ndarray:
    """Two-sided cross-spectral matrix T S_bb T^H of outputs y = T b, S_FM = 0 (eq 78).

    transfer: (N, k, 2) per [F, M] (e.g. from cable_transfer or transfer_matrix); s_ff,
    s_mm: (N,) two-sided load spectra (wind.buffeting_psd). Returns (N, k, k) complex, in
    (output unit)^2 per rad/s; var(y_i) = int_-inf^inf Re S_ii dw.
    """
    sb = np.stack([s_ff, s_mm], axis=1)
    result: np.ndarray = np.einsum("nik,nk,njk->nij", transfer, sb, np.conj(transfer))
    return result


def modal_psd(
    bridge: Bridge,
    u_mps: float,
    omega_radps: np.ndarray,
    sensor: str = "none",
    eps: float = 0.0,
    tau: float = 0.0,
) -> dict[str, np.ndarray]:
    """Two-sided spectra of the modal coordinates (eq 94) and of the loads, per rad/s.

    Keys: 'S_gg' (m^2 s), 'S_ff' (rad^2 s), 'S_gf' (complex, m rad s), 'S_FF' (N^2 s),
    'S_MM' (N^2 m^2 s). For comparing a time-domain run's Welch estimate: a one-sided
    estimate per Hz equals 4 pi times these.
    """
    w = np.atleast_1d(np.asarray(omega_radps, dtype=float))
    H = transfer_matrix(bridge, u_mps, w, sensor, eps, tau)
    sff, smm = buffeting_psd(bridge, u_mps, w)
    S = output_psd(H, sff, smm)
    return {
        "S_gg": S[:, 0, 0].real,
        "S_ff": S[:, 1, 1].real,
        "S_gf": S[:, 0, 1],
        "S_FF": sff,
        "S_MM": smm,
    }


# ---- integration ------------------------------------------------------------------------------
_GL_CACHE: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    if n not in _GL_CACHE:
        _GL_CACHE[n] = np.polynomial.legendre.leggauss(n)
    return _GL_CACHE[n]


def frequency_grid(
    pole_list: np.ndarray,
    omega_min: float = 1e-3,
    omega_max: float = 500.0,
    order: int = 10,
    refine: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights (rad/s) for int_0^inf f(w) dw, refined at the poles.

    Panels: log-spaced over [omega_min, omega_max] (about 12*refine per decade), [0,
    omega_min], edges at |Im p| +- |Re p| * (0, 1/4, 1/2, 1, 2, 4, ... ) for every pole p,
    and the tail [omega_max, inf) mapped by w = omega_max / t. Gauss-Legendre of `order` on
    each panel.
    """
    ndec = math.log10(omega_max / omega_min)
    edges: list[float] = [
        0.0,
        *np.geomspace(omega_min, omega_max, max(2, int(12 * refine * ndec)) + 1),
    ]
    steps = 2.0 ** np.arange(-2, 30, 1.0 / max(refine, 1e-9))
    for p in np.atleast_1d(pole_list):
        wp, sp = abs(p.imag), abs(p.real)
        if sp == 0.0:
            sp = 1e-12 * max(wp, 1.0)
        for d in np.concatenate([[0.0], steps]) * sp:
            for e in (wp - d, wp + d):
                if omega_min < e < omega_max:
                    edges.append(e)
            if d > 4 * max(wp, omega_min):
                break
    edge_array = np.unique(np.asarray(edges))
    x, wts = _gauss(order)
    a, b = edge_array[:-1], edge_array[1:]
    half = 0.5 * (b - a)
    nodes = (0.5 * (a + b))[:, None] + half[:, None] * x[None, :]
    weights = half[:, None] * wts[None, :]
    # Tail: int_wmax^inf f(w) dw = int_0^1 f(wmax/t) wmax/t^2 dt, on 4 geometric panels.
    t_edges = np.array([0.0, 0.125, 0.25, 0.5, 1.0])
    ta, tb = t_edges[:-1], t_edges[1:]
    th = 0.5 * (tb - ta)
    tn = (0.5 * (ta + tb))[:, None] + th[:, None] * x[None, :]
    tw = th[:, None] * wts[None, :]
    tail_nodes = omega_max / tn
    tail_w = tw * omega_max / tn**2
    return (
        np.concatenate([nodes.ravel(), tail_nodes.ravel()]),
        np.concatenate([weights.ravel(), tail_w.ravel()]),
    )


def integrate_spectrum(
    f: Callable[[np.ndarray], np.ndarray], pole_list: np.ndarray, **grid_kw: Any
) -> np.ndarray:
    """int_0^inf f(w) dw for vectorized f (returns shape (N, ...)), on frequency_grid."""
    nodes, weights = frequency_grid(pole_list, **grid_kw)
    vals = f(nodes)
    return np.tensordot(weights, vals, axes=(0, 0))


# ---- response -------------------------------------------------------------------------------
@dataclass
class ResponseResult:
    """Statistics of the stationary response at wind u (mean deck-height wind, m/s).

    sigma_z_m: RMS of Z1 = W + B/2 theta at station x_m (eq 101; equal to Z2's when S_gf = 0).
    Powers are totals over the 4 cables: mean_power_w is eq 132; rms_power_w the RMS (about
    zero) of the instantaneous power sum_c -T_c dS_c/dt; peak_power_w a Gaussian (Davenport)
    expected peak |Phi| over peak_duration_s, valid because the power is dominated by the
    linear term -T0 sum dS/dt (quadratic_variance_fraction says how much is not).
    """

    bridge: str
    u_mps: float
    sensor: str
    eps: float
    tau: float
    x_m: float
    stable: bool
    sigma_z_m: float
    sigma_z1_m: float
    sigma_z2_m: float
    sigma_w_m: float
    sigma_theta_rad: float
    sigma_ram_m: float
    sigma_ram_rate_mps: float
    max_sigma_dT_over_T0: float
    mean_power_w: float
    mean_power_check_w: float
    rms_power_w: float
    peak_power_w: float
    peak_duration_s: float
    quadratic_variance_fraction: float
    reduced_velocity: float
    within_data: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)


def _modal_spectra(
    H: np.ndarray, sff: np.ndarray, smm: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two-sided S_gg (m^2 s), S_ff (rad^2 s), S_gf (complex, m rad s) of eq 94 from H
    (..., 2, 2) and the load spectra (...) (S_FM = 0)."""
    s_gg = np.abs(H[..., 0, 0]) ** 2 * sff + np.abs(H[..., 0, 1]) ** 2 * smm
    s_ff = np.abs(H[..., 1, 0]) ** 2 * sff + np.abs(H[..., 1, 1]) ** 2 * smm
    s_gf = H[..., 0, 0] * np.conj(H[..., 1, 0]) * sff + H[..., 0, 1] * np.conj(H[..., 1, 1]) * smm
    return s_gg, s_ff, s_gf


def _davenport_peak_factor(
    m0: float | np.ndarray, m2: float | np.ndarray, duration_s: float
) -> np.ndarray:
    """Davenport's expected-peak factor over duration_s (s) of a Gaussian process with
    spectral moments m0, m2 (zero-upcrossing rate sqrt(m2/m0)/(2 pi)); 0 where m0 or m2 = 0."""
    m0 = np.asarray(m0, dtype=float)
    m2 = np.asarray(m2, dtype=float)
    ok = (m0 > 0.0) & (m2 > 0.0)
    nu0 = np.sqrt(np.where(ok, m2, 1.0) / np.where(ok, m0, 1.0)) / (2.0 * math.pi)
    arg = np.maximum(2.0 * np.log(np.maximum(nu0 * duration_s, 1.0 + 1e-12)), 1e-12)
    return np.where(ok, np.sqrt(arg) + 0.5772 / np.sqrt(arg), 0.0)


def _nan_result(
    bridge: Bridge,
    u: float,
    sensor: str,
    eps: float,
    tau: float,
    x: float,
    ur: float,
    within: bool,
    duration: float,
) -> ResponseResult:
    n = math.nan
    return ResponseResult(
        bridge.name,
        u,
        sensor,
        eps,
        tau,
        x,
        False,
        n,
        n,
        n,
        n,
        n,
        n,
        n,
        n,
        n,
        n,
        n,
        n,
        duration,
        n,
        ur,
        within,
    )


def response(
    bridge: Bridge,
    u_mps: float,
    sensor: str = "none",
    eps: float = 0.0,
    tau: float = 0.0,
    x_m: float | None = None,
    peak_duration_s: float = 600.0,
    order: int = 10,
    refine: float = 1.0,
) -> ResponseResult:
    """Stationary buffeting response and control power at wind u (m/s); eqs 94-103, 132.

    x_m: station (default midspan l/2). Above flutter (a closed-loop pole with Re >= 0) the
    stationary response does not exist: the result has stable=False and NaNs.
    """
    check_sensor(sensor)
    sensor_eff = "none" if sensor == "none" or eps == 0.0 else sensor
    x = bridge.span_m / 2.0 if x_m is None else float(x_m)
    if not 0.0 <= x <= bridge.span_m:
        raise ValueError(f"station x must lie in [0, {bridge.span_m}] m, got {x}")
    ae = aero_coefficients(bridge, u_mps, bridge.omega_f_radps)
    pl = poles(bridge, u_mps, sensor_eff, eps, tau)
    if np.max(pl.real) >= 0.0:
        return _nan_result(
            bridge, u_mps, sensor, eps, tau, x, ae.reduced_velocity, ae.within_data, peak_duration_s
        )
    nodes, weights = frequency_grid(pl, order=order, refine=refine)
    ct = cable_transfer(bridge, u_mps, nodes, sensor_eff, eps, tau)
    sff, smm = buffeting_psd(bridge, u_mps, nodes)
    s_gg, s_ff, s_gf = _modal_spectra(ct["H"], sff, smm)
    B = bridge.width_m
    shape2 = math.sin(math.pi * x / bridge.span_m) ** 2

    def var(spec: np.ndarray) -> float:
        return float(2.0 * np.dot(weights, spec.real))

    v_gg, v_ff, v_gf = var(s_gg), var(s_ff), var(s_gf)
    sig_z1 = math.sqrt(max(shape2 * (v_gg + B**2 / 4 * v_ff + B * v_gf), 0.0))  # eq 101
    sig_z2 = math.sqrt(max(shape2 * (v_gg + B**2 / 4 * v_ff - B * v_gf), 0.0))  # eq 103
    # Mean power, eq 132 (n2 = Im G).
    n2 = ct["servo"].imag
    M, I_ = bridge.generalized_mass_kg, bridge.generalized_inertia_kgm2
    mean_132 = float(
        2.0 * np.dot(weights, nodes * n2 * (M * bridge.gamma_g * s_gg + I_ * bridge.gamma_f * s_ff))
    )
    # Covariance of z = [nu_c, S_c, dS_c/dt] (12 components), exact Gaussian power moments.
    T = np.concatenate([ct["nu"], ct["ram"], ct["ram_rate"]], axis=1)  # (N, 12, 2)
    sb = np.stack([sff, smm], axis=1)  # (N, 2)
    C = 2.0 * np.einsum("n,nik,nk,njk->ij", weights, T, sb, np.conj(T)).real
    nc = len(CABLES)
    k_st = bridge.stay_stiffness_npm
    sphi = math.sin(bridge.stay_angle_rad)
    c_lin = np.zeros(3 * nc)
    c_lin[2 * nc :] = -bridge.dead_load_tension_n
    A = np.zeros((3 * nc, 3 * nc))
    for c in range(nc):
        i_nu, i_s, i_sd = c, nc + c, 2 * nc + c
        A[i_nu, i_sd] = A[i_sd, i_nu] = -0.5 * k_st * sphi
        A[i_s, i_sd] = A[i_sd, i_s] = -0.5 * k_st
    mean_q = float(np.trace(A @ C))
    var_lin = float(c_lin @ C @ c_lin)
    var_quad = float(2.0 * np.trace(A @ C @ A @ C))
    var_p = var_lin + var_quad
    rms_p = math.sqrt(mean_q**2 + var_p)
    # Davenport peak factor from the zero-upcrossing rate of the linear (T0) term.
    lin = np.einsum("i,nik->nk", c_lin, T)  # (N, 2)
    m0 = float(2.0 * np.dot(weights, np.sum(np.abs(lin) ** 2 * sb, axis=1)))
    m2 = float(2.0 * np.dot(weights, nodes**2 * np.sum(np.abs(lin) ** 2 * sb, axis=1)))
    peak = abs(mean_q) + float(_davenport_peak_factor(m0, m2, peak_duration_s)) * math.sqrt(var_p)
    var_ram = np.diag(C)[nc : 2 * nc]
    var_rate = np.diag(C)[2 * nc :]
    # Tension change dT_c = k (nu_c sin phi + S_c).
    sig_dt = [
        math.sqrt(
            max(k_st**2 * (sphi**2 * C[c, c] + 2 * sphi * C[c, nc + c] + C[nc + c, nc + c]), 0.0)
        )
        for c in range(nc)
    ]
    return ResponseResult(
        bridge=bridge.name,
        u_mps=u_mps,
        sensor=sensor,
        eps=eps,
        tau=tau,
        x_m=x,
        stable=True,
        sigma_z_m=max(sig_z1, sig_z2),
        sigma_z1_m=sig_z1,
        sigma_z2_m=sig_z2,
        sigma_w_m=math.sqrt(max(shape2 * v_gg, 0.0)),
        sigma_theta_rad=math.sqrt(max(shape2 * v_ff, 0.0)),
        sigma_ram_m=float(np.sqrt(np.max(var_ram))),
        sigma_ram_rate_mps=float(np.sqrt(np.max(var_rate))),
        max_sigma_dT_over_T0=max(sig_dt) / bridge.dead_load_tension_n,
        mean_power_w=mean_132,
        mean_power_check_w=mean_q,
        rms_power_w=rms_p,
        peak_power_w=peak,
        peak_duration_s=peak_duration_s,
        quadratic_variance_fraction=var_quad / var_p if var_p > 0 else 0.0,
        reduced_velocity=ae.reduced_velocity,
        within_data=ae.within_data,
    )


# ---- batched response (the design search) ----------------------------------------------------
#: Keys of response_batch's result (ResponseResult fields, as arrays).
BATCH_KEYS: tuple[str, ...] = (
    "stable",
    "sigma_z_m",
    "sigma_z1_m",
    "sigma_z2_m",
    "sigma_w_m",
    "sigma_theta_rad",
    "sigma_ram_m",
    "sigma_ram_rate_mps",
    "max_sigma_dT_over_T0",
    "mean_power_w",
    "mean_power_check_w",
    "rms_power_w",
    "peak_power_w",
    "quadratic_variance_fraction",
)


def response_batch(
    bridge: Bridge,
    u_mps: float,
    sensor: str,
    eps: np.ndarray,
    tau: np.ndarray,
    x_m: float | None = None,
    peak_duration_s: float = 600.0,
    order: int = 10,
    refine: float = 1.0,
    chunk: int = 256,
) -> dict[str, np.ndarray]:
    """`response` for many gain pairs (eps, tau arrays) of one controlled sensor at wind u.

    Returns arrays keyed by BATCH_KEYS (one entry per pair; NaN where unstable). Same
    physics and the same pole-refined grid per pair as `response` (each pair's grid padded
    with zero weights to the chunk's longest); the 12x12 covariance of [nu, S, dS/dt] is
    assembled from the six 2x2 integrals 2 int a_i conj(a_j) S_x dw of the modal spectral
    matrix S_x with a in {1, G, jw G}, since every cable quantity is one of those times a
    fixed row of [g, f]. A test shows it equals `response` to rounding.
    """
    check_sensor(sensor)
    e_all = np.atleast_1d(np.asarray(eps, dtype=float))
    t_all = np.broadcast_to(np.asarray(tau, dtype=float), e_all.shape)
    if sensor == "none" or np.any(e_all == 0.0):
        raise ValueError("response_batch needs a sensor and eps != 0 (use response for none)")
    x = bridge.span_m / 2.0 if x_m is None else float(x_m)
    if not 0.0 <= x <= bridge.span_m:
        raise ValueError(f"station x must lie in [0, {bridge.span_m}] m, got {x}")
    n = e_all.size
    out = {k: np.full(n, math.nan) for k in BATCH_KEYS}
    out["stable"] = np.zeros(n, dtype=bool)
    ae = aero_coefficients(bridge, u_mps, bridge.omega_f_radps)
    coeffs, _ = _char_poly_batch(bridge, u_mps, bridge.omega_f_radps, sensor, e_all, t_all)
    roots = companion_roots(coeffs)
    stable = roots.real.max(axis=1) < 0.0
    out["stable"] = stable
    idx_all = np.nonzero(stable)[0]
    for a in range(0, idx_all.size, chunk):
        idx = idx_all[a : a + chunk]
        grids = [frequency_grid(roots[i], order=order, refine=refine) for i in idx]
        k_max = max(g[0].size for g in grids)
        nodes = np.ones((idx.size, k_max))
        weights = np.zeros((idx.size, k_max))
        for j, (nd, wt) in enumerate(grids):
            nodes[j, : nd.size], weights[j, : nd.size] = nd, wt
        r1, r0 = servo_gains(bridge, sensor, e_all[idx], t_all[idx])
        G = servo_transfer(1j * nodes, r1[:, None], r0[:, None], sensor)
        res = _batch_statistics(bridge, ae, nodes, weights, G, u_mps, x, peak_duration_s)
        for k, v in res.items():
            out[k][idx] = v
    return out


def _batch_statistics(
    bridge: Bridge,
    ae: AeroCoefficients,
    nodes: np.ndarray,
    weights: np.ndarray,
    G: np.ndarray,
    u_mps: float,
    x: float,
    peak_duration_s: float,
) -> dict[str, np.ndarray]:
    """response's statistics for rows of (nodes, weights, servo G), each (D, K)."""
    H = _transfer_with_servo(bridge, ae, nodes, G)
    sff, smm = buffeting_psd(bridge, u_mps, nodes)
    s_gg, s_ff, s_gf = _modal_spectra(H, sff, smm)
    sx = np.stack([np.stack([s_gg, s_gf], -1), np.stack([np.conj(s_gf), s_ff], -1)], -2)
    alpha = np.stack([np.ones_like(G), G, 1j * nodes * G], axis=1)  # (D, 3, K)
    wsx = 2.0 * weights[:, :, None, None] * sx  # (D, K, 2, 2)
    # I[d, a, b] = 2 int alpha_a conj(alpha_b) S_x dw, (D, 3, 3, 2, 2)
    integ = np.einsum("dak,dbk,dkpq->dabpq", alpha, np.conj(alpha), wsx)
    rows = _anchorage_rows(bridge)  # nu_c = rows @ [g, f]
    nc = len(CABLES)
    C = np.einsum("cp,dabpq,eq->dacbe", rows, integ, rows).real.reshape(-1, 3 * nc, 3 * nc)
    B = bridge.width_m
    shape2 = math.sin(math.pi * x / bridge.span_m) ** 2
    v_gg, v_ff = integ[:, 0, 0, 0, 0].real, integ[:, 0, 0, 1, 1].real
    v_gf = integ[:, 0, 0, 0, 1].real
    sig_z1 = np.sqrt(np.maximum(shape2 * (v_gg + B**2 / 4 * v_ff + B * v_gf), 0.0))  # eq 101
    sig_z2 = np.sqrt(np.maximum(shape2 * (v_gg + B**2 / 4 * v_ff - B * v_gf), 0.0))  # eq 103
    M, I_ = bridge.generalized_mass_kg, bridge.generalized_inertia_kgm2
    mean_132 = 2.0 * np.sum(
        weights * nodes * G.imag * (M * bridge.gamma_g * s_gg + I_ * bridge.gamma_f * s_ff), axis=1
    )  # eq 132
    k_st = bridge.stay_stiffness_npm
    sphi = math.sin(bridge.stay_angle_rad)
    t0 = bridge.dead_load_tension_n
    c_lin = np.zeros(3 * nc)
    c_lin[2 * nc :] = -t0
    A = np.zeros((3 * nc, 3 * nc))
    for cab in range(nc):
        A[cab, 2 * nc + cab] = A[2 * nc + cab, cab] = -0.5 * k_st * sphi
        A[nc + cab, 2 * nc + cab] = A[2 * nc + cab, nc + cab] = -0.5 * k_st
    AC = np.einsum("ij,djk->dik", A, C)
    mean_q = np.einsum("dii->d", AC)
    var_lin = np.einsum("i,dij,j->d", c_lin, C, c_lin)
    var_quad = 2.0 * np.einsum("dij,dji->d", AC, AC)
    var_p = var_lin + var_quad
    # Linear (T0) term -T0 sum_c dS_c/dt = -T0 (jw G) sigma . [g, f]: moments m0, m2.
    sig_row = rows.sum(axis=0)
    lin_spec = np.einsum("p,dkpq,q->dk", sig_row, sx, sig_row).real * t0**2 * np.abs(nodes * G) ** 2
    m0 = 2.0 * np.sum(weights * lin_spec, axis=1)
    m2 = 2.0 * np.sum(weights * nodes**2 * lin_spec, axis=1)
    diag = np.einsum("dii->di", C)
    i_nu, i_s = np.arange(nc), nc + np.arange(nc)
    var_dt = k_st**2 * (sphi**2 * diag[:, i_nu] + 2 * sphi * C[:, i_nu, i_s] + diag[:, i_s])
    return {
        "sigma_z_m": np.maximum(sig_z1, sig_z2),
        "sigma_z1_m": sig_z1,
        "sigma_z2_m": sig_z2,
        "sigma_w_m": np.sqrt(np.maximum(shape2 * v_gg, 0.0)),
        "sigma_theta_rad": np.sqrt(np.maximum(shape2 * v_ff, 0.0)),
        "sigma_ram_m": np.sqrt(diag[:, nc : 2 * nc].max(axis=1)),
        "sigma_ram_rate_mps": np.sqrt(diag[:, 2 * nc :].max(axis=1)),
        "max_sigma_dT_over_T0": np.sqrt(np.maximum(var_dt, 0.0)).max(axis=1) / t0,
        "mean_power_w": mean_132,
        "mean_power_check_w": mean_q,
        "rms_power_w": np.sqrt(mean_q**2 + var_p),
        "peak_power_w": np.abs(mean_q)
        + _davenport_peak_factor(m0, m2, peak_duration_s) * np.sqrt(var_p),
        "quadratic_variance_fraction": np.where(
            var_p > 0, var_quad / np.where(var_p > 0, var_p, 1.0), 0.0
        ),
    }


# ---- statistical error of a finite record ----
def estimator_spreads(
    bridge: Bridge, u: float, sensor: str, eps: float, tau: float
) -> dict[str, float]:
    """Theory sigma_Z1 and mean power at wind u, and the per-second spreads of their estimates
    from a record of a Gaussian simulation (for tolerances of the time-domain comparisons).

    - sigma_Z: the sample variance over T s of a Gaussian process with two-sided PSD S_Z has
      Var = (4 pi / T) int S_Z^2 dw, so sigma-hat has relative sd
      rel_sd_sigma_1s / sqrt(T) with rel_sd_sigma_1s = sqrt(4 pi int S_Z^2 dw) / (2 sigma^2).
    - mean power (sum over cables of -T dS/dt): the product part sum_c dT_c dS_c/dt averages
      with Var = var_product_1s / T, var_product_1s = 2 pi sum_cd int [S_TcTd conj(S_ScSd')
      + S_TcSd' conj(S_ScTd')] dw (Isserlis); the dead-load part T0 sum_c dS_c/dt averages to
      T0 sum_c (S_c(T) - S_c(0)) / T, of variance 2 (T0 / T)^2 var_sum_s (var_sum_s =
      var(sum_c S_c), m^2). So the power's sd is sqrt(var_product_1s / T + 2 (T0/T)^2
      var_sum_s) W.

    Also sigma_dT_over_T0 (the largest stay's) and slowest_decay (min |Re p|, 1/s) for the
    warm-up.
    """
    pl = poles(bridge, u, sensor, eps, tau)
    w, weights = frequency_grid(pl)
    ct = cable_transfer(bridge, u, w, sensor, eps, tau)
    sff, smm = buffeting_psd(bridge, u, w)
    modal = modal_psd(bridge, u, w, sensor, eps, tau)
    B = bridge.width_m
    s_z = modal["S_gg"] + B**2 / 4 * modal["S_ff"] + B * modal["S_gf"].real
    var_z = 2.0 * float(weights @ s_z)
    rel_sd_sigma_1s = math.sqrt(4 * math.pi * 2.0 * float(weights @ s_z**2)) / (2 * var_z)
    stacked = np.concatenate([ct["tension"], ct["ram_rate"], ct["ram"]], axis=1)
    S = output_psd(stacked, sff, smm)
    tt, rr, ss = S[:, 0:4, 0:4], S[:, 4:8, 4:8], S[:, 8:12, 8:12]
    tr, rt = S[:, 0:4, 4:8], S[:, 4:8, 0:4]
    integrand = (
        np.einsum("ncd,ncd->n", tt, np.conj(rr)) + np.einsum("ncd,ndc->n", tr, np.conj(rt))
    ).real
    var_product_1s = 2 * math.pi * 2.0 * float(weights @ integrand)
    var_sum_s = 2.0 * float(weights @ ss.sum(axis=(1, 2)).real)
    theory = response(bridge, u, sensor, eps, tau)
    return {
        "sigma_z_m": theory.sigma_z1_m,
        "sigma_dT_over_T0": theory.max_sigma_dT_over_T0,
        "rel_sd_sigma_1s": rel_sd_sigma_1s,
        "mean_power_w": theory.mean_power_w,
        "var_product_1s": var_product_1s,
        "var_sum_s": var_sum_s,
        "slowest_decay": float(np.min(np.abs(pl.real))),
    }


def power_sd_w(spreads: dict[str, float], t0_n: float, record_s: float) -> float:
    """sd (W) of a record's mean power over record_s s (see estimator_spreads)."""
    return math.sqrt(
        spreads["var_product_1s"] / record_s + 2 * (t0_n / record_s) ** 2 * spreads["var_sum_s"]
    )
