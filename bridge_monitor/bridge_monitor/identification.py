"""Output-only modal identification by covariance-driven SSI (bridge_monitor/README.md).

Pipeline (all plain numpy/scipy, no ROS):

1. Channels. The deck's midspan deflections z_left, z_right (m) are combined into
   W = (z_l + z_r)/2 (bending) and B theta = z_l - z_r (torsion, m); `deck_channels`. Further
   channels (e.g. anchorage displacements combined the same way) may be appended with their
   kind.
2. Decimation. A causal 8th-order Butterworth low-pass (cut-off 0.4 x the output rate) and
   down-sampling (`Decimator`, streaming: blocks of any size give the same output as one call),
   e.g. 200 Hz -> 10 Hz for modes at 0.5-1.4 Hz. The filter is the same on every channel, so it
   adds its own (well damped, ~4 Hz) poles to the output model but leaves the structural poles
   unchanged.
3. SSI-COV (Peeters & De Roeck 1999). With past p_t = [y_t; y_{t-1}; ...; y_{t-i+1}] and
   future f_t = [y_{t+1}; ...; y_{t+i}], the block Hankel matrix of output covariances is
   T = E[f_t p_t^T] = O_i Gamma_i (block (r, c) = R_{r+c+1} = C A^{r+c} G). It is estimated as
   the sum of f_t p_t^T over the window divided by the count; its SVD truncated at order n
   gives O_n = U_n S_n^(1/2), A from the shift invariance O_n[l:] = O_n[:-l] A (least squares),
   C = O_n[:l]; the eigenvalues mu of A give continuous-time poles lambda = ln(mu) fs and mode
   shapes phi = C psi.
4. Pole picking. At each model order in `orders`, the candidate poles (positive imaginary part,
   damping ratio in (-0.3, 0.5), stable: matched at the neighbouring order within
   max(1 %, zeta/2) in frequency, 0.01 or 30 % in damping ratio, MAC > 0.9; the zeta/2 term
   lets a broad, well damped peak wander with the order as much as its own half-bandwidth)
   are classified bending or torsion by the energy of their mode shape in the channels of
   each kind; among those within `rel_tol` of the expected bending / torsion frequency the
   one with the largest modal contribution to the output covariances is taken (`strength`
   of `ssi_poles_many`: a spurious pole fitted to the noise beside a broad peak contributes
   little, but may lie nearer the expected frequency). The estimate is the median frequency
   and damping ratio over the orders where the mode was found (it must be found at half of
   them or more: a pole that is not stable across orders is not reported).
5. Uncertainty: delete-one-block jackknife. The window is split into `n_blocks` contiguous
   blocks; the Hankel sums are accumulated per block, so the estimate with block b left out
   uses (T_total - T_b)/(n_total - n_b) at the cost of one more SVD. The jackknife variance
   (K-1)/K sum_b (theta_(b) - mean)^2 is the reported variance of each frequency and damping
   ratio, and of the margins computed from them. The spread across orders is reported as a
   diagnostic only (it measures model-order sensitivity, not statistical error).

The identified poles feed `bridge_monitor.margins` (characteristic quartic, Zimmerman-
Weissenburger margin, normalized last Hurwitz determinant).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import linalg, signal

from bridge_monitor import margins

KINDS = ("bending", "torsion")


# ----------------------------------------------------------------------------------------------
# channels and decimation
# ----------------------------------------------------------------------------------------------
def deck_channels(z_left_m: np.ndarray, z_right_m: np.ndarray) -> np.ndarray:
    """Columns [W, B theta] = [(z_l + z_r)/2, z_l - z_r] (m) of midspan deflections (m)."""
    zl = np.asarray(z_left_m, dtype=float)
    zr = np.asarray(z_right_m, dtype=float)
    return np.column_stack([0.5 * (zl + zr), zl - zr])


class Decimator:
    """Causal anti-alias low-pass + down-sampling, streaming over blocks of samples.

    Args:
        fs_in_hz: input sample rate (Hz).
        factor: integer decimation factor (output rate fs_in_hz / factor).
        n_channels: channels per sample.
        order: Butterworth order.
        cutoff_fraction: cut-off as a fraction of the output rate (0.4: 4 Hz for 10 Hz out).
    """

    def __init__(
        self,
        fs_in_hz: float,
        factor: int,
        n_channels: int,
        order: int = 8,
        cutoff_fraction: float = 0.4,
    ) -> None:
        if factor < 1:
            raise ValueError(f"decimation factor must be >= 1, got {factor}")
        self.fs_in_hz = float(fs_in_hz)
        self.factor = int(factor)
        self.fs_out_hz = self.fs_in_hz / self.factor
        self.n_channels = int(n_channels)
        if self.factor > 1:
            self._sos = signal.butter(
                order, cutoff_fraction * self.fs_out_hz, fs=self.fs_in_hz, output="sos"
            )
            zi = signal.sosfilt_zi(self._sos)  # (n_sections, 2), unit-step steady state
            self._zi_unit = zi
            self._zi: np.ndarray | None = None
        self._phase = 0  # input samples since the last output sample, modulo factor

    def process(self, x: np.ndarray) -> np.ndarray:
        """Filter a block (n, n_channels) and return the decimated samples (m, n_channels).

        The first input sample initializes the filter state at steady state for that value
        (no start-up transient from a non-zero mean). Output sample k corresponds to input
        sample factor * k (counting from the first sample ever processed).
        """
        x = np.asarray(x, dtype=float).reshape(-1, self.n_channels)
        if x.shape[0] == 0:
            return np.empty((0, self.n_channels))
        if self.factor == 1:
            return x.copy()
        if self._zi is None:
            self._zi = self._zi_unit[:, :, None] * x[0][None, None, :]
        y, self._zi = signal.sosfilt(self._sos, x, axis=0, zi=self._zi)
        first = (-self._phase) % self.factor
        out: np.ndarray = y[first :: self.factor]
        self._phase = (self._phase + x.shape[0]) % self.factor
        return out


def decimation_factor(fs_in_hz: float, target_fs_hz: float) -> int:
    """Integer factor giving an output rate closest to target_fs_hz (at least 1)."""
    return max(1, int(round(fs_in_hz / target_fs_hz)))


def damping_ratio_crb_std(frequency_hz: float, damping_ratio: float, duration_s: float) -> float:
    """Cramer-Rao lower bound on the std of any unbiased damping-ratio estimate (-).

    One mode x'' + 2 zeta w x' + w^2 x = white noise, observed noise-free for duration_s
    seconds. Whittle's Fisher information I = T/(4 pi) int (d ln S/d zeta)^2 dw over the
    real line, with S = 1/|w_n^2 - w^2 + 2j zeta w_n w|^2, is T w_n / zeta for light
    damping, so std >= sqrt(zeta / (w_n T)). It is the statistical floor of output-only
    damping identification: e.g. 0.0027 for Bridge 2's bending mode at 43 m/s (zeta 0.030,
    0.536 Hz) from 20 minutes. A smooth excitation spectrum does not change it to first
    order (a slowly varying factor of S drops out of d ln S/d zeta). The test compares the
    closed form with the integral.
    """
    wn = 2.0 * np.pi * float(frequency_hz)
    return float(np.sqrt(abs(float(damping_ratio)) / (wn * float(duration_s))))


# ----------------------------------------------------------------------------------------------
# SSI-COV core
# ----------------------------------------------------------------------------------------------
def hankel_block_sums(
    y: np.ndarray, block_rows: int, n_blocks: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per-block sums of f_t p_t^T (see module doc) and their counts.

    Args:
        y: outputs (N, l), mean already removed.
        block_rows: i, the number of block rows of past and future.
        n_blocks: number of contiguous blocks of t.
    Returns:
        sums (n_blocks, i l, i l) and counts (n_blocks,).
    """
    y = np.asarray(y, dtype=float)
    n, nl = y.shape
    i = int(block_rows)
    nt = n - 2 * i + 1
    if nt < 2 * n_blocks:
        raise ValueError(f"record too short: {n} samples for {i} block rows, {n_blocks} blocks")
    t0 = i - 1
    # Yp rows: y_{t-c} for c = 0..i-1; Yf rows: y_{t+1+r} for r = 0..i-1; columns t = t0..t0+nt-1
    yp = np.empty((i * nl, nt))
    yf = np.empty((i * nl, nt))
    yt = y.T
    for c in range(i):
        yp[c * nl : (c + 1) * nl] = yt[:, t0 - c : t0 - c + nt]
        yf[c * nl : (c + 1) * nl] = yt[:, t0 + 1 + c : t0 + 1 + c + nt]
    edges = np.linspace(0, nt, n_blocks + 1).round().astype(int)
    sums = np.empty((n_blocks, i * nl, i * nl))
    for b in range(n_blocks):
        sl = slice(edges[b], edges[b + 1])
        sums[b] = yf[:, sl] @ yp[:, sl].T
    return sums, np.diff(edges).astype(float)


@dataclass(frozen=True)
class OrderPoles:
    """Continuous-time poles (rad/s) and mode shapes at one model order, for each of a stack of
    m Hankel matrices (`ssi_poles_many`): column j of matrix k is a pole of the upper half
    plane where valid[k, j] (one of each conjugate pair; the other columns are to be ignored).
    """

    order: int
    poles: np.ndarray  # (m, n) complex
    valid: np.ndarray  # (m, n) bool
    shapes: np.ndarray  # (m, l, n) complex, each column scaled to unit norm
    strength: np.ndarray  # (m, n) modal contribution to the output covariance (see ssi_poles_many)
    natural_rad_s: np.ndarray  # (m, n) |pole|
    damping_ratio: np.ndarray  # (m, n) -Re(pole) / |pole|


def ssi_poles_many(
    hankels: np.ndarray, n_channels: int, fs_hz: float, orders: Sequence[int]
) -> list[OrderPoles]:
    """Poles and mode shapes at each model order of each of a stack of block Hankel covariance
    matrices (m, i l, i l), e.g. the full window's and the jackknife's. The SVD, QR,
    eigendecomposition and solve each take the whole stack in one call (the same routine per
    matrix, so the same result as one matrix at a time, with far less overhead). Orders above
    (i - 1) l, the rows of the shift invariance, are left out."""
    h = np.asarray(hankels, dtype=float)
    u, s, vt = np.linalg.svd(h)
    nl = int(n_channels)
    out: list[OrderPoles] = []
    # the shift invariance has (i - 1) l rows: an order can be at most that
    valid = [n for n in orders if 2 <= n <= s.shape[1] - nl]
    if not valid:
        return out
    nmax = max(valid)
    sq = np.sqrt(s[:, :nmax])
    # shift invariance O_n[:-l] A = O_n[l:] with O_n = U_n S_n^(1/2), for every order from one
    # QR: the QR of U[:-l, :n] is the leading part of that of U[:-l, :nmax], and the inverse of
    # an upper triangular R_n is the leading part of R^(-1), so
    # A_n = S_n^(-1/2) (R^(-1))_n (Q^T U[l:])_n S_n^(1/2)
    q, r = np.linalg.qr(u[:, :-nl, :nmax])
    r_inv = np.stack([linalg.solve_triangular(rk, np.eye(nmax)) for rk in r])
    qd = q.swapaxes(1, 2) @ u[:, nl:, :nmax]
    for n in valid:
        c = u[:, :nl, :n] * sq[:, None, :n]  # C = first block row of O_n
        g = sq[:, :n, None] * vt[:, :n, :nl]  # G = E[x_{t+1} y_t^T], first block of Gamma
        a = (r_inv[:, :n, :n] @ qd[:, :n, :n]) * (sq[:, None, :n] / sq[:, :n, None])
        mu, psi = np.linalg.eig(a)
        keep = mu.imag > 1e-12  # one of each conjugate pair
        gm = np.linalg.solve(psi, g)  # modal G, one row per eigenvalue
        lam = np.log(np.where(keep, mu, 1.0)) * fs_hz
        phi = c @ psi
        norms = np.linalg.norm(phi, axis=1)
        # |phi_j| |g_j| / |1 - |mu_j|^2|: the lag-sum of the mode's term in R_k (a spurious
        # pole fitted to noise has a small one)
        decay = np.maximum(np.abs(1.0 - np.abs(mu) ** 2), 1e-6)
        strength = norms * np.linalg.norm(gm, axis=2) / decay
        norms[norms == 0.0] = 1.0
        wn = np.abs(lam)
        out.append(
            OrderPoles(
                order=n,
                poles=lam,
                valid=keep,
                shapes=phi / norms[:, None, :],
                strength=strength,
                natural_rad_s=wn,
                damping_ratio=-lam.real / np.where(wn > 0.0, wn, 1.0),
            )
        )
    return out


# ----------------------------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Mode:
    """An identified mode: natural frequency (Hz), damping ratio (-), their jackknife std."""

    kind: str
    frequency_hz: float
    damping_ratio: float
    frequency_std_hz: float
    damping_ratio_std: float
    n_orders: int  # orders at which the mode was found
    order_spread_hz: float  # half the interquartile range over orders (diagnostic)

    @property
    def pole(self) -> complex:
        """Upper-half-plane continuous-time pole (rad/s)."""
        return complex(margins.poles_from_modes(self.frequency_hz, self.damping_ratio))

    @property
    def decay_rate(self) -> float:
        """beta = zeta w_n (1/s); zero at flutter, negative above."""
        return 2.0 * np.pi * self.frequency_hz * self.damping_ratio

    def as_dict(self) -> dict[str, Any]:
        """JSON form: kind, frequency and damping ratio with their stds (bridge-identify's)."""
        return {
            "kind": self.kind,
            "frequency_hz": self.frequency_hz,
            "damping_ratio": self.damping_ratio,
            "frequency_std_hz": self.frequency_std_hz,
            "damping_ratio_std": self.damping_ratio_std,
        }


@dataclass(frozen=True)
class IdentificationResult:
    """Identified dominant bending and torsion modes and the margins of their polynomial.

    `modes` has an entry per kind found ("bending", "torsion"); the polynomial and margins are
    None unless both were found. `decay_rate_std` is the jackknife std of the torsional decay
    rate (1/s), used by the flutter prediction.
    """

    modes: dict[str, Mode]
    polynomial: np.ndarray | None
    zw_margin: float | None
    zw_margin_std: float | None
    hurwitz_margin: float | None
    hurwitz_margin_std: float | None
    torsion_decay_rate: float | None
    torsion_decay_rate_std: float | None
    n_samples: int
    fs_hz: float
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class SSIConfig:
    """Settings of the SSI-COV identification.

    Attributes:
        expected_hz: expected natural frequency (Hz) of the dominant mode of each kind, e.g.
            {"bending": 3.3653/(2 pi), "torsion": 5.6863/(2 pi)} for Bridge 2.
        channel_kinds: kind of each output channel ("bending" or "torsion").
        block_rows: i (time lags 1..2i-1 enter the Hankel matrix).
        orders: model orders of the stabilization set.
        rel_tol: relative frequency tolerance of the pick around the expected frequency.
        n_blocks: blocks of the jackknife (0 or 1: no uncertainty).
        min_kind_fraction: minimum mode-shape energy fraction in the channels of a kind.
        damping_range: admissible damping ratios of a candidate pole.
        stab_freq, stab_freq_per_zeta, stab_damp_abs, stab_damp_rel, stab_mac: stabilization
            criteria between neighbouring orders (relative frequency change below
            max(stab_freq, stab_freq_per_zeta * zeta), damping-ratio change below
            max(abs, rel * zeta), mode-shape MAC above stab_mac).
    """

    expected_hz: dict[str, float]
    channel_kinds: tuple[str, ...] = ("bending", "torsion")
    block_rows: int = 30
    orders: tuple[int, ...] = (12, 16, 20, 24, 28, 32)
    rel_tol: float = 0.3
    n_blocks: int = 10
    min_kind_fraction: float = 0.5
    damping_range: tuple[float, float] = (-0.3, 0.5)
    stab_freq: float = 0.01
    stab_freq_per_zeta: float = 0.5
    stab_damp_abs: float = 0.01
    stab_damp_rel: float = 0.3
    stab_mac: float = 0.9


def _stable_mask(op: OrderPoles, other: OrderPoles, cfg: SSIConfig) -> np.ndarray:
    """(m, n): the valid poles of `op` with a match at the neighbouring order `other`
    (frequency, damping, MAC)."""
    f1 = op.natural_rad_s[:, :, None]
    z1 = op.damping_ratio[:, :, None]
    mac = np.abs(op.shapes.conj().swapaxes(1, 2) @ other.shapes) ** 2  # unit-norm shapes
    ok = (
        (
            np.abs(f1 - other.natural_rad_s[:, None, :])
            < np.maximum(cfg.stab_freq, cfg.stab_freq_per_zeta * np.abs(z1)) * f1
        )
        & (
            np.abs(z1 - other.damping_ratio[:, None, :])
            < np.maximum(cfg.stab_damp_abs, cfg.stab_damp_rel * np.abs(z1))
        )
        & (mac > cfg.stab_mac)
        & other.valid[:, None, :]
    )
    result: np.ndarray = ok.any(axis=2) & op.valid
    return result


def _pick(
    order_poles: list[OrderPoles], cfg: SSIConfig
) -> list[dict[str, tuple[float, float, int, float]]]:
    """For each matrix of the stack: the median (freq Hz, damping) over orders of the strongest
    stable pole near each expected one, the number of orders it was found at and half the
    interquartile range of its frequency over them (Hz).

    A pole is stable when the neighbouring model order (the next one; the previous one for
    the highest order) has a pole within max(`stab_freq`, `stab_freq_per_zeta` zeta) in
    frequency, `stab_damp_*` in damping ratio and with a mode-shape MAC above `stab_mac`. A
    mode is reported when it is found at half of the orders or more.
    """
    n_orders = len(order_poles)
    if n_orders == 0:
        return []
    m = order_poles[0].poles.shape[0]
    log_tol = math.log1p(cfg.rel_tol) if cfg.rel_tol > -1.0 else -math.inf  # else: no band
    kinds = np.asarray(cfg.channel_kinds)
    found_f = {k: np.full((m, n_orders), np.nan) for k in cfg.expected_hz}
    found_z = {k: np.full((m, n_orders), np.nan) for k in cfg.expected_hz}
    rows = np.arange(m)
    for idx, op in enumerate(order_poles):
        f = op.natural_rad_s / (2.0 * np.pi)
        z = op.damping_ratio
        ok = op.valid & (z > cfg.damping_range[0]) & (z < cfg.damping_range[1])
        if n_orders > 1:
            nb = order_poles[idx + 1] if idx + 1 < n_orders else order_poles[idx - 1]
            ok &= _stable_mask(op, nb, cfg)
        e = np.abs(op.shapes) ** 2  # the shapes' energy per channel
        tot = e.sum(axis=1)
        tot[tot == 0.0] = 1.0
        log_f = np.log(np.where(op.valid, f, 1.0))
        for kind, f_exp in cfg.expected_hz.items():
            if not (f_exp > 0.0 and math.isfinite(f_exp)):
                continue  # no frequency to look near: the kind is not found
            cand = ok & (np.abs(log_f - math.log(f_exp)) < log_tol)
            cand &= e[:, kinds == kind].sum(axis=1) / tot >= cfg.min_kind_fraction
            j = np.argmax(np.where(cand, op.strength, -np.inf), axis=1)
            hit = cand[rows, j]
            found_f[kind][hit, idx] = f[rows, j][hit]
            found_z[kind][hit, idx] = z[rows, j][hit]
    out: list[dict[str, tuple[float, float, int, float]]] = [{} for _ in range(m)]
    need = max(1, (n_orders + 1) // 2)
    for kind in cfg.expected_hz:
        fs, zs = np.sort(found_f[kind], axis=1), np.sort(found_z[kind], axis=1)  # nan last
        count = np.sum(~np.isnan(fs), axis=1)
        for k in np.flatnonzero(count >= need):
            fr, zr = fs[k, : count[k]].tolist(), zs[k, : count[k]].tolist()
            spread = 0.5 * (_quantile_sorted(fr, 0.75) - _quantile_sorted(fr, 0.25))
            out[k][kind] = (_median_sorted(fr), _median_sorted(zr), int(count[k]), spread)
    return out


def _median_sorted(x: list[float]) -> float:
    """np.median of sorted finite values (the same rounding), without its per-call cost."""
    n = len(x)
    return x[n // 2] if n % 2 else (x[n // 2 - 1] + x[n // 2]) / 2.0


def _quantile_sorted(x: list[float], q: float) -> float:
    """np.quantile(x, q) (its default "linear" method, the same rounding) of sorted finite
    values."""
    v = (len(x) - 1) * q
    k = min(int(math.floor(v)), len(x) - 1)
    a, b = x[k], x[min(k + 1, len(x) - 1)]
    t = v - k
    d = b - a
    return b - d * (1.0 - t) if t >= 0.5 else a + d * t


def _margins_of(
    pb: tuple[float, float], pt: tuple[float, float]
) -> tuple[np.ndarray, float, float]:
    """Quartic, ZW margin and normalized Hurwitz margin of (f Hz, zeta) bending/torsion."""
    poles = margins.poles_from_modes(np.array([pb[0], pt[0]]), np.array([pb[1], pt[1]]))
    poly = margins.characteristic_polynomial(poles)
    zw = margins.zw_margin_from_poles(poles[0], poles[1])
    hz = margins.normalized_last_hurwitz(poly)
    return poly, zw, hz


def _jackknife_std(full: float, reps: list[float]) -> float:
    k = len(reps)
    if k < 2:
        return float("nan")
    r = np.asarray(reps)
    return float(np.sqrt((k - 1) / k * np.sum((r - r.mean()) ** 2)))


def identify(y: np.ndarray, fs_hz: float, cfg: SSIConfig) -> IdentificationResult:
    """Identify the dominant bending and torsion modes of outputs y (N, l) sampled at fs_hz.

    The mean of each channel is removed first. See the module docstring for the method.
    """
    y = np.asarray(y, dtype=float)
    if y.ndim != 2 or y.shape[1] != len(cfg.channel_kinds):
        raise ValueError(f"y must have shape (N, {len(cfg.channel_kinds)}), got {y.shape}")
    y = y - y.mean(axis=0)
    nl = y.shape[1]
    nb = max(1, int(cfg.n_blocks))
    sums, counts = hankel_block_sums(y, cfg.block_rows, nb)
    total = sums.sum(axis=0)
    ntot = counts.sum()
    hankels = [(total / ntot)[None]]
    if nb > 1:  # the jackknife: block b left out
        hankels.append((total[None] - sums) / (ntot - counts)[:, None, None])
    picked = _pick(ssi_poles_many(np.concatenate(hankels), nl, fs_hz, cfg.orders), cfg)
    full, reps = (picked[0], picked[1:]) if picked else ({}, [])

    modes: dict[str, Mode] = {}
    for kind, (f, z, n_ord, spread) in full.items():
        fr = [r[kind][0] for r in reps if kind in r]
        zr = [r[kind][1] for r in reps if kind in r]
        ok = len(fr) >= max(2, nb // 2)
        modes[kind] = Mode(
            kind=kind,
            frequency_hz=f,
            damping_ratio=z,
            frequency_std_hz=_jackknife_std(f, fr) if ok else float("nan"),
            damping_ratio_std=_jackknife_std(z, zr) if ok else float("nan"),
            n_orders=n_ord,
            order_spread_hz=spread,
        )

    poly = zw = zw_std = hz = hz_std = None
    if "bending" in full and "torsion" in full:
        poly, zw, hz = _margins_of(full["bending"][:2], full["torsion"][:2])
        zws: list[float] = []
        hzs: list[float] = []
        for r in reps:
            if "bending" in r and "torsion" in r:
                _, zw_r, hz_r = _margins_of(r["bending"][:2], r["torsion"][:2])
                zws.append(zw_r)
                hzs.append(hz_r)
        if len(zws) >= max(2, nb // 2):
            zw_std, hz_std = _jackknife_std(zw, zws), _jackknife_std(hz, hzs)
        else:
            zw_std = hz_std = float("nan")
    beta = beta_std = None
    if "torsion" in modes:
        m = modes["torsion"]
        beta = m.decay_rate
        br = [2.0 * np.pi * r["torsion"][0] * r["torsion"][1] for r in reps if "torsion" in r]
        beta_std = _jackknife_std(beta, br) if len(br) >= max(2, nb // 2) else float("nan")
    return IdentificationResult(
        modes=modes,
        polynomial=poly,
        zw_margin=zw,
        zw_margin_std=zw_std,
        hurwitz_margin=hz,
        hurwitz_margin_std=hz_std,
        torsion_decay_rate=beta,
        torsion_decay_rate_std=beta_std,
        n_samples=int(y.shape[0]),
        fs_hz=float(fs_hz),
    )


# ----------------------------------------------------------------------------------------------
# streaming (the monitor node and the offline CLI)
# ----------------------------------------------------------------------------------------------
class StreamingIdentifier:
    """Decimate incoming samples and identify over the last `window_s` seconds on demand.

    Args:
        fs_in_hz: input sample rate (Hz), e.g. the plant's 200 Hz.
        cfg: SSI settings (channel kinds give the number of channels).
        window_s: identification window (s).
        target_fs_hz: decimated rate (Hz); the factor is rounded to an integer.
    """

    def __init__(
        self, fs_in_hz: float, cfg: SSIConfig, window_s: float = 600.0, target_fs_hz: float = 10.0
    ) -> None:
        self.cfg = cfg
        self.window_s = float(window_s)
        nl = len(cfg.channel_kinds)
        self.decimator = Decimator(fs_in_hz, decimation_factor(fs_in_hz, target_fs_hz), nl)
        self.fs_hz = self.decimator.fs_out_hz
        self._cap = max(1, int(round(self.window_s * self.fs_hz)))
        self._buf = np.zeros((self._cap, nl))
        self._n_total = 0  # decimated samples ever produced
        self._t_first: float | None = None
        self._fs_in = float(fs_in_hz)
        # raw samples wait here and are decimated in blocks (same output, far less overhead
        # than filtering one sample per call)
        self._pending: list[np.ndarray] = []
        self._pending_n = 0
        self.flush_samples = 256

    def add(self, t_first_s: float, y: np.ndarray) -> None:
        """Add a block of consecutive input samples (n, l); t_first_s is the first's time (s).

        Only the time of the very first block is used (samples are assumed uniformly spaced at
        fs_in_hz, as the plant publishes them).
        """
        if self._t_first is None:
            self._t_first = float(t_first_s)
        y = np.asarray(y, dtype=float).reshape(-1, self.decimator.n_channels)
        self._pending.append(y)
        self._pending_n += y.shape[0]
        if self._pending_n >= self.flush_samples:
            self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        d = self.decimator.process(np.vstack(self._pending))
        self._pending.clear()
        self._pending_n = 0
        for row in d:
            self._buf[self._n_total % self._cap] = row
            self._n_total += 1

    @property
    def n_available(self) -> int:
        """Decimated samples in the window."""
        self._flush()
        return min(self._n_total, self._cap)

    def window_values(self) -> np.ndarray:
        """Decimated samples of the window, oldest first (n, l)."""
        n = self.n_available
        idx = (self._n_total - n + np.arange(n)) % self._cap
        return self._buf[idx]

    def index_at(self, t_s: float) -> int | None:
        """Index (counting every decimated sample ever produced) of the first decimated sample
        at or after t_s (s); None before the first sample."""
        if self._t_first is None:
            return None
        k = math.ceil((float(t_s) - self._t_first) * self.fs_hz - 1e-9)
        return max(0, k)

    def samples(self, first: int, stop: int) -> np.ndarray | None:
        """Decimated samples first .. stop - 1 (index_at's count), oldest first, (n, l); None
        unless all of them are still in the window."""
        self._flush()
        oldest = self._n_total - min(self._n_total, self._cap)
        if first < oldest or stop > self._n_total or stop <= first:
            return None
        result: np.ndarray = self._buf[np.arange(first, stop) % self._cap]
        return result

    @property
    def n_total(self) -> int:
        """Decimated samples ever produced."""
        self._flush()
        return self._n_total

    def update_args(self) -> tuple[np.ndarray, float, SSIConfig] | None:
        """The arguments of identify() over the current window (a copy); None if the window
        is not yet long enough."""
        n = self.n_available
        if n < max(4 * self.cfg.block_rows * max(1, self.cfg.n_blocks), int(0.5 * self._cap)):
            return None
        return self.window_values(), self.fs_hz, self.cfg

    def update(self) -> IdentificationResult | None:
        """Identify over the current window; None if the window is not yet long enough."""
        args = self.update_args()
        return None if args is None else identify(*args)
